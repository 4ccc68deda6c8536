//! The port block's check on small explicit systems, against the test's own dense solves.
//!
//! A point the block refuses falls back to the per-point solve, which gives the same value,
//! and a bound too loose shows only where a point that should be refused comes up: values
//! alone cannot see the bounds. So these tests observe the bounds themselves. Each builds a
//! block from solves it makes itself (dense elimination of a complex chain `D_0`, each
//! solution optionally perturbed by a chosen amount, its [`SolveCheck`] computed from its
//! definition), forms the solution the block implies, `x(d) = x_0 - sum_q Y_q z_q Theta_q`,
//! and its true residual and element torques against `D(d) = D_0 + E Z E^T`: the bounds must
//! cover them (the block's claim), and, where one term dominates, stay within a factor of
//! them that follows from how the bound is made.

use num_complex::Complex64;

use super::*;

type Matrix = Vec<Vec<Complex64>>;

fn c(re: f64, im: f64) -> Complex64 {
    Complex64::new(re, im)
}

/// `|re| + |im|`, the complex magnitude of [`SolveCheck`]'s norms.
fn size(z: Complex64) -> f64 {
    z.re.abs() + z.im.abs()
}

fn norm(v: impl IntoIterator<Item = f64>) -> f64 {
    v.into_iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn unit(n: usize, i: usize) -> Vec<Complex64> {
    (0..n)
        .map(|j| c(f64::from(u8::from(i == j)), 0.0))
        .collect()
}

/// `a + b` as the rounded sum and its exact error (Knuth's TwoSum).
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let v = s - a;
    (s, (a - (s - v)) + (b - v))
}

/// The sum of `terms` in twice the working precision (Ogita, Rump and Oishi's Sum2): off by
/// at most eps of the sum plus (n eps)^2 of the sum of magnitudes.
fn accurate_sum(terms: &[f64]) -> f64 {
    let (mut sum, mut error) = (0.0, 0.0);
    for &t in terms {
        let (s, e) = two_sum(sum, t);
        sum = s;
        error += e;
    }
    sum + error
}

/// `b - (a + diag(extra)) x`, every product split exactly into its rounded value and error
/// (fused multiply-add) and summed in twice the working precision: a residual of rounding
/// size is measured, not swamped by the evaluation's own rounding (a float evaluation is off
/// by about eps times the element torques, as much as such a residual).
fn residual(
    a: &Matrix,
    extra: &[(usize, Complex64)],
    x: &[Complex64],
    b: &[Complex64],
) -> Vec<Complex64> {
    let n = b.len();
    (0..n)
        .map(|i| {
            let (mut re, mut im) = (vec![b[i].re], vec![b[i].im]);
            let mut subtract = |p: Complex64, q: Complex64| {
                for (terms, products) in [
                    (&mut re, [(p.re, q.re, -1.0), (p.im, q.im, 1.0)]),
                    (&mut im, [(p.re, q.im, -1.0), (p.im, q.re, -1.0)]),
                ] {
                    for (f, g, sign) in products {
                        let rounded = f * g;
                        terms.push(sign * rounded);
                        terms.push(sign * f.mul_add(g, -rounded));
                    }
                }
            };
            for j in 0..n {
                subtract(a[i][j], x[j]);
            }
            for &(k, z) in extra {
                if k == i {
                    subtract(z, x[i]);
                }
            }
            Complex64::new(accurate_sum(&re), accurate_sum(&im))
        })
        .collect()
}

/// `|a| |x|` row by row, in sizes.
fn abs_terms(a: &Matrix, x: &[Complex64]) -> Vec<f64> {
    a.iter()
        .map(|row| {
            row.iter()
                .zip(x)
                .map(|(&aij, &xj)| size(aij) * size(xj))
                .sum()
        })
        .collect()
}

/// The check of a solution as [`SolveCheck`] defines it: `||b - A x|| / || |A||x| + |b| ||`
/// and `|| |A||x| || / ||b||`, with sizes for the complex magnitudes.
fn check_of(a: &Matrix, x: &[Complex64], b: &[Complex64]) -> SolveCheck {
    let terms = abs_terms(a, x);
    let r = norm(residual(a, &[], x, b).into_iter().map(size));
    let scale = norm(terms.iter().zip(b).map(|(t, &bi)| t + size(bi)));
    let b_norm = norm(b.iter().map(|&bi| size(bi)));
    SolveCheck {
        residual: r / scale,
        amplification: norm(terms) / b_norm,
    }
}

/// Dynamic stiffness `K - w^2 J + i w C` of a chain of inertias `inertia` (kg m^2) joined by
/// couplings `coupling` (N m/rad), each station tied to the ground by `ground` (N m/rad) and
/// damped by `damping` (N m s/rad).
fn chain(inertia: &[f64], coupling: &[f64], ground: &[f64], damping: f64, w: f64) -> Matrix {
    let n = inertia.len();
    let mut a = vec![vec![Complex64::default(); n]; n];
    for i in 0..n {
        a[i][i] = c(ground[i] - w * w * inertia[i], w * damping);
    }
    for (i, &k) in coupling.iter().enumerate() {
        a[i][i] += k;
        a[i + 1][i + 1] += k;
        a[i][i + 1] -= k;
        a[i + 1][i] -= k;
    }
    a
}

/// A block of `d0` for a unit torque at `input`, one damper (ring inertia `rings[p]`) at
/// each of the distinct `ports`, an angle sensor at `sensor`; solve `j` (0 the input, `1 + p`
/// port p) is the exact solution plus `perturbation[j]` times its largest entry times a fixed
/// pattern of unit complex numbers.
struct Case {
    d0: Matrix,
    w: f64,
    input: usize,
    ports: Vec<usize>,
    rings: Vec<f64>,
    sensor: usize,
    /// The solutions fed to the block, in the order of its solves.
    solutions: Vec<Vec<Complex64>>,
    block: PortBlock,
}

/// What the block claims at one point and what the test finds there.
struct Verdict {
    point: CheckedPoint,
    /// `||e_input - D(d) x(d)||`.
    true_residual: f64,
    /// `|| |D(d)| |x(d)| ||`.
    true_terms: f64,
}

impl Case {
    #[allow(clippy::too_many_arguments)]
    fn new(
        d0: Matrix,
        w: f64,
        input: usize,
        ports: &[usize],
        rings: &[f64],
        sensor: usize,
        perturbation: &[f64],
        exact: impl Fn(Vec<Complex64>) -> Vec<Complex64>,
    ) -> Case {
        let n = d0.len();
        let sources: Vec<usize> = std::iter::once(input)
            .chain(ports.iter().copied())
            .collect();
        let solutions: Vec<Vec<Complex64>> = sources
            .iter()
            .enumerate()
            .map(|(j, &s)| {
                let mut x =
                    exact(crate::numeric::solve_dense(d0.clone(), unit(n, s), 0.0).unwrap());
                let largest = x.iter().map(|v| v.norm()).fold(0.0, f64::max);
                for (i, v) in x.iter_mut().enumerate() {
                    *v += perturbation[j]
                        * largest
                        * Complex64::from_polar(1.0, 1.3 * i as f64 + 0.7 * j as f64);
                }
                x
            })
            .collect();
        let damper = rings
            .iter()
            .enumerate()
            .map(|(p, &r)| (Some(p), r))
            .collect();
        let mut call = 0;
        let block = build(w, input, ports, damper, |source, readings| {
            assert_eq!(
                source, sources[call],
                "the solves come in the documented order"
            );
            let x = &solutions[call];
            call += 1;
            readings[0] = x[sensor];
            for (r, &s) in readings[1..].iter_mut().zip(ports) {
                *r = x[s];
            }
            Ok(check_of(&d0, x, &unit(n, source)))
        })
        .unwrap();
        Case {
            d0,
            w,
            input,
            ports: ports.to_vec(),
            rings: rings.to_vec(),
            sensor,
            solutions,
            block,
        }
    }

    /// The block's point at `d` (one coefficient per port) and the true residual and element
    /// torques of the solution it implies, which the response must be the reading of.
    fn at(&self, d: &[f64]) -> Verdict {
        let n = self.d0.len();
        let point = self.block.checked(d).expect("the small system is regular");
        let mut x = self.solutions[0].clone();
        let mut combination_size: Vec<f64> = x.iter().map(|&v| size(v)).collect();
        let mut d_of_d = self.d0.clone();
        let mut rings = Vec::new();
        for (q, &s) in self.ports.iter().enumerate() {
            // The ring impedance as the block evaluates it (against the ring's equation of
            // motion in tests/frf_damper_ring.rs): the residual is then that of the block's
            // own D(d).
            let z = ring_impedance(self.w, self.rings[q], d[q]);
            let u = z * point.theta[q];
            for i in 0..n {
                x[i] -= self.solutions[1 + q][i] * u;
                combination_size[i] += size(self.solutions[1 + q][i]) * size(u);
            }
            d_of_d[s][s] += z;
            rings.push((s, z));
        }
        // Reason: the response is the same combination of the sensor readings in another
        // rounding order (and with the ring impedance evaluated in another form): a few eps
        // of its terms; 1e-13 of them is a wide margin for 1 to 5 terms.
        let s = self.sensor;
        assert!(
            (point.value - x[s]).norm() <= 1e-13 * combination_size[s],
            "response {} against the reading {} of x(d)",
            point.value,
            x[s]
        );
        let b = unit(n, self.input);
        Verdict {
            point,
            true_residual: norm(residual(&self.d0, &rings, &x, &b).into_iter().map(size)),
            true_terms: norm(abs_terms(&d_of_d, &x)),
        }
    }
}

/// Five disks, the first tied to the ground, lightly damped, at 1 rad/s (below the first
/// resonance); a torque at station 0, dampers at stations 2 and 4, the angle of station 4.
fn five_disks(perturbation: &[f64]) -> Case {
    let w = 1.0;
    let d0 = chain(
        &[1.0; 5],
        &[4.0, 3.0, 5.0, 2.0],
        &[6.0, 0.0, 0.0, 0.0, 0.0],
        0.02,
        w,
    );
    Case::new(d0, w, 0, &[2, 4], &[0.5, 0.8], 4, perturbation, |x| x)
}

#[test]
fn the_residual_bound_covers_the_input_solve_residual_within_a_factor_two() {
    // The input solve off by 1e-9 of its size, the port solves exact to rounding (1e-16):
    // the implied solution's residual is that solve's, ||r_0||. The block bounds it by the
    // check's residual times `amplification + 1`, which is at least the check's scale
    // `|| |D_0||x_0| + |b| ||` and at most twice it (the scale is at least the larger of
    // `amplification` and `||b|| = 1`), so `||r_0|| <= bound <= 2 ||r_0||`.
    let case = five_disks(&[1e-9, 0.0, 0.0]);
    for d in [[0.3, 0.5], [3.0, 0.05], [1e3, 1e3]] {
        let v = case.at(&d);
        let (bound, r) = (v.point.residual, v.true_residual);
        // Reason: the rounding-level terms are ~1e-7 of ||r_0|| ~ 1e-9 (1e-16 solves);
        // observed bound / residual 1.087.
        assert!(
            r <= bound && bound <= 2.0 * r * (1.0 + 1e-6),
            "d {d:?}: {r:e} {bound:e}"
        );
    }
}

#[test]
fn the_residual_bound_covers_each_port_solve_residual_times_the_ring_torque() {
    // Only the solve of the second port (station 4) off by 1e-9: the implied solution's
    // residual is that solve's times `u_1 = z_1 Theta_1`. The bound takes the solve's bound
    // (at most twice its residual, as above) times `size(u_1)`, while the true residual is at
    // least half of `||r|| size(u_1)` (`size(r u) >= |r| |u| >= size(r) size(u) / 2`): within
    // a factor four. A bound from another solve's residual (1e-16) falls far below.
    let case = five_disks(&[0.0, 0.0, 1e-9]);
    for d in [[0.3, 0.5], [3.0, 0.05], [1e3, 1e3]] {
        let v = case.at(&d);
        // Observed bound / residual 1.07 to 1.70.
        let (bound, r) = (v.point.residual, v.true_residual);
        assert!(
            r <= bound && bound <= 4.0 * r * (1.0 + 1e-6),
            "d {d:?}: {r:e} {bound:e}"
        );
    }
}

#[test]
fn the_element_torque_bound_is_close_where_the_ring_terms_do_not_cancel() {
    // `|D(d)| |x(d)| <= |D_0| (|x_0| + sum |Y_q| |u_q|) + |Z| (|Theta| + |rho|)` (x(d) at the
    // ports is `Theta + rho`): the bound is loose by the cancellation between `x_0` and the
    // ring terms. Four disks (grounded at station 0, and at 2 in the second case) driven at a
    // damper station, where a ring's torque adds to the response's element torques more than
    // it cancels them: the bound must cover the true norm and stay close to it, so that no
    // term of it can be dropped, swapped for another port's or inflated unseen.
    let cases = [
        // input station 0 stiffly grounded, rings at stations 0 and 2, 2 rad/s
        (
            chain(
                &[1.0; 4],
                &[3.0, 6.0, 3.0],
                &[20.0, 0.0, 0.0, 0.0],
                0.01,
                2.0,
            ),
            2.0,
            [0, 2],
            [1.0, 1.0],
            0.1,
            1.009,
        ),
        // locked rings (d = 1e6) at stations 1 and 3, input at 0, 1 rad/s
        (
            chain(
                &[1.0; 4],
                &[1.0, 2.0, 1.0],
                &[4.0, 0.0, 0.0, 0.0],
                0.01,
                1.0,
            ),
            1.0,
            [1, 3],
            [0.3, 0.3],
            1e6,
            1.171,
        ),
    ];
    for (d0, w, ports, rings, d, observed) in cases {
        let case = Case::new(d0, w, 0, &ports, &rings, 3, &[0.0; 3], |x| x);
        let v = case.at(&[d, d]);
        let (bound, t) = (v.point.terms, v.true_terms);
        // Reason: the bound's slack is the cancellation named above, observed `observed`
        // (1.009 and 1.171); 5 % more than observed catches a term changed by a factor.
        assert!(
            t <= bound && bound <= (observed + 0.05) * t,
            "ports {ports:?}: {t:e} {bound:e}"
        );
    }
}

#[test]
fn with_exact_solves_the_residual_bound_is_the_rounding_allowance_of_the_combination() {
    // A unimodular Gaussian-integer chain (det D_0 = 1): its inverse has Gaussian-integer
    // entries, so the solves are exact (zero residual). The ring (w = J = d = 1: z = (-1 +
    // i) / 2) against the port receptance -1 - i makes the small system 2 Theta = h: Theta,
    // rho = 0, u = -1/2 and x(d) all exact in binary, so the implied solution solves D(d)
    // exactly. The bound is then only the allowance for rounding the combination, 4 eps
    // times the element torques, and is an upper bound of the (zero) residual only if it is
    // added, not subtracted.
    let d0 = vec![
        vec![c(1.0, 0.0), c(-1.0, -1.0), c(0.0, 0.0)],
        vec![c(-1.0, -1.0), c(-1.0, 1.0), c(-1.0, 0.0)],
        vec![c(0.0, 0.0), c(-1.0, 0.0), c(-1.0, 1.0)],
    ];
    let round = |x: Vec<Complex64>| -> Vec<Complex64> {
        x.into_iter()
            .map(|v| c(v.re.round(), v.im.round()))
            .collect()
    };
    let case = Case::new(d0, 1.0, 0, &[2], &[1.0], 1, &[0.0; 2], round);
    for (j, source) in [0, 2].into_iter().enumerate() {
        let r = residual(&case.d0, &[], &case.solutions[j], &unit(3, source));
        assert!(
            r.iter().all(|v| *v == Complex64::default()),
            "solve {j}: {r:?}"
        );
    }
    assert_eq!(case.solutions[1][2], c(-1.0, -1.0));
    assert_eq!(ring_impedance(1.0, 1.0, 1.0), c(-0.5, 0.5));
    let v = case.at(&[1.0]);
    assert_eq!(v.point.theta[0], c(0.5, 0.5));
    assert_eq!(v.true_residual, 0.0);
    assert!(
        v.true_terms <= v.point.terms,
        "{} {}",
        v.true_terms,
        v.point.terms
    );
    // Reason: 4 eps of element torques ~20 is 1.9e-14 (observed); nothing but rounding
    // may enter, so at most 1e-13.
    let bound = v.point.residual;
    assert!(v.true_residual <= bound && bound <= 1e-13, "{bound:e}");
}

#[test]
fn the_residual_bound_covers_the_small_systems_residual_where_it_dominates() {
    // A locked ring of 1e4 kg m^2 on a disk of 1e-4 kg m^2 between two of 1 kg m^2, at
    // 1 rad/s: the ring's impedance (-1e4 N m/rad) against the port's receptance gives
    // |H z| ~ 1e2, so the small system's own residual `rho` (a few eps of `|1 + H z| |Theta|`)
    // times `|z|`, 5.9e-15, is 40 % of the implied solution's residual, 1.5e-14, which the
    // bound, 2.2e-14, covers by less than twice that term. (At |H z| ~ 1e3 and beyond, with rings 1e8 to 1e10 times
    // their disk's inertia, the bound was found not to hold in three of five cases:
    // docs/mutation-testing.md, port block.)
    let w = 1.0;
    let d0 = chain(&[1.0, 1e-4, 1.0], &[1.0, 1.0], &[1.0, 0.0, 0.0], 0.01, w);
    let case = Case::new(d0, w, 0, &[1], &[1e4], 2, &[0.0; 2], |x| x);
    let v = case.at(&[1e6]);
    let (bound, r) = (v.point.residual, v.true_residual);
    // Observed: residual 1.5e-14, bound 2.2e-14.
    assert!(r <= bound, "{r:e} {bound:e}");
}

#[test]
fn the_rounding_allowance_covers_the_combination_where_the_element_torques_are_large() {
    // D_0 = L L^T with L unit lower bidiagonal, off-diagonal -100 and -1 - i: det D_0 = 1,
    // so the solves are exact Gaussian integers (zero residual), with element torques ~1e7
    // times the unit torque. A generic ring (w = 1, J_r = 0.7, d = 0.3) leaves Theta, u and
    // the combination x(d) rounded: the implied solution's residual is then the rounding of
    // the combination, up to a few eps times the element torques, which the small system's
    // residual (eps |1 + H z| |Theta| |z|, the ports' solves being exact) does not reach and
    // only the allowance 4 eps T covers.
    let l = [c(-100.0, 0.0), c(-1.0, -1.0)];
    let one = c(1.0, 0.0);
    let d0 = vec![
        vec![one, l[0], c(0.0, 0.0)],
        vec![l[0], l[0] * l[0] + one, l[1]],
        vec![c(0.0, 0.0), l[1], l[1] * l[1] + one],
    ];
    let round = |x: Vec<Complex64>| -> Vec<Complex64> {
        x.into_iter()
            .map(|v| c(v.re.round(), v.im.round()))
            .collect()
    };
    let case = Case::new(d0, 1.0, 0, &[2], &[0.7], 1, &[0.0; 2], round);
    for (j, source) in [0, 2].into_iter().enumerate() {
        let r = residual(&case.d0, &[], &case.solutions[j], &unit(3, source));
        assert!(
            r.iter().all(|v| *v == Complex64::default()),
            "solve {j}: {r:?}"
        );
    }
    let v = case.at(&[0.3]);
    let (bound, r) = (v.point.residual, v.true_residual);
    assert!(v.point.terms > 1e6, "{:e}", v.point.terms);
    // Observed: residual 2.3e-11, bound 7.4e-9 (T = 8.4e6); the small system's term alone
    // is far below the residual, the allowance far above it.
    assert!(0.0 < r && r <= bound, "{r:e} {bound:e}");
}

#[test]
fn a_point_is_accepted_only_when_its_bounds_prove_the_per_point_limits() {
    // Every solve passes the per-point check (relative residual <= 1e-8), but the input
    // solve off by 7e-9 of its size leaves the implied solution a residual above 1e-8 of the
    // unit torque (the point may not stand in for a solve), 2e-9 one below (it may).
    for (perturbation, accepted) in [(7e-9, false), (2e-9, true)] {
        let case = five_disks(&[perturbation, 0.0, 0.0]);
        let d = [0.3, 0.5];
        let v = case.at(&d);
        assert!(v.point.terms <= AMPLIFICATION_BOUND);
        assert_eq!(
            v.true_residual > FRF_RESIDUAL_BOUND,
            !accepted,
            "{perturbation:e}: {:e}",
            v.true_residual
        );
        assert_eq!(v.point.residual <= FRF_RESIDUAL_BOUND, accepted);
        assert_eq!(case.block.response(&d), accepted.then_some(v.point.value));
    }
    // The sensor readings enter neither bound: a non-finite reading is kept out by the
    // response's own finiteness test, with both bounds passing.
    let mut case = five_disks(&[0.0; 3]);
    case.block.sensor[0] = c(f64::NAN, 0.0);
    let point = case.block.checked(&[0.3, 0.5]).unwrap();
    assert!(point.residual <= FRF_RESIDUAL_BOUND && point.terms <= AMPLIFICATION_BOUND);
    assert_eq!(case.block.response(&[0.3, 0.5]), None);
}
