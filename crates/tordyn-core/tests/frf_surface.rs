//! The FRF surface evaluated through one set of solves per frequency (the Woodbury form over
//! the damper impedances, `frequency_response::block`) agrees with a direct solve at every
//! (frequency, d) point, and falls back to the direct solve where its own check fails.

mod common;

use common::{lab_rig, model};
use tordyn_core::frequency_response::exact::ExactResponse;
use tordyn_core::frequency_response::surface::{frf_surface, DamperSetting};
use tordyn_core::frequency_response::{evaluator, FemResponse, FrfError, Path, Response};
use tordyn_core::model::{ElementId, Model, SensorKind};
use tordyn_core::units::hz_to_rad_s;

/// Largest relative difference between the surface and direct solves on the grid, and the
/// fraction of points the block form itself accepted (checked against the direct solve too).
fn surface_against_direct(
    r: &dyn Response,
    rig: &Model,
    input: usize,
    sensor: &SensorKind,
    freqs: &[f64],
    ds: &[f64],
    setting: &DamperSetting,
) -> (f64, f64) {
    let s = frf_surface(r, rig.dampers.len(), input, sensor, freqs, ds, setting).unwrap();
    let mut worst: f64 = 0.0;
    let mut accepted = 0;
    for (i, &f) in freqs.iter().enumerate() {
        let w = hz_to_rad_s(f);
        let block = r.port_block(input, sensor, w).and_then(Result::ok);
        for (j, &d) in ds.iter().enumerate() {
            let c = setting.coefficients(rig.dampers.len(), d);
            let direct = r.response(input, sensor, &c, w).unwrap();
            worst = worst.max((s.amplitude[j][i] - direct.norm()).abs() / direct.norm());
            if let Some(z) = block.as_ref().and_then(|b| b.response(&c)) {
                accepted += 1;
                worst = worst.max((z - direct).norm() / direct.norm());
            }
        }
    }
    (worst, accepted as f64 / (freqs.len() * ds.len()) as f64)
}

#[test]
fn lab_rig_surface_matches_direct_solves_on_every_path_and_setting() {
    let rig = lab_rig();
    let input = rig.station("brake").unwrap();
    let freqs: Vec<f64> = (1..=300).map(|i| 0.5 * i as f64).collect();
    let ds: Vec<f64> = (0..21).map(|j| 0.25 * j as f64).chain([1e3, 1e6]).collect();
    let paths: Vec<(&str, Box<dyn Response + '_>)> = vec![
        ("fem", Box::new(FemResponse::new(&rig, &rig.mesh))),
        (
            "exact",
            Box::new(ExactResponse::new(&rig, hz_to_rad_s(150.0))),
        ),
        ("modal", evaluator(&rig, Path::Modal, 150.0).unwrap()),
    ];
    let settings = [
        DamperSetting::AllEqual,
        DamperSetting::Some {
            vary: vec![false, true],
            others_nms_per_rad: 0.7,
        },
    ];
    for (name, r) in &paths {
        for sensor in &rig.sensors {
            for setting in &settings {
                let (e, accepted) = surface_against_direct(
                    r.as_ref(),
                    &rig,
                    input,
                    &sensor.kind,
                    &freqs,
                    &ds,
                    setting,
                );
                // Reason: both are backward-stable solves (residual ~1e-16 of the element
                // torques); their difference is rounding times the amplification (< 1e4
                // here), so 1e-9 leaves a wide margin and still catches any algebra error.
                assert!(e < 1e-9, "{name} {} {setting:?}: {e:e}", sensor.name);
                // The lab rig is well damped: the block's check passes everywhere.
                assert_eq!(accepted, 1.0, "{name} {} {setting:?}", sensor.name);
            }
        }
    }
}

/// Two disks on one undamped coupling, a damper on the first: at the free-ring resonance the
/// ring-free system is singular, so the block fails and every d > 0 point is solved directly.
#[test]
fn a_singular_ring_free_train_falls_back_to_direct_solves() {
    let (j0, j1, k) = (0.01, 0.02, 5000.0);
    let text = common::inertia_chain(&[j0, j1], &[k])
        + "[[characteristic]]\nname = \"mr\"\ncurrent_a = [0.0, 1.0]\nfriction_torque_nm = [0.1, 0.2]\n\
           viscous_damping_nms_per_rad = [0.2, 1.0]\n\
           [[damper]]\nname = \"d\"\nstation = \"s0\"\nring_inertia_kg_m2 = 0.004\ncharacteristic = \"mr\"\n";
    let m = model(&text);
    let resonance_hz = (k * (1.0 / j0 + 1.0 / j1)).sqrt() / (2.0 * std::f64::consts::PI);
    let sensor = SensorKind::Torque {
        element: ElementId::Coupling(0),
        position_m: 0.0,
    };
    let input = m.station("s1").unwrap();
    let r = FemResponse::new(&m, &m.mesh);
    let w = hz_to_rad_s(resonance_hz);
    assert!(
        matches!(
            r.port_block(input, &sensor, w),
            Some(Err(FrfError::Singular { .. }))
        ),
        "the ring-free train must be singular at its resonance"
    );
    let freqs = [0.5 * resonance_hz, resonance_hz, 2.0 * resonance_hz];
    let ds = [0.5, 1.0, 2.0];
    let (e, _) = surface_against_direct(
        &r,
        &m,
        input,
        &sensor,
        &freqs,
        &ds,
        &DamperSetting::AllEqual,
    );
    // Reason: the points at the resonance are the direct solves themselves; the others as
    // above (amplification < 1e3).
    assert!(e < 1e-9, "{e:e}");
    // The direct solve's verdict stands where the train itself is singular (d = 0).
    let s = frf_surface(
        &r,
        1,
        input,
        &sensor,
        &freqs,
        &[0.0],
        &DamperSetting::AllEqual,
    );
    assert!(matches!(s, Err(FrfError::Singular { .. })), "{s:?}");
}

/// Four dampers at four stations of a damped six-disk chain: the block reads all
/// `MAX_PORTS` ports, and every point it accepts equals the direct solve.
#[test]
fn four_damper_stations_fill_the_block_and_match_direct_solves() {
    let inertias = [0.02, 0.01, 0.015, 0.01, 0.012, 0.03];
    let mut text = String::new();
    for (i, j) in inertias.iter().enumerate() {
        text += &format!(
            "[[station]]\nname = \"s{i}\"\n[[rigid_body]]\nname = \"j{i}\"\nstation = \"s{i}\"\ninertia_kg_m2 = {j:e}\n"
        );
    }
    for (i, k) in [4000.0, 3000.0, 5000.0, 3500.0, 4500.0].iter().enumerate() {
        text += &format!(
            "[[coupling]]\nname = \"k{i}\"\nfrom = \"s{i}\"\nto = \"s{}\"\nstiffness_nm_per_rad = {k:e}\ndamping_nms_per_rad = 0.3\n",
            i + 1
        );
    }
    text += "[[characteristic]]\nname = \"mr\"\ncurrent_a = [0.0, 1.0]\nfriction_torque_nm = [0.1, 0.2]\n\
             viscous_damping_nms_per_rad = [0.2, 1.0]\n";
    for (i, ring) in [0.004, 0.002, 0.005, 0.003].iter().enumerate() {
        text += &format!(
            "[[damper]]\nname = \"d{i}\"\nstation = \"s{}\"\nring_inertia_kg_m2 = {ring:e}\ncharacteristic = \"mr\"\n",
            i + 1
        );
    }
    let m = model(&text);
    let input = m.station("s0").unwrap();
    let freqs: Vec<f64> = (1..=60).map(|i| 7.3 * i as f64).collect();
    let ds = [0.0, 0.05, 0.5, 5.0, 50.0, 1e4];
    let settings = [
        DamperSetting::AllEqual,
        DamperSetting::Some {
            vary: vec![true, false, true, false],
            others_nms_per_rad: 2.0,
        },
    ];
    let sensors = [
        SensorKind::Torque {
            element: ElementId::Coupling(2),
            position_m: 0.0,
        },
        SensorKind::Angle {
            station: m.station("s5").unwrap(),
        },
    ];
    let paths: Vec<(&str, Box<dyn Response + '_>)> = vec![
        ("fem", Box::new(FemResponse::new(&m, &m.mesh))),
        (
            "exact",
            Box::new(ExactResponse::new(&m, hz_to_rad_s(450.0))),
        ),
    ];
    for (name, r) in &paths {
        let block = r.port_block(input, &sensors[0], hz_to_rad_s(freqs[0]));
        assert_eq!(block.unwrap().unwrap().ports, 4, "{name}");
        for sensor in &sensors {
            for setting in &settings {
                let (e, accepted) =
                    surface_against_direct(r.as_ref(), &m, input, sensor, &freqs, &ds, setting);
                // Reason: as on the lab rig (both backward-stable solves, amplification
                // < 1e4 here).
                assert!(e < 1e-9, "{name} {sensor:?} {setting:?}: {e:e}");
                // The chain is damped: the block's check passes everywhere.
                assert_eq!(accepted, 1.0, "{name} {sensor:?} {setting:?}");
            }
        }
    }
}
