//! The per-frequency optimum map i0(f) (control/schedule.rs) against the closed form of a
//! primary inertia with a viscous ring (Den Hartog's setting, physics-notes §4), against an
//! independent dense scan of d, and against the constant optimum of eq. (5.1).

mod common;

use common::{lab_rig, model};
use num_complex::Complex64;
use std::f64::consts::PI;
use tordyn_core::control::open_loop::{optimize, OptimumProblem};
use tordyn_core::control::schedule::{optimum_map, Bound, MapProblem, OptimumMap};
use tordyn_core::frequency_response::{evaluator, Path, Response};
use tordyn_core::model::Model;

/// Primary inertia `J` on a spring `k` to ground, rings on it through viscous d; mu = 0.25.
const J: f64 = 0.05;
const K: f64 = 2.0e4;
const JR: f64 = 0.0125;
/// The characteristic: d from 0.3 (0 A) to 10 N m s/rad (1 A); Den Hartog's optimum for
/// mu = 0.25, d = 2 J_r w_n zeta_opt = 6.67, lies inside.
const D_ZERO: f64 = 0.3;
const D_MAX: f64 = 10.0;

fn primary_with_rings(rings: &[f64]) -> Model {
    let mut s = format!(
        "[[station]]\nname = \"ground\"\nfixed = true\n[[station]]\nname = \"primary\"\n\
         [[coupling]]\nname = \"spring\"\nfrom = \"ground\"\nto = \"primary\"\nstiffness_nm_per_rad = {K:e}\n\
         [[rigid_body]]\nname = \"J\"\nstation = \"primary\"\ninertia_kg_m2 = {J:e}\n\
         [[characteristic]]\nname = \"viscous\"\ncurrent_a = [0.0, 0.5, 1.0]\nfriction_torque_nm = [0.0, 0.0, 0.0]\nviscous_damping_nms_per_rad = [{D_ZERO:e}, 0.6, {D_MAX:e}]\n\
         [[sensor]]\nname = \"angle\"\nkind = \"angle\"\nstation = \"primary\"\n"
    );
    for (k, jr) in rings.iter().enumerate() {
        s += &format!(
            "[[damper]]\nname = \"ring-{k}\"\nstation = \"primary\"\nring_inertia_kg_m2 = {jr:e}\ncharacteristic = \"viscous\"\n"
        );
    }
    model(&s)
}

/// Closed form of the one-ring train: `[[K - w^2 J + i w d, -i w d], [-i w d, -w^2 J_r + i w d]]
/// [Theta; Theta_r] = [1; 0]` by Cramer's rule, rad per N m.
fn closed_form(w: f64, d: f64) -> Complex64 {
    let iwd = Complex64::new(0.0, w * d);
    let a = Complex64::new(K - w * w * J, 0.0) + iwd;
    let b = Complex64::new(-w * w * JR, 0.0) + iwd;
    b / (a * b - iwd * iwd)
}

fn wn() -> f64 {
    (K / J).sqrt()
}

fn problem(
    m: &Model,
    sensor: &str,
    input: &str,
    frequency_hz: Vec<f64>,
    per_damper: bool,
) -> MapProblem {
    MapProblem {
        input: m.station(input).unwrap(),
        sensor: (sensor.into(), m.sensor(sensor).unwrap().kind),
        frequency_hz,
        per_damper,
    }
}

/// min over d of |H| by an independent dense scan: 2000 points in ln d over the range (and
/// its ends), then a parabola through the best point and its neighbours in ln d, kept only
/// where it lowers the value (bisection-free local refinement).
fn dense_minimum(h: impl Fn(f64) -> f64, lo: f64, hi: f64) -> (f64, f64) {
    let n = 2000;
    let xs: Vec<f64> = (0..n)
        .map(|k| (lo.ln() + (hi.ln() - lo.ln()) * k as f64 / (n - 1) as f64).exp())
        .collect();
    let vs: Vec<f64> = xs.iter().map(|&d| h(d)).collect();
    let k = (0..n).min_by(|&a, &b| vs[a].total_cmp(&vs[b])).unwrap();
    let mut best = (xs[k], vs[k]);
    if k > 0 && k + 1 < n {
        // Successive parabolic steps on the bracket (x_{k-1}, x_k, x_{k+1}) in ln d.
        let (mut a, mut b, mut c) = (xs[k - 1].ln(), xs[k].ln(), xs[k + 1].ln());
        for _ in 0..40 {
            let (fa, fb, fc) = (h(a.exp()), h(b.exp()), h(c.exp()));
            let den = (b - a) * (fb - fc) - (b - c) * (fb - fa);
            if den == 0.0 {
                break;
            }
            let x = b - 0.5 * ((b - a).powi(2) * (fb - fc) - (b - c).powi(2) * (fb - fa)) / den;
            if !(x > a && x < c) {
                break;
            }
            let fx = h(x.exp());
            if fx < best.1 {
                best = (x.exp(), fx);
            }
            if x < b {
                (a, b, c) = if fx < fb { (a, x, b) } else { (x, b, c) };
            } else {
                (a, b, c) = if fx < fb { (b, x, c) } else { (a, b, x) };
            }
            if c - a < 1e-13 {
                break;
            }
        }
    }
    best
}

/// `f` for `g = w / w_n`, Hz.
fn hz(g: f64) -> f64 {
    g * wn() / (2.0 * PI)
}

fn mu() -> f64 {
    JR / J
}

/// Den Hartog's invariant point P, `g_P = sqrt(2 / (2 + mu))` (physics-notes §4).
fn g_p() -> f64 {
    (2.0 / (2.0 + mu())).sqrt()
}

#[test]
fn one_ring_map_is_the_closed_form_free_below_p_and_locked_above() {
    // With one ring on an undamped primary, |H|^2 is a ratio of two linear functions of d^2
    // (schedule.rs): at each frequency the response is monotone in d, increasing where the free
    // ring's 1 / |1 - g^2| is below the locked ring's 1 / |1 - (1 + mu) g^2| (g < g_P: the ring
    // adds inertia, stiffness-controlled side: keep it free, 0 A) and decreasing above (mass
    // side: lock it, i_max). So d*(f) is d(0 A) below P and d(i_max) above, both flagged as
    // optima outside the realizable range.
    let m = primary_with_rings(&[JR]);
    let r = evaluator(&m, Path::Fem, hz(2.5)).unwrap();
    let gs: Vec<f64> = (1..=200).map(|k| 0.01 * k as f64 - 0.0037).collect();
    let map = optimum_map(
        &m,
        r.as_ref(),
        &problem(
            &m,
            "angle",
            "primary",
            gs.iter().map(|&g| hz(g)).collect(),
            false,
        ),
    )
    .unwrap();
    let mut worst = 0.0f64;
    for (q, &g) in map.points.iter().zip(&gs) {
        let w = 2.0 * PI * q.frequency_hz;
        let (d, i, bound) = if g < g_p() {
            (D_ZERO, 0.0, Bound::BelowRange)
        } else {
            (D_MAX, 1.0, Bound::AboveRange)
        };
        assert_eq!(q.d_opt_nms_per_rad, vec![d], "g = {g}");
        assert_eq!(q.current_a, vec![i], "g = {g}");
        assert_eq!(q.bound, vec![bound], "g = {g}");
        for (value, d) in [
            (q.response_opt, d),
            (q.response_zero_current, D_ZERO),
            (q.response_max_current, D_MAX),
        ] {
            let exact = closed_form(w, d).norm();
            worst = worst.max((value - exact).abs() / exact);
        }
    }
    eprintln!(
        "one ring: worst relative error of the map's responses against the closed form {worst:.2e}"
    );
    // Reason: no shaft, so the FEM path is the 2 x 2 closed form up to the rounding of its
    // solve (observed <= 1e-14 in tests/frf_phase.rs), so 1e-12.
    assert!(worst < 1e-12, "{worst:e}");
}

#[test]
fn at_the_invariant_point_every_setting_gives_one_plus_two_over_mu() {
    // All of Den Hartog's curves pass through P with |X / X_st| = 1 + 2 / mu: there the map's
    // three responses coincide, at (1 + 2 / mu) / K rad per N m, and the tie goes to 0 A.
    let m = primary_with_rings(&[JR]);
    let r = evaluator(&m, Path::Fem, hz(2.5)).unwrap();
    let map = optimum_map(
        &m,
        r.as_ref(),
        &problem(&m, "angle", "primary", vec![hz(g_p())], false),
    )
    .unwrap();
    let q = &map.points[0];
    let exact = (1.0 + 2.0 / mu()) / K;
    for v in [
        q.response_opt,
        q.response_zero_current,
        q.response_max_current,
    ] {
        eprintln!("at P: {v:.15e} vs (1 + 2 / mu) / K = {exact:.15e}");
        // Reason: the rounding of g_P's frequency (1e-16) moves |H| by ~1e-16 times its slope
        // in g (~50 here), and of the solve ~1e-14: 1e-11.
        assert!((v - exact).abs() < 1e-11 * exact, "{v:e} vs {exact:e}");
    }
}

/// The FRF magnitude of the map's sensor at `f_hz` for coefficients `d`.
fn magnitude(r: &dyn Response, p: &MapProblem, f_hz: f64, d: &[f64]) -> f64 {
    r.response(p.input, &p.sensor.1, d, 2.0 * PI * f_hz)
        .unwrap()
        .norm()
}

#[test]
fn lab_rig_map_equals_a_dense_scan_of_d_including_interior_optima() {
    // The rig (two rings sharing d, shaft and coupling damping) has optima inside the range
    // (near 37-43 and 73-91 Hz); the map must find them and the ends elsewhere.
    let rig = lab_rig();
    let r = evaluator(&rig, Path::Exact, 150.0).unwrap();
    let grid: Vec<f64> = (1..=75).map(|k| 2.0 * k as f64 - 0.7).collect();
    let p = problem(&rig, "torque-meter-I", "brake", grid, false);
    let map = optimum_map(&rig, r.as_ref(), &p).unwrap();
    let range = map.ranges[0];
    let (lo, hi) = (
        range.d_zero_current_nms_per_rad,
        range.d_max_current_nms_per_rad,
    );
    let (mut interior, mut worst_value, mut worst_d) = (0, 0.0f64, 0.0f64);
    for q in &map.points {
        let h = |d: f64| magnitude(r.as_ref(), &p, q.frequency_hz, &[d, d]);
        let (d_dense, v_dense) = dense_minimum(h, lo, hi);
        // The map's value is the true minimum (to rounding); the scan's is an upper bound.
        let excess = (q.response_opt - v_dense) / v_dense;
        worst_value = worst_value.max(excess);
        if q.bound[0] == Bound::Interior {
            interior += 1;
            worst_d = worst_d.max((q.d_opt_nms_per_rad[0] / d_dense).ln().abs());
        }
        // Reason: both are minima of one smooth function; the map's is refined to 1e-10 in
        // ln d, the scan's by parabolas: their values differ by rounding (observed below).
        assert!(
            excess < 1e-12,
            "{} Hz: map {:e} above the dense scan {v_dense:e} (d {:?} vs {d_dense})",
            q.frequency_hz,
            q.response_opt,
            q.d_opt_nms_per_rad
        );
    }
    eprintln!("lab rig: {interior} interior optima; map above the dense scan by at most {worst_value:.2e} relative; interior d* differ by at most {worst_d:.2e} in ln d");
    assert!(interior >= 5, "the rig's interior optima: {interior}");
    // Reason: at a smooth minimum |H| is flat to second order, so the argmin is determined only
    // to ~sqrt(rounding / curvature) ~ 1e-7 relative; 1e-5 is that with a margin.
    assert!(worst_d < 1e-5, "{worst_d:e}");
}

#[test]
fn per_damper_map_is_no_worse_than_common_and_than_a_two_dimensional_scan() {
    let rig = lab_rig();
    let r = evaluator(&rig, Path::Exact, 150.0).unwrap();
    let grid: Vec<f64> = vec![20.3, 39.7, 47.3, 54.4, 80.1, 88.9, 112.7];
    let common = optimum_map(
        &rig,
        r.as_ref(),
        &problem(&rig, "torque-meter-I", "brake", grid.clone(), false),
    )
    .unwrap();
    let p = problem(&rig, "torque-meter-I", "brake", grid, true);
    let each = optimum_map(&rig, r.as_ref(), &p).unwrap();
    let range = each.ranges[0];
    let (lo, hi) = (
        range.d_zero_current_nms_per_rad,
        range.d_max_current_nms_per_rad,
    );
    let n = 120;
    let ds: Vec<f64> = (0..n)
        .map(|k| (lo.ln() + (hi.ln() - lo.ln()) * k as f64 / (n - 1) as f64).exp())
        .collect();
    for (c, q) in common.points.iter().zip(&each.points) {
        let mut scan = f64::INFINITY;
        for &a in &ds {
            for &b in &ds {
                scan = scan.min(magnitude(r.as_ref(), &p, q.frequency_hz, &[a, b]));
            }
        }
        eprintln!(
            "{} Hz: per damper {:.6e} at d {:?}, common {:.6e}, 2-D scan {scan:.6e}",
            q.frequency_hz, q.response_opt, q.d_opt_nms_per_rad, c.response_opt
        );
        // Reason: the descent starts from the common optimum and only accepts decreases; a
        // 120 x 120 scan cannot beat a true minimum (rounding 1e-12 relative).
        assert!(q.response_opt <= c.response_opt * (1.0 + 1e-12));
        assert!(
            q.response_opt <= scan * (1.0 + 1e-12),
            "{} Hz: {:e} vs scan {scan:e}",
            q.frequency_hz,
            q.response_opt
        );
    }
}

#[test]
fn the_per_frequency_optimum_is_never_above_the_constant_eq_5_1_optimum() {
    for (m, sensor, input, band, path) in [
        (
            primary_with_rings(&[JR]),
            "angle",
            "primary",
            (1.0, hz(2.0)),
            Path::Fem,
        ),
        (
            lab_rig(),
            "torque-meter-I",
            "brake",
            (1.0, 150.0),
            Path::Exact,
        ),
    ] {
        let r = evaluator(&m, path, band.1).unwrap();
        let grid: Vec<f64> = (0..=300)
            .map(|k| band.0 + (band.1 - band.0) * k as f64 / 300.0)
            .collect();
        let p = problem(&m, sensor, input, grid, false);
        let map = optimum_map(&m, r.as_ref(), &p).unwrap();
        let range = map.ranges[0];
        let constant = optimize(
            r.as_ref(),
            &OptimumProblem {
                input: p.input,
                sensors: vec![p.sensor.clone()],
                band_hz: band,
                scan_step_hz: (band.1 - band.0) / 1500.0,
                dampers: m.dampers.len(),
                per_damper: false,
                d_range: (
                    range.d_zero_current_nms_per_rad,
                    range.d_max_current_nms_per_rad,
                ),
                resonances_hz: Vec::new(),
            },
        )
        .unwrap();
        let d0 = &constant.optimal_damping_nms_per_rad;
        let (mut worst, mut gain) = (f64::NEG_INFINITY, 0.0f64);
        for q in &map.points {
            let at_d0 = magnitude(r.as_ref(), &p, q.frequency_hz, d0);
            worst = worst.max(q.response_opt / at_d0 - 1.0);
            gain = gain.max(at_d0 / q.response_opt);
        }
        eprintln!("{}: d0 = {:.4}; per-frequency optimum / constant optimum - 1 at most {worst:.2e}; largest gain {gain:.2}x", m.name, d0[0]);
        // Reason: d0 lies in the searched range, so a per-frequency minimum cannot exceed it
        // beyond rounding and the refinement's second-order error (1e-12 relative).
        assert!(worst <= 1e-12, "{worst:e}");
    }
}

#[test]
fn at_the_passive_first_resonance_the_map_locks_the_rings() {
    // At the 0 A peak of the rig's first mode (54.4 Hz with free rings) the excitation sits
    // above that mode's invariant point: adding the ring inertia (locking, lock-up 49 Hz)
    // moves the resonance away, so d* is the largest realizable d (at or above any constant
    // d0 of eq. (5.1), which balances two peaks), clipped there: the flag says so.
    let rig = lab_rig();
    let r = evaluator(&rig, Path::Exact, 150.0).unwrap();
    let p = problem(&rig, "torque-meter-I", "brake", vec![1.0], false);
    let range = tordyn_core::control::schedule::damper_ranges(&rig).unwrap()[0];
    let d_zero = [range.d_zero_current_nms_per_rad; 2];
    let (peak_hz, _) = tordyn_core::numeric::golden_section_min(
        |f| -magnitude(r.as_ref(), &p, f, &d_zero),
        50.0,
        60.0,
        1e-9,
    );
    let p = MapProblem {
        frequency_hz: vec![peak_hz],
        ..p
    };
    let map = optimum_map(&rig, r.as_ref(), &p).unwrap();
    let q = &map.points[0];
    let full = magnitude(
        r.as_ref(),
        &p,
        peak_hz,
        &[range.d_max_current_nms_per_rad; 2],
    );
    eprintln!(
        "0 A peak at {peak_hz:.3} Hz: d* {:?}, i0 {:?}, {:?}; |H| 0 A {:.4} -> {:.4} ({:.2}x)",
        q.d_opt_nms_per_rad,
        q.current_a,
        q.bound,
        q.response_zero_current,
        q.response_opt,
        q.response_zero_current / q.response_opt
    );
    assert!((53.0..56.0).contains(&peak_hz), "{peak_hz}");
    assert_eq!(
        q.d_opt_nms_per_rad,
        vec![range.d_max_current_nms_per_rad; 2]
    );
    assert_eq!(q.current_a, vec![range.max_current_a; 2]);
    assert_eq!(q.bound, vec![Bound::AboveRange; 2]);
    // Reason: the map reads the port block (Woodbury), `full` the per-point solve: they agree
    // to rounding (observed 1e-15 relative), so 1e-12.
    assert!(
        (q.response_opt - full).abs() <= 1e-12 * full,
        "{} vs {full}",
        q.response_opt
    );
    // The reduction by the map at the 0 A peak, as the CLI test checks it.
    assert!(q.response_zero_current / q.response_opt > 5.0);
}

#[test]
fn current_at_interpolates_linearly_and_holds_the_ends() {
    let rig = lab_rig();
    let r = evaluator(&rig, Path::Exact, 150.0).unwrap();
    let grid = vec![30.0, 38.0, 42.0, 48.0, 60.0];
    let map: OptimumMap = optimum_map(
        &rig,
        r.as_ref(),
        &problem(&rig, "torque-meter-I", "brake", grid, false),
    )
    .unwrap();
    let c = |k: usize| map.points[k].current_a[1];
    for k in 0..5 {
        assert_eq!(map.current_at(1, map.points[k].frequency_hz), c(k));
    }
    // A quarter of the way from 38 to 42 Hz, and the ends held outside the grid.
    let quarter = map.current_at(1, 39.0);
    assert!(
        (quarter - (0.75 * c(1) + 0.25 * c(2))).abs() <= 1e-15,
        "{quarter} vs {} {}",
        c(1),
        c(2)
    );
    assert_eq!(map.current_at(1, 1.0), c(0));
    assert_eq!(map.current_at(1, 1e9), c(4));
    assert!(map.current_at(0, f64::NAN).is_nan());
    let mut out = [0.0; 2];
    map.currents_at(39.0, &mut out);
    assert_eq!(out, [map.current_at(0, 39.0), quarter]);
}
