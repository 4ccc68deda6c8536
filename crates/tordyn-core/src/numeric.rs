//! Small numerics: Brent's root finder, golden-section minimization, a bounded Nelder-Mead
//! simplex search, Gauss-Legendre quadrature and small dense elimination. Hand-written because
//! each is a few dozen lines and the crates that offer them (argmin, roots, gauss-quad) would
//! bring a framework or a dependency tree for one function (argmin's Nelder-Mead also has no
//! bounds, which the damper search ranges need).

/// Root of `f` in `[a, b]` where `f(a)` and `f(b)` have opposite signs, by Brent's method
/// (Brent 1973, "Algorithms for minimization without derivatives", ch. 4), to absolute
/// tolerance `tol`. Returns the root and the number of evaluations of `f`.
pub fn brent_root(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64, tol: f64) -> (f64, usize) {
    let mut fa = f(a);
    let mut fb = f(b);
    let mut evaluations = 2;
    if fa == 0.0 {
        return (a, evaluations);
    }
    if fb == 0.0 {
        return (b, evaluations);
    }
    let (mut c, mut fc) = (a, fa);
    let mut d = b - a;
    let mut e = d;
    for _ in 0..200 {
        if fb.signum() == fc.signum() {
            (c, fc) = (a, fa);
            d = b - a;
            e = d;
        }
        if fc.abs() < fb.abs() {
            (a, fa) = (b, fb);
            (b, fb) = (c, fc);
            (c, fc) = (a, fa);
        }
        let tol1 = 2.0 * f64::EPSILON * b.abs() + 0.5 * tol;
        let m = 0.5 * (c - b);
        if m.abs() <= tol1 || fb == 0.0 {
            return (b, evaluations);
        }
        if e.abs() >= tol1 && fa.abs() > fb.abs() {
            // Inverse quadratic interpolation or secant.
            let s = fb / fa;
            let (mut p, mut q);
            if a == c {
                p = 2.0 * m * s;
                q = 1.0 - s;
            } else {
                let qa = fa / fc;
                let r = fb / fc;
                p = s * (2.0 * m * qa * (qa - r) - (b - a) * (r - 1.0));
                q = (qa - 1.0) * (r - 1.0) * (s - 1.0);
            }
            if p > 0.0 {
                q = -q;
            } else {
                p = -p;
            }
            if 2.0 * p < (3.0 * m * q - (tol1 * q).abs()).min((e * q).abs()) {
                e = d;
                d = p / q;
            } else {
                d = m;
                e = m;
            }
        } else {
            d = m;
            e = m;
        }
        a = b;
        fa = fb;
        b += if d.abs() > tol1 { d } else { tol1.copysign(m) };
        fb = f(b);
        evaluations += 1;
    }
    (b, evaluations)
}

/// Minimum of a unimodal `f` on `[a, b]` by golden-section search to width `tol`:
/// `(argmin, min)`.
pub fn golden_section_min(
    mut f: impl FnMut(f64) -> f64,
    mut a: f64,
    mut b: f64,
    tol: f64,
) -> (f64, f64) {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let (mut c, mut d) = (b - r * (b - a), a + r * (b - a));
    let (mut fc, mut fd) = (f(c), f(d));
    while b - a > tol {
        if fc < fd {
            (b, d, fd) = (d, c, fc);
            c = b - r * (b - a);
            fc = f(c);
        } else {
            (a, c, fc) = (c, d, fd);
            d = a + r * (b - a);
            fd = f(d);
        }
    }
    let x = 0.5 * (a + b);
    (x, f(x))
}

/// Minimum of `f` over the box `lo <= x <= hi` (per coordinate) by the Nelder-Mead simplex
/// method (Nelder & Mead 1965, with the coefficients 1, 2, 1/2, 1/2 of Lagarias et al. 1998,
/// "Convergence properties of the Nelder-Mead simplex method in low dimensions"), restarted.
///
/// Trial points are projected onto the box. A run starts from the best point so far with a
/// fresh simplex of edge `step` along the axes and stops when every vertex lies within `tol`
/// (max-norm) of the best one. Nelder-Mead has no convergence guarantee, least of all on a
/// nonsmooth function (it can collapse onto a kink that is not a minimum); a restart's fresh
/// simplex, oriented the other way along every axis each time, moves the point on from such a
/// collapse. Restarts end when one no longer lowers the minimum by more than 1e-12 relative,
/// or after `max_evaluations` of `f` in all (then the best point so far is returned).
/// NaN values count as +inf. Returns `(argmin, min)`.
pub fn nelder_mead_min(
    mut f: impl FnMut(&[f64]) -> f64,
    start: &[f64],
    lo: &[f64],
    hi: &[f64],
    step: f64,
    tol: f64,
    max_evaluations: usize,
) -> (Vec<f64>, f64) {
    let n = start.len();
    if n == 0 {
        return (Vec::new(), f(start));
    }
    let clamp = |x: &mut [f64]| {
        for ((xi, &l), &h) in x.iter_mut().zip(lo).zip(hi) {
            *xi = xi.clamp(l, h);
        }
    };
    // A Cell: the count is read between calls while the closure is alive.
    let evaluations = std::cell::Cell::new(0usize);
    let mut eval = |x: &[f64]| {
        evaluations.set(evaluations.get() + 1);
        let v = f(x);
        if v.is_nan() {
            f64::INFINITY
        } else {
            v
        }
    };
    let mut best = start.to_vec();
    clamp(&mut best);
    let mut best_value = eval(&best);
    let mut sign = 1.0;
    let mut simplex: Vec<(Vec<f64>, f64)> = Vec::with_capacity(n + 1);
    let mut trial = vec![0.0; n];
    loop {
        let run_start = best_value;
        simplex.clear();
        simplex.push((best.clone(), best_value));
        for i in 0..n {
            let mut x = best.clone();
            // Away from a bound the point sits on, so the simplex keeps its volume.
            let s = if (best[i] + sign * step).clamp(lo[i], hi[i]) == best[i] {
                -sign
            } else {
                sign
            };
            x[i] += s * step;
            clamp(&mut x);
            let v = eval(&x);
            simplex.push((x, v));
        }
        while evaluations.get() < max_evaluations {
            simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
            let spread = simplex[1..]
                .iter()
                .flat_map(|(x, _)| x.iter().zip(&simplex[0].0).map(|(a, b)| (a - b).abs()))
                .fold(0.0, f64::max);
            if spread <= tol {
                break;
            }
            let centroid: Vec<f64> = (0..n)
                .map(|i| simplex[..n].iter().map(|(x, _)| x[i]).sum::<f64>() / n as f64)
                .collect();
            // The point c + t (c - worst), projected onto the box.
            let mut along = |t: f64, out: &mut [f64], worst: &[f64]| {
                for ((o, c), w) in out.iter_mut().zip(&centroid).zip(worst) {
                    *o = c + t * (c - w);
                }
                clamp(out);
                eval(out)
            };
            let (f_best, f_next, f_worst) = (simplex[0].1, simplex[n - 1].1, simplex[n].1);
            let worst = simplex[n].0.clone();
            let reflected = along(1.0, &mut trial, &worst);
            let accepted = if reflected < f_best {
                let mut expanded = vec![0.0; n];
                let fe = along(2.0, &mut expanded, &worst);
                if fe < reflected {
                    Some((expanded, fe))
                } else {
                    Some((trial.clone(), reflected))
                }
            } else if reflected < f_next {
                Some((trial.clone(), reflected))
            } else if reflected < f_worst {
                let fc = along(0.5, &mut trial, &worst);
                (fc <= reflected).then(|| (trial.clone(), fc))
            } else {
                let fc = along(-0.5, &mut trial, &worst);
                (fc < f_worst).then(|| (trial.clone(), fc))
            };
            match accepted {
                Some(vertex) => simplex[n] = vertex,
                None => {
                    // Shrink towards the best vertex.
                    let x0 = simplex[0].0.clone();
                    for (x, v) in &mut simplex[1..] {
                        for (xi, ai) in x.iter_mut().zip(&x0) {
                            *xi = ai + 0.5 * (*xi - ai);
                        }
                        *v = eval(x);
                    }
                }
            }
        }
        for (x, v) in &simplex {
            if *v < best_value {
                (best, best_value) = (x.clone(), *v);
            }
        }
        sign = -sign;
        if run_start - best_value <= 1e-12 * run_start.abs() || evaluations.get() >= max_evaluations
        {
            return (best, best_value);
        }
    }
}

/// A real or complex entry of [`solve_dense`].
pub trait Scalar:
    Copy
    + PartialEq
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
    + std::ops::SubAssign
    + std::iter::Sum
{
    const ZERO: Self;
    /// |x|, for pivoting.
    fn magnitude(self) -> f64;
    fn is_finite(self) -> bool;
}

impl Scalar for f64 {
    const ZERO: f64 = 0.0;
    fn magnitude(self) -> f64 {
        self.abs()
    }
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
}

impl Scalar for num_complex::Complex64 {
    const ZERO: Self = num_complex::Complex64::new(0.0, 0.0);
    fn magnitude(self) -> f64 {
        self.norm()
    }
    fn is_finite(self) -> bool {
        self.re.is_finite() && self.im.is_finite()
    }
}

/// Solve the small dense system `a x = b` (rows of `a`, real or complex) by Gaussian
/// elimination with partial pivoting. Returns None when a pivot is at most `pivot_tolerance`
/// times the largest entry (0: only an exact zero), or the result is not finite. For the
/// few-unknown systems of the tuning Newton step, the modal time step, the motor's electrical
/// step and the Woodbury update of the FRF with motors, where a general LU's setup outweighs
/// the arithmetic and the caller wants a verdict on singularity.
pub fn solve_dense<T: Scalar>(
    mut a: Vec<Vec<T>>,
    mut b: Vec<T>,
    pivot_tolerance: f64,
) -> Option<Vec<T>> {
    let n = b.len();
    let scale = a.iter().flatten().fold(0.0f64, |m, v| m.max(v.magnitude()));
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| a[i][c].magnitude().total_cmp(&a[j][c].magnitude()))?;
        if a[p][c] == T::ZERO || a[p][c].magnitude() <= pivot_tolerance * scale {
            return None;
        }
        a.swap(c, p);
        b.swap(c, p);
        let pivot_row = a[c].clone();
        for i in c + 1..n {
            let f = a[i][c] / pivot_row[c];
            if f != T::ZERO {
                for (x, y) in a[i][c..].iter_mut().zip(&pivot_row[c..]) {
                    *x -= f * *y;
                }
                let bc = b[c];
                b[i] -= f * bc;
            }
        }
    }
    let mut x = vec![T::ZERO; n];
    for i in (0..n).rev() {
        x[i] = (b[i] - (i + 1..n).map(|j| a[i][j] * x[j]).sum::<T>()) / a[i][i];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Nodes and weights of the n-point Gauss-Legendre rule on [-1, 1] (Newton on P_n).
pub fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    let mut rule = Vec::with_capacity(n);
    for i in 0..n {
        let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 0.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 0 {
                1.0
            } else if n == 1 {
                x
            } else {
                p1
            };
            let pn1 = if n == 1 { 1.0 } else { p0 };
            dp = n as f64 * (x * pn - pn1) / (x * x - 1.0);
            let dx = pn / dp;
            x -= dx;
            if dx.abs() < 1e-16 {
                break;
            }
        }
        rule.push((x, 2.0 / ((1.0 - x * x) * dp * dp)));
    }
    rule
}

/// Makes faer's dense kernels run on the calling thread, once at program start.
///
/// tordyn's dense systems are small (the modal model's ~6-20 modes, a drive's 4 x 4): faer's
/// default rayon dispatch costs more than their arithmetic, and the parallel work of a
/// command (frequencies, currents, runs) already occupies every core through rayon, so
/// nesting another level only adds context switches.
pub fn use_sequential_dense_kernels() {
    faer::set_global_parallelism(faer::Par::Seq);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn brent_finds_a_cubic_root_quickly() {
        let (x, n) = brent_root(|x| x * x * x - 2.0 * x - 5.0, 2.0, 3.0, 1e-14);
        assert!((x - 2.0945514815423265).abs() < 1e-13);
        assert!(n < 15, "{n} evaluations");
    }

    #[test]
    fn gauss_legendre_integrates_polynomials_exactly() {
        let rule = gauss_legendre(8);
        let w: f64 = rule.iter().map(|(_, w)| w).sum();
        assert!((w - 2.0).abs() < 1e-14);
        // Degree 15 is exact for 8 points: int x^14 = 2/15.
        let i: f64 = rule.iter().map(|(x, w)| w * x.powi(14)).sum();
        assert!((i - 2.0 / 15.0).abs() < 1e-14);
    }

    #[test]
    fn solve_dense_pivots_and_reports_singular_systems() {
        // A zero leading entry needs the row interchange.
        let x = solve_dense(
            vec![
                vec![0.0, 2.0, 1.0],
                vec![1.0, 1.0, 0.0],
                vec![3.0, 0.0, 1.0],
            ],
            vec![6.0, 3.0, 5.0],
            0.0,
        )
        .unwrap();
        for (got, want) in x.iter().zip([1.0, 2.0, 2.0]) {
            assert!((got - want).abs() < 1e-14, "{x:?}");
        }
        assert!(solve_dense(vec![vec![1.0, 2.0], vec![2.0, 4.0]], vec![1.0, 2.0], 0.0).is_none());
        assert!(solve_dense(
            vec![vec![1.0, 2.0], vec![1.0, 2.0 + 1e-12]],
            vec![1.0, 2.0],
            1e-9
        )
        .is_none());
    }

    #[test]
    fn golden_section_finds_a_parabola_minimum() {
        let (x, v) = golden_section_min(|x| (x - 0.3).powi(2) + 1.0, -1.0, 2.0, 1e-9);
        // A minimum is resolved only to ~sqrt(eps) ~ 1.5e-8: below that f is flat in floats.
        assert!((x - 0.3).abs() < 3e-8 && (v - 1.0).abs() < 1e-15, "{x}");
    }

    #[test]
    fn nelder_mead_leaves_a_kink_where_one_coordinate_alone_cannot_descend() {
        // max(a(x), b(y)) from (0, 2), where a = b = 10: a move of x alone or of y alone lowers
        // only one of the two and leaves the max at 10 (a coordinate search stalls there). The
        // minimum is max(min a, min b) = 1 at (3, -1).
        let f = |x: &[f64]| ((x[0] - 3.0).powi(2) + 1.0).max((x[1] + 1.0).powi(2) + 1.0);
        let (x, v) = nelder_mead_min(f, &[0.0, 2.0], &[-10.0; 2], &[10.0; 2], 0.5, 1e-9, 4000);
        eprintln!("kink: {x:?}, {v}");
        // A smooth minimum in each coordinate: x to ~sqrt(eps) (f is flat below that; exact
        // here, the simplex steps being binary fractions).
        assert!(
            (x[0] - 3.0).abs() < 1e-7 && (x[1] + 1.0).abs() < 1e-7,
            "{x:?}"
        );
        assert!((v - 1.0).abs() < 1e-14, "{v}");
    }

    #[test]
    fn nelder_mead_finds_a_minimum_on_the_bound() {
        // Rosenbrock's valley with the unconstrained minimum (1, 1) cut off by x <= 0.5: the
        // bounded minimum is at x = 0.5, y = 0.25 (the valley floor y = x^2), value 0.25.
        let f = |x: &[f64]| 100.0 * (x[1] - x[0] * x[0]).powi(2) + (1.0 - x[0]).powi(2);
        let (x, v) = nelder_mead_min(
            f,
            &[-1.2, 1.0],
            &[-2.0, -2.0],
            &[0.5, 2.0],
            0.5,
            1e-10,
            4000,
        );
        eprintln!("bound: {x:?}, {v}");
        // x on the bound exactly (projection); y only to where 100 dy^2 drops below the
        // rounding of 0.25, sqrt(0.25 eps / 100) ~ 7e-10 (5e-10 observed).
        assert!(x[0] == 0.5 && (x[1] - 0.25).abs() < 1e-8, "{x:?}");
        assert!((v - 0.25).abs() < 1e-12, "{v}");
    }

    #[test]
    fn nelder_mead_starts_from_a_simplex_with_volume_also_on_a_bound() {
        // The first n + 1 points evaluated are the start and one vertex per coordinate, a step
        // from it: inwards where the start sits on a bound (a vertex pushed outwards would be
        // projected back onto the start, and the simplex would lose that dimension).
        let (lo, hi, step) = ([-1.0, -1.0, -1.0], [1.0, 1.0, 1.0], 0.25);
        for start in [
            [-1.0, 0.3, 1.0],
            [0.2, -1.0, 0.5],
            [0.0, 0.0, 0.0],
            [1.0, 1.0, -1.0],
        ] {
            let mut points: Vec<Vec<f64>> = Vec::new();
            let f = |x: &[f64]| {
                points.push(x.to_vec());
                x.iter().map(|v| (v - 0.1).powi(2)).sum::<f64>()
            };
            nelder_mead_min(f, &start, &lo, &hi, step, 1e-9, 200);
            assert_eq!(points[0], start.to_vec(), "the start first");
            for i in 0..3 {
                let vertex = &points[1 + i];
                // The first run steps towards +x_i, inwards from the upper bound.
                let inward = if start[i] == hi[i] { -step } else { step };
                let mut expected = start.to_vec();
                expected[i] += inward;
                assert_eq!(vertex, &expected, "start {start:?}, coordinate {i}");
            }
        }
    }

    #[test]
    fn after_converging_onto_a_corner_the_restart_steps_inwards_from_it() {
        // A linear function falls towards the corner (5, 5), where the first run ends (moves
        // are projected onto the box). The restart steps the other way (-step): inwards, so
        // its vertices are the corner minus the step in each coordinate, also for a step
        // longer than 1.
        let step = 1.5;
        let mut points: Vec<Vec<f64>> = Vec::new();
        let f = |x: &[f64]| {
            points.push(x.to_vec());
            -(x[0] + x[1])
        };
        let (x, _) = nelder_mead_min(f, &[0.0, 0.0], &[-5.0; 2], &[5.0; 2], step, 1e-9, 500);
        assert_eq!(x, vec![5.0, 5.0]);
        for vertex in [[5.0 - step, 5.0], [5.0, 5.0 - step]] {
            assert!(
                points.iter().any(|p| p[..] == vertex[..]),
                "the restart's vertex {vertex:?} was evaluated"
            );
        }
    }

    #[test]
    fn the_search_stops_at_its_budget_of_evaluations() {
        // On a function that falls at every call every trial improves, so each iteration is a
        // reflection and an expansion: two evaluations after the n + 1 of the first simplex
        // (3 in two dimensions). The budget is checked before each iteration: a budget the
        // count meets at a check (an odd one here) is met exactly, an even one is passed by 1.
        for (budget, expected) in [(101, 101), (100, 101), (7, 7)] {
            let mut calls = 0usize;
            let f = |_: &[f64]| {
                calls += 1;
                -(calls as f64)
            };
            nelder_mead_min(f, &[0.0, 0.0], &[-1e9; 2], &[1e9; 2], 0.5, 1e-9, budget);
            assert_eq!(calls, expected, "budget {budget}");
        }
    }

    #[test]
    fn the_simplex_search_converges_at_its_known_cost() {
        // Nelder-Mead's reflection, expansion, the two contractions and the shrink together
        // set its cost; a search that has lost one still converges on these (restarts), but
        // slower. Rosenbrock's valley from (-1.2, 1) and an ill-conditioned quadratic in four
        // dimensions (curvatures 1 to 1000), to 1e-10 in x. Observed 390 and 1217 evaluations
        // (and 448 on a kinked valley, 788 on a sharp ridge); reason for the bounds, 1.25 times
        // those: the method is deterministic; the mutations of its step rules this catches cost
        // 1.3 to 9 times as much or end elsewhere (some others change only the path, which
        // tests/simplex_rules.rs checks against the rules themselves).
        let rosenbrock = |x: &[f64]| 100.0 * (x[1] - x[0] * x[0]).powi(2) + (1.0 - x[0]).powi(2);
        let quadratic = |x: &[f64]| {
            x.iter()
                .enumerate()
                .map(|(i, v)| 10f64.powi(i as i32) * (v - 0.25).powi(2))
                .sum::<f64>()
        };
        // (name, function, start, the minimum's coordinates, the evaluation bound)
        type Case<'a> = (&'a str, &'a dyn Fn(&[f64]) -> f64, Vec<f64>, f64, usize);
        // A valley with a kink along |x - 1/4| = |y - 1/4| (where shrinks happen): minimum 0
        // at (0.25, 0.25).
        let kink = |x: &[f64]| (x[0] - 0.25).abs().max((x[1] - 0.25).abs()) + (x[0] - x[1]).powi(2);
        // A sharp ridge along y = |x| (where the contractions fail and the simplex shrinks):
        // minimum 0 at (0.5, 0.5).
        let ridge = |x: &[f64]| 10.0 * (x[1] - x[0].abs()).abs() + (x[0] - 0.5).powi(2);
        let cases: [Case; 4] = [
            ("ridge", &ridge, vec![-1.3, 2.1], 0.5, 985),
            ("kink", &kink, vec![-1.3, 2.1], 0.25, 560),
            ("rosenbrock", &rosenbrock, vec![-1.2, 1.0], 1.0, 490),
            (
                "quadratic",
                &quadratic,
                vec![0.3, -0.7, 0.9, 0.1],
                0.25,
                1520,
            ),
        ];
        for (name, f, start, minimum, bound) in cases {
            let mut calls = 0usize;
            let n = start.len();
            let counted = |x: &[f64]| {
                calls += 1;
                f(x)
            };
            let (x, _) = nelder_mead_min(
                counted,
                &start,
                &vec![-5.0; n],
                &vec![5.0; n],
                0.5,
                1e-10,
                100_000,
            );
            let error = x.iter().fold(0.0f64, |m, v| m.max((v - minimum).abs()));
            eprintln!("{name}: {calls} evaluations, error {error:.1e}");
            // The minimum to ~sqrt(eps) of its curvature's scale (f is flat below that).
            assert!(error < 1e-6, "{name}: {x:?}");
            assert!(
                calls <= bound,
                "{name}: {calls} evaluations (at most {bound})"
            );
        }
    }
}
