//! The open-loop optimum of eq. (5.1) against Den Hartog's closed form (physics-notes §4),
//! the FRF limits d -> 0 and d -> infinity, and the lab rig's optimum current.

mod common;

use common::*;
use std::f64::consts::PI;
use tordyn_core::control::open_loop::{optimize, OptimumProblem};
use tordyn_core::damper::Characteristic;
use tordyn_core::frequency_response::{evaluator, Path, Response};
use tordyn_core::modal::reduced::ModalModel;
use tordyn_core::model::{Model, RigidBody};
use tordyn_core::units::hz_to_rad_s;

/// Primary inertia J on a spring k to ground with an untuned viscous ring J_d = mu J.
fn den_hartog(mu: f64) -> (Model, f64, f64, f64) {
    let (j, k, jd) = (0.05, 2.0e4, mu * 0.05);
    let text = format!(
        "[[station]]\nname = \"ground\"\nfixed = true\n[[station]]\nname = \"primary\"\n\
         [[coupling]]\nname = \"spring\"\nfrom = \"ground\"\nto = \"primary\"\nstiffness_nm_per_rad = {k:e}\n\
         [[rigid_body]]\nname = \"J\"\nstation = \"primary\"\ninertia_kg_m2 = {j:e}\n\
         [[characteristic]]\nname = \"viscous\"\ncurrent_a = [0.0, 1.0]\nfriction_torque_nm = [0.0, 0.0]\nviscous_damping_nms_per_rad = [0.0, 10.0]\n\
         [[damper]]\nname = \"ring\"\nstation = \"primary\"\nring_inertia_kg_m2 = {jd:e}\ncharacteristic = \"viscous\"\n\
         [[sensor]]\nname = \"angle\"\nkind = \"angle\"\nstation = \"primary\"\n"
    );
    (model(&text), j, k, jd)
}

#[test]
fn den_hartog_optimum_through_fem_exact_and_modal_paths() {
    for mu in [0.1, 0.25, 1.0] {
        let (m, j, k, jd) = den_hartog(mu);
        let wn = (k / j).sqrt();
        let fn_hz = wn / (2.0 * PI);
        let zeta_opt = 1.0 / (2.0 * (1.0 + mu) * (2.0 + mu)).sqrt();
        let problem = OptimumProblem {
            input: m.station("primary").unwrap(),
            sensors: vec![("angle".into(), m.sensor("angle").unwrap().kind)],
            band_hz: (0.2 * fn_hz, 2.0 * fn_hz),
            scan_step_hz: fn_hz / 400.0,
            dampers: 1,
            per_damper: false,
            d_range: (1e-3, 1e3),
            resonances_hz: Vec::new(),
        };
        for path in [Path::Fem, Path::Exact, Path::Modal] {
            let r = evaluator(&m, path, 2.0 * fn_hz).unwrap();
            let opt = optimize(r.as_ref(), &problem).unwrap();
            let zeta = opt.optimal_damping_nms_per_rad[0] / (2.0 * jd * wn);
            let peak = opt.worst_case.max_frf * k; // |X / X_st|
            eprintln!("mu {mu} {}: zeta {zeta:.6} (closed form {zeta_opt:.6}), max |X/X_st| {peak:.6} (1 + 2/mu = {})", path.as_str(), 1.0 + 2.0 / mu);
            assert!(
                ((zeta - zeta_opt) / zeta_opt).abs() < 1e-4,
                "mu {mu} {path:?}: zeta {zeta} vs {zeta_opt}"
            );
            assert!(
                ((peak - (1.0 + 2.0 / mu)) / (1.0 + 2.0 / mu)).abs() < 1e-4,
                "mu {mu} {path:?}: peak {peak}"
            );
        }
    }
}

/// d -> 0: the rings drop out; d -> infinity: they join their stations as rigid inertia.
#[test]
fn frf_limits_are_the_free_and_locked_ring_trains() {
    let rig = lab_rig();
    let mut free = rig.clone();
    free.dampers.clear();
    let mut locked = free.clone();
    for d in &rig.dampers {
        locked.rigid_bodies.push(RigidBody {
            name: format!("{} ring", d.name),
            station: d.station,
            inertia_kg_m2: d.ring_inertia_kg_m2,
            external_damping_nms_per_rad: 0.0,
        });
    }
    let input = rig.station("brake").unwrap();
    let sensor = rig.sensor("torque-meter-I").unwrap().kind;
    // FEM and exact: the limits hold to rounding. Modal: the free-ring train's 16 modes carry a
    // truncation error of ~1e-5 of the peak (tests/frf_paths.rs), so the limits hold to 1e-3
    // against the exact free and locked trains.
    for path in [Path::Fem, Path::Exact, Path::Modal] {
        let (with, without, rigid, tol) = match path {
            Path::Modal => (
                Box::new(ModalModel::with_modes(&rig, 16).unwrap()) as Box<dyn Response>,
                evaluator(&free, Path::Exact, 150.0).unwrap(),
                evaluator(&locked, Path::Exact, 150.0).unwrap(),
                1e-3,
            ),
            _ => (
                evaluator(&rig, path, 150.0).unwrap(),
                evaluator(&free, path, 150.0).unwrap(),
                evaluator(&locked, path, 150.0).unwrap(),
                1e-6,
            ),
        };
        for f in [20.0, 40.0, 70.0, 100.0, 140.0] {
            let w = hz_to_rad_s(f);
            let small = with.response(input, &sensor, &[1e-9, 1e-9], w).unwrap();
            let big = with.response(input, &sensor, &[1e9, 1e9], w).unwrap();
            let a = without.response(input, &sensor, &[], w).unwrap();
            let b = rigid.response(input, &sensor, &[], w).unwrap();
            assert!(
                (small - a).norm() < tol * a.norm(),
                "{path:?} {f} Hz: d -> 0 gives {small}, free rings {a}"
            );
            assert!(
                (big - b).norm() < tol * b.norm(),
                "{path:?} {f} Hz: d -> inf gives {big}, locked rings {b}"
            );
        }
    }
}

#[test]
fn lab_rig_optimum_is_1_0_to_1_5_nms_per_rad_at_about_1_a() {
    let rig = lab_rig();
    let problem = OptimumProblem {
        input: rig.station("brake").unwrap(),
        sensors: vec![(
            "torque-meter-I".into(),
            rig.sensor("torque-meter-I").unwrap().kind,
        )],
        band_hz: (0.5, 150.0),
        scan_step_hz: 0.1,
        dampers: 2,
        per_damper: false,
        d_range: (0.01, 100.0),
        resonances_hz: Vec::new(),
    };
    let r = evaluator(&rig, Path::Exact, 150.0).unwrap();
    let opt = optimize(r.as_ref(), &problem).unwrap();
    let d0 = opt.optimal_damping_nms_per_rad[0];
    let table = &rig.characteristics[rig.dampers[0].characteristic];
    let c = Characteristic::new(table);
    let i0 = c.current_for_damping(d0).unwrap();
    let passive =
        tordyn_core::control::open_loop::worst_case(r.as_ref(), &problem, &[0.2, 0.2]).unwrap();
    eprintln!(
        "lab rig (exact): d0 = {d0:.4} N m s/rad, i0 = {:.3} A, min max FRF = {:.4} at {:.2} Hz, passive (0 A) {:.4} at {:.2} Hz, reduction {:.2}",
        i0.value,
        opt.worst_case.max_frf,
        opt.worst_case.peak_frequency_hz,
        passive.max_frf,
        passive.peak_frequency_hz,
        passive.max_frf / opt.worst_case.max_frf
    );
    assert!((1.0..=1.5).contains(&d0), "d0 {d0}");
    assert!((0.85..=1.1).contains(&i0.value), "i0 {}", i0.value);
    // Beyond the last table point (1 A) the current is extrapolated, and says so.
    assert_eq!(i0.extrapolated, i0.value > 1.0);
    assert!(passive.max_frf / opt.worst_case.max_frf > 2.0);
}

#[test]
fn den_hartog_optimum_at_the_top_of_the_search_range_is_found() {
    // d0 in the top 1 % of the searched ln d (range d0 / 1000 .. 1.05 d0): the bracketing scan
    // must reach the range's end for the golden section to bracket it.
    let mu = 0.25;
    let (m, j, k, jd) = den_hartog(mu);
    let wn = (k / j).sqrt();
    let fn_hz = wn / (2.0 * PI);
    let zeta_opt = 1.0 / (2.0 * (1.0 + mu) * (2.0 + mu)).sqrt();
    let d0 = 2.0 * zeta_opt * jd * wn;
    let problem = OptimumProblem {
        input: m.station("primary").unwrap(),
        sensors: vec![("angle".into(), m.sensor("angle").unwrap().kind)],
        band_hz: (0.2 * fn_hz, 2.0 * fn_hz),
        scan_step_hz: fn_hz / 400.0,
        dampers: 1,
        per_damper: false,
        d_range: (d0 / 1e3, 1.05 * d0),
        resonances_hz: Vec::new(),
    };
    let r = evaluator(&m, Path::Exact, 2.0 * fn_hz).unwrap();
    let opt = optimize(r.as_ref(), &problem).unwrap();
    let d = opt.optimal_damping_nms_per_rad[0];
    eprintln!("d {d:.9} vs closed form {d0:.9}");
    // As the full-range test: the min-max optimum to 1e-4 (V-shaped cost, 1e-7 in ln d).
    assert!(((d - d0) / d0).abs() < 1e-4, "{d} vs {d0}");
}
