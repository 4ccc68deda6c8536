//! The ring of an MR damper in the frequency domain (crate docs of `frequency_response`):
//! `ring_impedance` and `ring_angle` against the ring's own equation of motion
//! `-w^2 J_r Theta_r = i w d (Theta_s - Theta_r)`, the energy the dashpot dissipates, and the
//! limits d -> 0 (free ring) and d -> infinity (lock-up: the ring's inertia added), where the
//! textbook quotient overflows or underflows and the Smith form must not. And one coefficient
//! per damper on every path, or an error: a missing one would leave a ring silently uncoupled.

mod common;

use num_complex::Complex64;
use tordyn_core::frequency_response::{evaluator, ring_angle, ring_impedance, FrfError, Path};

/// The grid: frequencies, ring inertias and coefficients over many decades, so both branches
/// of the Smith form (`w d` above and below `w^2 J_r`) are taken.
fn grid() -> impl Iterator<Item = (f64, f64, f64)> {
    let omegas = [0.3, 6.0, 120.0, 2.0e3, 4.5e4];
    let inertias = [1.0e-5, 3.0e-3, 0.4];
    let coefficients = [1.0e-4, 0.02, 1.7, 90.0, 6.0e3];
    omegas.into_iter().flat_map(move |w| {
        inertias
            .into_iter()
            .flat_map(move |j| coefficients.into_iter().map(move |d| (w, j, d)))
    })
}

/// The relative rounding of `Theta_s - Theta_r` (and of what is computed from it): the ring
/// angle is rounded relative to `|Theta_s|`, the difference is `|Theta_s| w^2 J_r / |i w d -
/// w^2 J_r|`, so its condition number is at most `1 + w d / (w^2 J_r)` (large at lock-up,
/// where the ring nearly follows the station).
fn difference_condition(w: f64, j: f64, d: f64) -> f64 {
    1.0 + d / (w * j)
}

#[test]
fn ring_impedance_and_angle_satisfy_the_rings_equation_of_motion() {
    let station = Complex64::from_polar(1.3e-3, 0.7);
    let (mut worst_eom, mut worst_damper, mut worst_textbook) = (0.0f64, 0.0f64, 0.0f64);
    for (w, j, d) in grid() {
        let z = ring_impedance(w, j, d);
        let ring = ring_angle(w, j, d, station);
        // The torque the ring takes from the station, z Theta_s, accelerates the ring
        // (-w^2 J_r Theta_r) and passes through the dashpot (i w d (Theta_s - Theta_r)).
        let torque = z * station;
        let inertial = -w * w * j * ring;
        let dashpot = Complex64::new(0.0, w * d) * (station - ring);
        worst_eom = worst_eom.max((torque - inertial).norm() / torque.norm());
        let damper = (torque - dashpot).norm() / torque.norm();
        worst_damper = worst_damper.max(damper / difference_condition(w, j, d));
        // The quotient as written (no overflow for these values).
        let iwd = Complex64::new(0.0, w * d);
        let textbook = iwd * (-w * w * j) / (iwd - w * w * j);
        worst_textbook = worst_textbook.max((z - textbook).norm() / textbook.norm());
    }
    eprintln!(
        "relative: ring EOM {worst_eom:.1e}, textbook {worst_textbook:.1e}, dashpot {worst_damper:.1e} x its condition"
    );
    // Each side a few complex operations on rounded inputs: a few eps, so 1e-14; the dashpot
    // side the same times the condition of Theta_s - Theta_r.
    assert!(worst_eom < 1e-14, "ring EOM {worst_eom:e}");
    assert!(worst_textbook < 1e-14, "textbook {worst_textbook:e}");
    assert!(worst_damper < 1e-14, "dashpot {worst_damper:e}");
}

#[test]
fn the_power_into_the_ring_is_the_power_its_dashpot_dissipates() {
    // Mean power into the ring, 1/2 Re(conj(i w Theta_s) z Theta_s) = 1/2 w Im(z) |Theta_s|^2,
    // equals the dashpot's 1/2 d w^2 |Theta_s - Theta_r|^2 (the ring's kinetic energy has no
    // mean rate): a conjugated impedance or a flipped sign of its denominator makes it negative.
    let station = Complex64::from_polar(2.0e-3, -1.1);
    let mut worst = 0.0f64;
    for (w, j, d) in grid() {
        let z = ring_impedance(w, j, d);
        let ring = ring_angle(w, j, d, station);
        let into = 0.5 * w * z.im * station.norm_sqr();
        let dissipated = 0.5 * d * w * w * (station - ring).norm_sqr();
        assert!(into > 0.0, "w {w}, J {j}, d {d}: {into}");
        let err = (into - dissipated).abs() / dissipated;
        worst = worst.max(err / difference_condition(w, j, d));
    }
    eprintln!("power balance, relative: {worst:.1e} x the condition of Theta_s - Theta_r");
    // The difference squared: twice its rounding, plus a few operations: 1e-14.
    assert!(worst < 1e-14, "{worst:e}");
}

#[test]
fn lock_up_and_free_ring_limits_hold_where_the_textbook_quotient_overflows() {
    // d = 1e250 N m s/rad: (w d)^2 overflows; the ring is locked, z = -w^2 J_r (1 - t^2) +
    // i w^2 J_r t with t = w J_r / d (t^2 below rounding). d = 1e-250: (w d)^2 underflows; the
    // ring stays still, z = i w d (1 - t^2) - w d t with t = d / (w J_r).
    let (w, j) = (377.0, 0.012);
    let c = w * w * j;
    let locked = ring_impedance(w, j, 1.0e250);
    let t = w * j / 1.0e250;
    assert!((locked.re + c).abs() <= 4.0 * f64::EPSILON * c, "{locked}");
    assert!(
        (locked.im - c * t).abs() <= 4.0 * f64::EPSILON * c * t,
        "{locked}"
    );
    let a = w * 1.0e-250;
    let free = ring_impedance(w, j, 1.0e-250);
    assert!((free.im - a).abs() <= 4.0 * f64::EPSILON * a, "{free}");
    assert!(free.re <= 0.0 && free.re.abs() <= a * (a / c), "{free}");
    // The ring angle in the same limits: locked it follows the station, free it stays at 0.
    // (At 1e100: `ring_angle` divides as num-complex does, through |i w d - w^2 J_r|^2, which
    // overflows near d = 1e150 at this w; the optimizer's range ends at 1e3.)
    let s = Complex64::new(0.3, -0.4);
    let follows = ring_angle(w, j, 1.0e100, s);
    assert!(
        (follows - s).norm() <= 4.0 * f64::EPSILON * s.norm(),
        "{follows}"
    );
    assert_eq!(ring_angle(w, j, 0.0, s), Complex64::new(0.0, 0.0));
}

#[test]
fn at_rest_or_without_ring_or_coupling_the_ring_takes_no_torque() {
    // Static (w = 0): no velocity across the dashpot, no acceleration of the ring. No ring
    // inertia or no coupling: nothing to push against. Exactly 0, not 0/0.
    for (w, j, d) in [
        (0.0, 0.01, 2.0),
        (50.0, 0.0, 2.0),
        (50.0, 0.01, 0.0),
        (0.0, 0.0, 0.0),
    ] {
        let z = ring_impedance(w, j, d);
        assert_eq!(z, Complex64::new(0.0, 0.0), "w {w}, J {j}, d {d}: {z}");
    }
}

#[test]
fn every_path_refuses_a_coefficient_count_that_is_not_one_per_damper() {
    // The lab rig has two dampers. With one value the second ring would be uncoupled (zip
    // stops early), with three the extra one ignored: both refused, naming the counts.
    let rig = common::lab_rig();
    let input = rig.loads[0].station;
    let sensor = rig.sensors[0].kind;
    let w = 2.0 * std::f64::consts::PI * 40.0;
    for path in [Path::Fem, Path::Exact, Path::Modal] {
        let r = evaluator(&rig, path, 150.0).unwrap();
        assert!(
            r.response(input, &sensor, &[0.5, 0.5], w).is_ok(),
            "{path:?}"
        );
        for d in [&[0.5][..], &[0.5, 0.5, 0.5]] {
            let got = r.response(input, &sensor, d, w);
            let want = FrfError::DamperCount {
                expected: 2,
                found: d.len(),
            };
            assert_eq!(got, Err(want), "{path:?}, {} values", d.len());
        }
    }
}
