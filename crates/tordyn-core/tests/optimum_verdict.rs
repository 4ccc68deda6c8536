//! The open-loop optimum (eq. 5.1) is judged against the passive dampers (0 A): a damper that
//! cannot help gives "no improvement", never a "reduction" below 1 presented as an optimum.

mod common;

use common::{lab_rig, model};
use tordyn_core::control::open_loop::{
    check_worst_case, compare_with_passive, optimize, worst_case, Improvement, OptimumProblem,
    OPTIMUM_TOLERANCE,
};
use tordyn_core::frequency_response::exact::ExactResponse;
use tordyn_core::frequency_response::Response;
use tordyn_core::model::Model;
use tordyn_core::units::hz_to_rad_s;

/// The optimum on the exact path for sensor `sensor` and a unit torque at `input`, 0.1-150 Hz,
/// with its verdict against passive coefficients `passive`; `None` in place of the verdict
/// when a worst case fails its own check ([`check_worst_case`]: a refusal).
fn verdict(m: &Model, input: &str, sensor: &str, passive: f64) -> (f64, f64, Option<Improvement>) {
    let problem = OptimumProblem {
        input: m.station(input).unwrap(),
        sensors: vec![(sensor.to_string(), m.sensor(sensor).unwrap().kind)],
        band_hz: (0.1, 150.0),
        scan_step_hz: 0.1,
        dampers: m.dampers.len(),
        per_damper: false,
        d_range: (1e-3, 1e3),
        resonances_hz: Vec::new(),
    };
    let r = ExactResponse::new(m, hz_to_rad_s(150.0));
    let opt = optimize(&r as &dyn Response, &problem).unwrap();
    let d = vec![passive; m.dampers.len()];
    let pas = worst_case(&r, &problem, &d).unwrap();
    let reproducible = [
        (&opt.optimal_damping_nms_per_rad, &opt.worst_case),
        (&d, &pas),
    ]
    .iter()
    .all(|(d, w)| {
        let defect = check_worst_case(&r, &problem, d, w, OPTIMUM_TOLERANCE).unwrap();
        if let Some(e) = &defect {
            eprintln!("{}: {e}", m.name);
        }
        defect.is_none()
    });
    let v = reproducible
        .then(|| compare_with_passive(&opt.worst_case, &pas, &d, &problem, OPTIMUM_TOLERANCE));
    eprintln!(
        "{}: optimum {:.9e} at d = {:?}, passive {:.9e}: {v:?}",
        m.name, opt.worst_case.max_frf, opt.optimal_damping_nms_per_rad, pas.max_frf
    );
    (opt.worst_case.max_frf, pas.max_frf, v)
}

#[test]
fn lab_rig_optimum_is_an_improvement() {
    let (opt, pas, v) = verdict(&lab_rig(), "brake", "torque-meter-I", 0.2);
    match v.expect("the lab rig's FRF is smooth") {
        Improvement::Reduced { reduction } => {
            assert!(reduction > 2.0 && (reduction - pas / opt).abs() < 1e-12)
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_ring_without_inertia_cannot_help() {
    // Ring inertia 1e-12 kg m^2: the ring's impedance -w^2 J_r / (1 + i w J_r / d) is below
    // 1e-6 N m/rad at any d in the band, 1e-10 of the train's inertia forces, so every d gives
    // the passive worst case to well within the tolerance.
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/lab-rig.toml"
    ))
    .unwrap()
    .replace("ring_inertia_kg_m2 = 0.004", "ring_inertia_kg_m2 = 1e-12");
    let m = model(&text);
    for sensor in ["torque-meter-I", "torque-meter-II"] {
        let (opt, pas, v) = verdict(&m, "brake", sensor, 0.2);
        assert_eq!(v, Some(Improvement::NoImprovement), "{opt} vs {pas}");
    }
}

#[test]
fn the_near_rigid_chain_is_not_reported_as_an_optimum() {
    // F05: two 1e15 N m/rad couplings; the train turns rigidly in the band. Whatever the
    // accuracy of its FRF, the verdict is "no improvement" or a numerical failure, never an
    // optimum worse than passive.
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/near-rigid.toml"
    ))
    .unwrap();
    let m = model(&text);
    let (opt, pas, v) = verdict(&m, "c", "torque-meter-I", 0.2);
    let Some(v) = v else {
        eprintln!("refused: a worst case failed its own check");
        return;
    };
    // Reproducible: then it must be the rigid train's physics. The link b-c carries the
    // share of the inertia left of it, T = (J_a + J_b + J_e) / (J_tot + J_e) per unit torque
    // at c, with the ring's effective inertia J_e = J_r / (1 + i w J_r / d): largest at the
    // band's lowest frequency (ring most nearly locked), and at least (J_a + J_b) / J_tot (ring
    // free) at any d.
    let (ja, jb, jc, jr) = (0.01, 1e-6, 0.02, 0.002);
    let share = |d: f64, f: f64| {
        let je = num_complex::Complex64::new(jr, 0.0)
            / num_complex::Complex64::new(1.0, hz_to_rad_s(f) * jr / d);
        ((ja + jb + je) / (ja + jb + jc + je)).norm()
    };
    // Tolerance: the couplings' 1e15 N m/rad flexibility changes T by ~1e-15 relative, so
    // the limit is the FRF's accuracy, which a correct solve keeps far below 1e-6.
    assert!((pas - share(0.2, 0.1)).abs() < 1e-6 * pas, "passive {pas}");
    assert!(
        opt >= (ja + jb) / (ja + jb + jc) * (1.0 - 1e-6),
        "optimum {opt}"
    );
    match v {
        Improvement::Reduced { reduction } => assert!(reduction > 1.0 && opt < pas),
        Improvement::NoImprovement => assert!(opt >= pas * (1.0 - OPTIMUM_TOLERANCE)),
        Improvement::Worse { ratio } => panic!("a smooth FRF gave an optimum {ratio}x passive"),
    }
}

#[test]
fn verdict_thresholds_follow_the_tolerance() {
    let problem = OptimumProblem {
        input: 0,
        sensors: vec![],
        band_hz: (1.0, 2.0),
        scan_step_hz: 0.1,
        dampers: 1,
        per_damper: false,
        d_range: (1e-3, 1e3),
        resonances_hz: Vec::new(),
    };
    let case = |v: f64| tordyn_core::control::open_loop::WorstCase {
        max_frf: v,
        peak_frequency_hz: 1.0,
        sensor: String::new(),
        unbounded: false,
        damping_ratio: None,
    };
    let tol = OPTIMUM_TOLERANCE;
    let judge =
        |opt: f64, d: f64| compare_with_passive(&case(opt), &case(1.0), &[d], &problem, tol);
    assert!(matches!(judge(0.5, 0.2), Improvement::Reduced { reduction } if reduction == 2.0));
    assert_eq!(judge(1.0 - 0.5 * tol, 0.2), Improvement::NoImprovement);
    assert_eq!(judge(1.0 + 0.5 * tol, 0.2), Improvement::NoImprovement);
    assert!(matches!(judge(2048.0, 0.2), Improvement::Worse { .. }));
    // Passive outside the searched range: a worse optimum only says the range cannot help.
    assert_eq!(judge(2.0, 0.0), Improvement::NoImprovement);
    // "By more than the tolerance": exactly at either threshold is no verdict.
    assert_eq!(judge(1.0 - tol, 0.2), Improvement::NoImprovement);
    assert_eq!(judge(1.0 + tol, 0.2), Improvement::NoImprovement);
    // The ratios are optimum / passive at any scale of |H| (powers of two: exact).
    let at =
        |opt: f64, pas: f64| compare_with_passive(&case(opt), &case(pas), &[0.2], &problem, tol);
    assert_eq!(at(0.75, 0.25), Improvement::Worse { ratio: 3.0 });
    assert_eq!(at(0.25, 0.75), Improvement::Reduced { reduction: 3.0 });
}
