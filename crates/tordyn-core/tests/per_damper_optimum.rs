//! The per-damper optimum of eq. (5.1) (`per_damper`, `tordyn optimize --per-damper`): one
//! coefficient per damper minimizing the worst case over band and sensors. Checked on
//! closed-form receptances against two independent references: the Den Hartog closed form
//! where the dampers act on decoupled systems, and a brute-force grid with refinement where
//! both dampers act on both modes.

use num_complex::Complex64;
use std::f64::consts::PI;
use tordyn_core::control::open_loop::{optimize, worst_case, OptimumProblem};
use tordyn_core::frequency_response::{FrfError, Response};
use tordyn_core::model::{SensorKind, StationId};

/// The untuned viscous ring of physics-notes §4 as an impedance on its primary:
/// `z = i w d (-w^2 J_d) / (i w d - w^2 J_d)`.
fn ring(omega_rad_s: f64, d: f64, j_ring: f64) -> Complex64 {
    let iwd = Complex64::new(0.0, omega_rad_s * d);
    let inertial = Complex64::from(-omega_rad_s * omega_rad_s * j_ring);
    iwd * inertial / (iwd + inertial)
}

/// Two independent Den Hartog systems (physics-notes §4): primary J_s on a spring k_s with a
/// ring mu J_s, damper s in system s; the sensor `Angle { station: s }` reads system s:
/// `H = 1 / (k - w^2 J + z)`.
struct TwoDenHartog {
    /// (J kg m^2, k N m/rad, mu) per system.
    systems: [(f64, f64, f64); 2],
}

impl Response for TwoDenHartog {
    fn response(
        &self,
        _input: StationId,
        sensor: &SensorKind,
        damper_d: &[f64],
        omega_rad_s: f64,
    ) -> Result<Complex64, FrfError> {
        let SensorKind::Angle { station } = *sensor else {
            unreachable!("the tests read angles only")
        };
        let (j, k, mu) = self.systems[station];
        let w = omega_rad_s;
        Ok(1.0 / (k - w * w * j + ring(w, damper_d[station], mu * j)))
    }
}

/// Two primaries in a chain, ground -k1- J1 -k12- J2, a ring on each (damper s on primary s),
/// the unit torque on J1; `Angle { station: s }` reads primary s. Both modes move both
/// primaries, so each damper acts on both peaks.
struct TwoMassChain {
    j: [f64; 2],
    k1: f64,
    k12: f64,
    /// Ring inertia on each primary, kg m^2.
    j_ring: [f64; 2],
}

impl Response for TwoMassChain {
    fn response(
        &self,
        _input: StationId,
        sensor: &SensorKind,
        damper_d: &[f64],
        omega_rad_s: f64,
    ) -> Result<Complex64, FrfError> {
        let SensorKind::Angle { station } = *sensor else {
            unreachable!("the tests read angles only")
        };
        let w = omega_rad_s;
        let a = self.k1 + self.k12 - w * w * self.j[0] + ring(w, damper_d[0], self.j_ring[0]);
        let b = self.k12 - w * w * self.j[1] + ring(w, damper_d[1], self.j_ring[1]);
        // [[a, -k12], [-k12, b]] theta = [1, 0] by Cramer's rule.
        let det = a * b - self.k12 * self.k12;
        Ok(if station == 0 {
            b / det
        } else {
            self.k12 / det
        })
    }
}

fn problem(band_hz: (f64, f64), scan_step_hz: f64) -> OptimumProblem {
    OptimumProblem {
        input: 0,
        sensors: vec![
            ("one".into(), SensorKind::Angle { station: 0 }),
            ("two".into(), SensorKind::Angle { station: 1 }),
        ],
        band_hz,
        scan_step_hz,
        dampers: 2,
        per_damper: false,
        d_range: (1e-3, 1e3),
        resonances_hz: Vec::new(),
    }
}

#[test]
fn per_damper_optimum_of_two_independent_systems_is_the_dominant_den_hartog_optimum() {
    // Equal mass ratios 0.25, system one 2 % softer (so its optimum peak is the larger one),
    // system two ten times lighter (32 Hz): its optimal coefficient is a third of system one's,
    // so no common coefficient is optimal for both. Per damper, the worst case is system one's
    // closed-form optimum |X| = (1 + 2 / mu) / k at d0 = 2 zeta J_d w_n,
    // zeta = 1 / sqrt(2 (1 + mu)(2 + mu)), whatever the other damper does as long as system
    // two stays below it. At the common optimum the two systems' peaks are equal and moving
    // one coefficient alone lowers only one of them: coordinate descent stalled there.
    let k1 = 0.05 * (2.0 * PI * 10.0f64).powi(2);
    let systems = [(0.05, k1, 0.25), (0.005, k1 / 0.98, 0.25)];
    let r = TwoDenHartog { systems };
    let mut p = problem((4.0, 60.0), 0.02);
    let peak = |(_, k, mu): (f64, f64, f64)| (1.0 + 2.0 / mu) / k;
    let d_opt = |(j, k, mu): (f64, f64, f64)| {
        2.0 / (2.0 * (1.0 + mu) * (2.0 + mu)).sqrt() * mu * j * (k / j).sqrt()
    };
    let common = optimize(&r, &p).unwrap();
    p.per_damper = true;
    let per = optimize(&r, &p).unwrap();
    let d = &per.optimal_damping_nms_per_rad;
    let (exact, d0) = (peak(systems[0]), d_opt(systems[0]));
    let value_error = (per.worst_case.max_frf - exact) / exact;
    let d_error = (d[0] - d0) / d0;
    eprintln!(
        "common {:.9e}, per damper {:.9e} at {d:?} ({} evaluations); closed form {exact:.9e} at \
         d0 = {d0:.9}: errors {value_error:.2e} in the worst case, {d_error:.2e} in d0",
        common.worst_case.max_frf, per.worst_case.max_frf, per.evaluations
    );
    // Den Hartog's optimum is a smooth minimum of the peak over d (one fixed point): the value
    // is at rounding (5e-16 observed; 1e-13 leaves room for the (1e-7)^2 of the search's
    // stopping width in ln d times the curvature), and d is fixed by the value only to
    // ~sqrt(eps) ~ 1e-8 (4e-9 observed), below the 1e-7 stopping width: 1e-6.
    assert!(value_error.abs() < 1e-13, "{value_error:e}");
    assert!(d_error.abs() < 1e-6, "{d:?} vs {d0}");
    // The per-damper result is one a common value cannot reach (this is what makes the test
    // see the per-damper search at all).
    assert!(common.worst_case.max_frf > 1.1 * exact, "{common:?}");
}

/// min over ln d of `cost` by brute force: a 41 x 41 grid over the box, then grids of 21 x 21
/// over the four cells around the best point so far, until the cells are below `width` in
/// ln d. Returns (d, value).
fn brute_force_min(
    mut cost: impl FnMut(&[f64]) -> f64,
    ln_box: (f64, f64),
    width: f64,
) -> ([f64; 2], f64) {
    let mut best = ([0.0; 2], f64::INFINITY);
    let (mut lo, mut hi) = ([ln_box.0; 2], [ln_box.1; 2]);
    let mut points = 41;
    loop {
        let cell = (hi[0] - lo[0]) / (points - 1) as f64;
        for i in 0..points {
            for j in 0..points {
                let x = [
                    lo[0] + (hi[0] - lo[0]) * i as f64 / (points - 1) as f64,
                    lo[1] + (hi[1] - lo[1]) * j as f64 / (points - 1) as f64,
                ];
                let v = cost(&[x[0].exp(), x[1].exp()]);
                if v < best.1 {
                    best = (x, v);
                }
            }
        }
        if cell < width {
            return ([best.0[0].exp(), best.0[1].exp()], best.1);
        }
        for k in 0..2 {
            lo[k] = (best.0[k] - 2.0 * cell).max(ln_box.0);
            hi[k] = (best.0[k] + 2.0 * cell).min(ln_box.1);
        }
        points = 21;
    }
}

#[test]
fn per_damper_optimum_of_a_two_mass_chain_is_the_brute_force_minimum() {
    // Both dampers act on both modes (about 8 and 31 Hz) and on both sensors; ring mass ratios
    // 0.3 on J1 and 0.05 on J2 want different coefficients. No closed form: the reference is a
    // brute-force search of the worst case over the (ln d1, ln d2) plane.
    let r = TwoMassChain {
        j: [0.05, 0.02],
        k1: 0.05 * (2.0 * PI * 10.0f64).powi(2),
        k12: 0.02 * (2.0 * PI * 25.0f64).powi(2),
        j_ring: [0.3 * 0.05, 0.05 * 0.02],
    };
    let mut p = problem((1.0, 60.0), 0.05);
    let common = optimize(&r, &p).unwrap();
    p.per_damper = true;
    let per = optimize(&r, &p).unwrap();
    let (d_ref, v_ref) = brute_force_min(
        |d| worst_case(&r, &p, d).unwrap().max_frf,
        (p.d_range.0.ln(), p.d_range.1.ln()),
        1e-8,
    );
    let error = (per.worst_case.max_frf - v_ref) / v_ref;
    eprintln!(
        "common {:.9e} at {:?}; per damper {:.9e} at {:?} ({} evaluations); brute force \
         {v_ref:.9e} at {d_ref:?}: relative difference {error:.2e}",
        common.worst_case.max_frf,
        common.optimal_damping_nms_per_rad,
        per.worst_case.max_frf,
        per.optimal_damping_nms_per_rad,
        per.evaluations
    );
    // The minimum is smooth here (both searches agree on d to 1e-7): both values are at
    // rounding (2.5e-16 observed) plus the square of the stopping widths, 1e-7 (the optimizer)
    // and 1e-8 (the grid) in ln d. (At a V-shaped min-max optimum the agreement would be only
    // ~1e-7, the optimizer's documented OPTIMUM_TOLERANCE of 1e-6.)
    assert!(error.abs() < 1e-12, "{error:e}");
    for (a, b) in per.optimal_damping_nms_per_rad.iter().zip(d_ref) {
        assert!(((a - b) / b).abs() < 1e-6, "{a} vs {b}");
    }
    assert!(common.worst_case.max_frf > 1.01 * v_ref, "{common:?}");
}

#[test]
fn per_damper_with_one_damper_is_the_common_optimum() {
    // One coefficient has no per-damper freedom: the search is the common one, with the same
    // result and cost (no simplex search on top of the golden section).
    let k1 = 0.05 * (2.0 * PI * 10.0f64).powi(2);
    let r = TwoDenHartog {
        systems: [(0.05, k1, 0.25), (0.05, k1, 0.25)],
    };
    let mut p = problem((4.0, 30.0), 0.02);
    p.sensors.truncate(1);
    p.dampers = 1;
    let common = optimize(&r, &p).unwrap();
    p.per_damper = true;
    let per = optimize(&r, &p).unwrap();
    assert_eq!(per, common);
}

/// A worst case that falls with every FRF call, whatever d: each new point beats every
/// earlier one, so no search can converge on it (the simplex expands without end).
struct FallingWithEveryCall(std::sync::atomic::AtomicUsize);

impl Response for FallingWithEveryCall {
    fn response(
        &self,
        _input: StationId,
        _sensor: &SensorKind,
        _damper_d: &[f64],
        _omega_rad_s: f64,
    ) -> Result<Complex64, FrfError> {
        let calls = self.0.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        Ok(Complex64::from(1.0 / (1.0 + calls as f64)))
    }
}

#[test]
fn a_per_damper_search_that_cannot_converge_stops_at_its_budget() {
    // The documented budget: 1000 worst-case evaluations per damper after the common optimum
    // (the simplex search checks it before each step, so it overshoots by at most the three
    // points of one step of two coefficients).
    let mut p = problem((1.0, 2.0), 0.5);
    p.sensors.truncate(1);
    let common = optimize(&FallingWithEveryCall(Default::default()), &p).unwrap();
    p.per_damper = true;
    let per = optimize(&FallingWithEveryCall(Default::default()), &p).unwrap();
    let extra = per.evaluations - common.evaluations;
    eprintln!(
        "{} common evaluations, {extra} more per damper",
        common.evaluations
    );
    assert!((2000..=2000 + 3).contains(&extra), "{extra}");
}
