//! The modal model's truncation (paper eq. 3.4): the static (residual-flexibility) correction
//! of the truncated modes against closed forms and the exact dynamic-stiffness path, the mode
//! count chosen from the 1 % target, and the open-loop optimum through the modal path.

mod common;

use common::{lab_rig, model, uniform_shaft};
use tordyn_core::control::open_loop::{optimize, OptimumProblem};
use tordyn_core::frequency_response::exact::ExactResponse;
use tordyn_core::frequency_response::{evaluator, Path, Response};
use tordyn_core::modal::reduced::ModalModel;
use tordyn_core::modal::residual::StaticFlexibility;
use tordyn_core::modal::truncation::{
    estimate, select_modes, truncation_error, Reference, TruncationCheck, TruncationError,
};
use tordyn_core::model::{ElementId, Model};
use tordyn_core::units::hz_to_rad_s;

/// Every sensor of the lab rig, a unit brake torque, 0.25..150 Hz in 0.25 Hz steps, both
/// dampers at 0, 0.2 (0 A), 0.5, 1.0, 1.394 (d0), 2 and 5 N m s/rad.
fn lab_check(rig: &Model) -> TruncationCheck {
    let input = rig.station("brake").unwrap();
    let f = (1..=600).map(|i| 0.25 * i as f64).collect();
    TruncationCheck::every_sensor(rig, input, f, &[0.0, 0.2, 0.5, 1.0, 1.394, 2.0, 5.0])
}

#[test]
fn static_flexibility_of_a_free_shaft_is_the_inertia_relief_closed_form() {
    // Free-free uniform shaft, unit torque at end b: T(x) = x / L exactly (the part [0, x]
    // is accelerated by its share x / L of the load), and the mass-orthogonal angle at b is
    // L / (3 G J), the sum 2 L / (G J pi^2) sum 1/n^2 of the elastic modes.
    let (l, d) = (0.8, 0.03);
    let m = model(&uniform_shaft(l, d, 0.0, 0.0, false));
    let flex = StaticFlexibility::new(&m).unwrap();
    let gj = m.shafts[0].torsional_rigidity_nm2();
    let b = m.station("b").unwrap();
    let a = m.station("a").unwrap();
    // Tolerance: both are sums of a few exact terms, so rounding only.
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * y.abs().max(1e-300);
    assert!(
        close(flex.angle(b, b), l / (3.0 * gj)),
        "{}",
        flex.angle(b, b)
    );
    // Reciprocity and the rigid mode projected out: sum of J-weighted angles is 0 (uniform).
    assert!(close(flex.angle(a, b), flex.angle(b, a)));
    assert!(
        close(flex.angle(a, b), -l / (6.0 * gj)),
        "{}",
        flex.angle(a, b)
    );
    for x in [0.0, 0.2, 0.4] {
        let t = flex.torque(&m, ElementId::Shaft(0), x, b);
        assert!((t - x / l).abs() < 1e-14, "T({x}) = {t}");
    }
}

#[test]
fn static_flexibility_of_a_cantilever_is_l_over_gj() {
    let (l, d) = (0.5, 0.02);
    let m = model(&uniform_shaft(l, d, 0.0, 0.01, true));
    let flex = StaticFlexibility::new(&m).unwrap();
    let gj = m.shafts[0].torsional_rigidity_nm2();
    let b = m.station("b").unwrap();
    assert!((flex.angle(b, b) - l / gj).abs() < 1e-12 * l / gj);
    assert!((flex.torque(&m, ElementId::Shaft(0), 0.3, b) - 1.0).abs() < 1e-12);
}

#[test]
fn static_correction_vanishes_when_every_mode_is_kept() {
    // Discrete chain: its 3 modes are all of them, so the residual G_el - sum is rounding and
    // the corrected and plain modal models agree with the exact path to rounding.
    let m = model(&common::inertia_chain(
        &[0.01, 0.002, 0.03],
        &[4000.0, 9000.0],
    ));
    let all = ModalModel::with_modes(&m, 3).unwrap();
    assert_eq!(all.mode_count(), 3);
    let exact = ExactResponse::new(&m, hz_to_rad_s(500.0));
    let plain = all.clone().without_static_correction();
    let sensor = tordyn_core::model::SensorKind::Angle { station: 0 };
    for f in [1.0, 37.0, 211.0] {
        let w = hz_to_rad_s(f);
        let e = exact.response(2, &sensor, &[], w).unwrap();
        for r in [&all, &plain] {
            let z = r.response(2, &sensor, &[], w).unwrap();
            // Tolerance: the modes are exact to ~1e-13; the residual is a difference of O(1)
            // flexibilities, so rounding times the condition of the chain.
            assert!((z - e).norm() <= 1e-9 * e.norm(), "{f} Hz: {z} vs {e}");
        }
    }
}

#[test]
fn static_correction_makes_few_modes_converge_to_the_exact_frf() {
    let rig = lab_rig();
    let check = lab_check(&rig);
    let exact = ExactResponse::new(&rig, hz_to_rad_s(150.0));
    let reference = Reference::new(&exact, &check).unwrap();
    let all = ModalModel::with_modes(&rig, 8).unwrap();
    eprintln!("N  | error without correction | error with static correction (every sensor, 0-150 Hz, 7 d values)");
    let mut rows = Vec::new();
    for n in [2, 4, 6, 8] {
        let corrected = all.truncated(n);
        let plain = corrected.clone().without_static_correction();
        let with = truncation_error(&corrected, &reference, &check, n, true).unwrap();
        let without = truncation_error(&plain, &reference, &check, n, false).unwrap();
        eprintln!(
            "{n:2} | {:.3e} ({} at {:.2} Hz) | {:.3e} ({} at {:.2} Hz)",
            without.estimated_error,
            without.worst_sensor,
            without.worst_frequency_hz,
            with.estimated_error,
            with.worst_sensor,
            with.worst_frequency_hz
        );
        rows.push((n, without.estimated_error, with.estimated_error));
    }
    for &(n, without, with) in &rows {
        assert!(
            with < without,
            "N = {n}: corrected {with} not below plain {without}"
        );
    }
    // The chosen count meets the target, and the plain truncation at that count does not do
    // better (else the correction would be pointless).
    let (_, chosen) = select_modes(&rig, &check, &|r| r).unwrap();
    eprintln!(
        "chosen: N = {} with estimated error {:.3e} (tried {:?})",
        chosen.modes, chosen.estimated_error, chosen.tried
    );
    assert!(chosen.estimated_error <= 0.01);
    let plain = ModalModel::with_modes(&rig, chosen.modes)
        .unwrap()
        .without_static_correction();
    let plain_error = truncation_error(&plain, &reference, &check, chosen.modes, false).unwrap();
    assert!(
        chosen.estimated_error < plain_error.estimated_error,
        "{} vs plain {}",
        chosen.estimated_error,
        plain_error.estimated_error
    );
}

#[test]
fn modal_path_refuses_when_the_bound_is_too_low() {
    let rig = lab_rig();
    let mut check = lab_check(&rig);
    check.target = 1e-9;
    check.max_modes = 6;
    let result = select_modes(&rig, &check, &|r| r).map(|(_, t)| t);
    match result {
        Err(TruncationError::NotReached {
            max_modes,
            error,
            tried,
            ..
        }) => {
            eprintln!("refused: {max_modes} modes, error {error:.3e}, tried {tried:?}");
            assert_eq!(max_modes, 6);
            assert!(error > 1e-9 && !tried.is_empty());
        }
        Err(e) => panic!("wrong error {e}"),
        Ok(t) => panic!("accepted {t:?}"),
    }
}

/// The lab rig's open-loop optimum problem: torque-meter I, 0.5-150 Hz.
fn lab_problem(rig: &Model) -> OptimumProblem {
    OptimumProblem {
        input: rig.station("brake").unwrap(),
        sensors: vec![(
            "torque-meter-I".into(),
            rig.sensor("torque-meter-I").unwrap().kind,
        )],
        band_hz: (0.1, 150.0),
        scan_step_hz: 0.1,
        dampers: 2,
        per_damper: false,
        d_range: (1e-3, 1e3),
        resonances_hz: Vec::new(),
    }
}

#[test]
fn modal_path_optimum_matches_the_exact_path_on_the_lab_rig() {
    let rig = lab_rig();
    let problem = lab_problem(&rig);
    let exact = optimize(&ExactResponse::new(&rig, hz_to_rad_s(150.0)), &problem).unwrap();
    let modal = optimize(
        evaluator(&rig, Path::Modal, 150.0).unwrap().as_ref(),
        &problem,
    )
    .unwrap();
    // The old default: 6 modes, no correction.
    let old = ModalModel::with_modes(&rig, 6)
        .unwrap()
        .without_static_correction();
    let old = optimize(&old, &problem).unwrap();
    let (de, dm, d6) = (
        exact.optimal_damping_nms_per_rad[0],
        modal.optimal_damping_nms_per_rad[0],
        old.optimal_damping_nms_per_rad[0],
    );
    eprintln!(
        "d0: exact {de:.4}, modal (corrected, chosen N) {dm:.4}, 6 plain modes {d6:.4}; min max |H|: {:.4} / {:.4} / {:.4}",
        exact.worst_case.max_frf, modal.worst_case.max_frf, old.worst_case.max_frf
    );
    // The worst case is what the 1 % target bounds; d0 sits where two peaks are equal, which
    // moves by about the same relative amount when each peak errs by < 1 %.
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    assert!(rel(modal.worst_case.max_frf, exact.worst_case.max_frf) <= 0.01);
    assert!(rel(dm, de) <= 0.01, "d0 modal {dm} vs exact {de}");
    // The defect this replaces: the plain 6-mode model is far off.
    assert!(rel(d6, de) > 0.1, "6 plain modes give {d6}");
}

#[test]
fn time_domain_mode_count_truncation_error_is_available() {
    // `simulate`/`sweep` integrate eq. (3.4) without the static correction with every mode
    // below 1.5 f_max, at least 12: the library states the error that count implies.
    let rig = lab_rig();
    let check = lab_check(&rig);
    let modal = ModalModel::for_band(&rig, 150.0, 1.5, 12)
        .unwrap()
        .without_static_correction();
    let t = estimate(&modal, &check).unwrap();
    eprintln!(
        "time-domain model: {} modes, plain truncation error {:.3e} at {} {:.2} Hz d = {:?}",
        t.modes,
        t.estimated_error,
        t.worst_sensor,
        t.worst_frequency_hz,
        t.worst_damping_nms_per_rad
    );
    assert_eq!(t.modes, modal.mode_count());
    assert!(!t.static_correction);
    assert!(t.estimated_error.is_finite() && t.estimated_error > 0.0);
}

/// The check behind the evaluator's modal path covers what its doc promises: the whole band
/// `(0, f_max]` on the midpoints of 400 equal steps plus `f_max` (never a round fraction of
/// the band, where an undamped resonance could land), every sensor, the first load's station
/// (or the last station without loads), and the optimizer's range 1e-3..1e3 N m s/rad in
/// half decades. A grid shifted out of the band, or a narrower d range, would select a modal
/// model that was never compared with the exact path where it is used.
#[test]
fn the_default_modal_check_covers_the_band_and_the_optimizer_range() {
    use tordyn_core::frequency_response::default_modal_check;
    let rig = lab_rig();
    let f_max = 150.0;
    let check = default_modal_check(&rig, f_max);
    assert_eq!(check.input, rig.loads[0].station);
    assert_eq!(check.sensors.len(), rig.sensors.len());
    let f = &check.frequency_hz;
    assert_eq!(f.len(), 401);
    assert_eq!(f[400], f_max);
    let step = f_max / 400.0;
    // Each point a product and a quotient of exact small integers and f_max: a few ulps of
    // f_max, so 1e-13 of the step.
    let ulps = 1e-13 * step;
    assert!((f[0] - 0.5 * step).abs() < ulps, "first {}", f[0]);
    assert!(
        (f[399] - (f_max - 0.5 * step)).abs() < ulps,
        "last midpoint {}",
        f[399]
    );
    for pair in f[..400].windows(2) {
        assert!((pair[1] - pair[0] - step).abs() < ulps, "{pair:?}");
    }
    let d: Vec<f64> = check.damper_settings.iter().map(|s| s[0]).collect();
    assert!(check
        .damper_settings
        .iter()
        .all(|s| s.len() == rig.dampers.len() && s.iter().all(|&v| v == s[0])));
    assert_eq!(d.len(), 13);
    // powf rounds to an ulp or two.
    assert!(
        (d[0] - 1e-3).abs() < 1e-18 && (d[12] - 1e3).abs() < 1e-12,
        "{d:?}"
    );
    for pair in d.windows(2) {
        assert!((pair[1] / pair[0] - 10f64.sqrt()).abs() < 1e-14, "{pair:?}");
    }
    // Without a load: a unit torque at the last station.
    let bare = model(&common::inertia_chain(&[0.01, 0.02, 0.03], &[1e4, 2e4]));
    assert!(bare.loads.is_empty());
    assert_eq!(default_modal_check(&bare, 50.0).input, 2);
}
