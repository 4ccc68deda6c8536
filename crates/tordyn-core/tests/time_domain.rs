//! Time integration with MR dampers: steady state equals the FRF (friction off), the energy
//! balance closes, runs are bit-identical, and the exact Bingham stick-slip behaves.

mod common;

use common::lab_rig;
use std::f64::consts::PI;
use tordyn_core::frequency_response::{evaluator, Path};
use tordyn_core::integration::fem::FemStructure;
use tordyn_core::integration::modal::ModalStructure;
use tordyn_core::integration::{
    simulate, EventKind, Excitation, LinearStructure, SimOptions, Start,
};
use tordyn_core::modal::reduced::ModalModel;
use tordyn_core::signal::excitation::TimeFunction;
use tordyn_core::signal::spectrum::amplitude_at;
use tordyn_core::units::hz_to_rad_s;
use tordyn_core::Model;

fn brake_load(model: &Model, amplitude: f64, f_hz: f64) -> Vec<Excitation> {
    vec![Excitation {
        station: model.station("brake").unwrap(),
        torque: TimeFunction::Harmonic {
            mean_nm: 0.0,
            amplitude_nm: amplitude,
            frequency_hz: f_hz,
            phase_rad: 0.0,
        },
    }]
}

/// A step that divides the load period: `per_period` steps per period.
fn options(
    f_hz: f64,
    per_period: usize,
    periods: usize,
    mf: f64,
    d: f64,
    start: Start,
) -> SimOptions {
    SimOptions {
        steady: None,
        dt_s: 1.0 / (f_hz * per_period as f64),
        duration_s: periods as f64 / f_hz,
        record_every: 1,
        start,
        friction_nm: vec![mf; 2],
        viscous_nms_per_rad: vec![d; 2],
        coupling: Default::default(),
    }
}

fn steady_amplitude(values: &[f64], per_period: usize, periods: usize) -> f64 {
    let tail = &values[values.len() - 1 - per_period * periods..values.len() - 1];
    amplitude_at(tail, periods)
}

#[test]
fn friction_free_steady_state_equals_the_frf() {
    let rig = lab_rig();
    let modal = ModalModel::for_band(&rig, 150.0, 1.5, 16).unwrap();
    let structures: Vec<(&str, Box<dyn LinearStructure>, Path)> = vec![
        (
            "fem",
            Box::new(FemStructure::new(&rig, &rig.mesh)),
            Path::Fem,
        ),
        ("modal", Box::new(ModalStructure::new(modal)), Path::Modal),
    ];
    for (name, s, path) in &structures {
        for f in [30.0, 54.0, 90.0] {
            // From rest: the transient (zeta ~ 5 % at d = 1.3) dies out within 60 periods.
            let per = 400;
            let h = simulate(
                &rig,
                s.as_ref(),
                &brake_load(&rig, 2.5, f),
                &[],
                &options(f, per, 90, 0.0, 1.3, Start::Rest),
            )
            .unwrap();
            let sim = steady_amplitude(&h.sensors[0].1, per, 20);
            let frf = match path {
                Path::Modal => ModalModel::for_band(&rig, 150.0, 1.5, 16)
                    .unwrap()
                    .frf_at(&rig, f, 1.3),
                _ => evaluator(&rig, *path, 150.0)
                    .unwrap()
                    .response(
                        rig.station("brake").unwrap(),
                        &rig.sensor("torque-meter-I").unwrap().kind,
                        &[1.3, 1.3],
                        hz_to_rad_s(f),
                    )
                    .unwrap()
                    .norm(),
            } * 2.5;
            eprintln!("{name} {f} Hz: simulated {sim:.6} N m, FRF {frf:.6} N m");
            assert!(
                ((sim - frf) / frf).abs() < 0.005,
                "{name} {f} Hz: {sim} vs {frf}"
            );
        }
    }
}

#[test]
fn energy_balance_closes_with_friction_and_runs_are_bit_identical() {
    let rig = lab_rig();
    let s = FemStructure::new(&rig, &rig.mesh);
    let run = || {
        simulate(
            &rig,
            &s,
            &brake_load(&rig, 2.5, 54.4),
            &[],
            &options(54.4, 200, 30, 0.4, 1.3, Start::Rest),
        )
        .unwrap()
    };
    let a = run();
    let e = &a.energy;
    eprintln!("work {:.6e} J, structural {:?}, dampers {:?}, stored {:.6e}, residual {:.3e} (relative {:.3e}), {} events", e.work_in_j, e.structural_dissipation_j.iter().map(|x| x.1).sum::<f64>(), e.damper_dissipation_j, e.stored_change_j, e.residual_j, e.relative_residual, a.events.len());
    assert!(e.relative_residual < 1e-4, "{}", e.relative_residual);
    assert!(e.damper_dissipation_j.iter().all(|&d| d > 0.0));
    assert!(
        !a.events.is_empty(),
        "M_F = 0.4 N m at resonance must stick and break away"
    );
    let b = run();
    assert_eq!(a, b, "two runs must be bit-identical");
}

#[test]
fn a_ring_whose_holding_torque_stays_below_m_f_stays_locked() {
    let rig = lab_rig();
    let s = FemStructure::new(&rig, &rig.mesh);
    // Tiny load, large friction: the rings must never slip, and the train must respond as the
    // locked-ring train (peak near 49 Hz): compare with the FRF at d -> infinity.
    let f = 40.0;
    let per = 400;
    let h = simulate(
        &rig,
        &s,
        &brake_load(&rig, 0.01, f),
        &[],
        &options(f, per, 120, 5.0, 0.2, Start::Rest),
    )
    .unwrap();
    assert!(
        h.events.is_empty(),
        "{:?}",
        &h.events[..h.events.len().min(3)]
    );
    assert!(
        h.slip_rad_s.iter().flatten().all(|&s| s == 0.0),
        "no creep: slip exactly 0"
    );
    // Locked rings: d -> infinity in the FRF; the structure's damping sets the transient, so
    // compare after a long settling with the FRF at d = 1e9.
    let sim = steady_amplitude(&h.sensors[0].1, per, 20);
    let frf = evaluator(&rig, Path::Fem, 150.0)
        .unwrap()
        .response(
            rig.station("brake").unwrap(),
            &rig.sensor("torque-meter-I").unwrap().kind,
            &[1e9, 1e9],
            hz_to_rad_s(f),
        )
        .unwrap()
        .norm()
        * 0.01;
    eprintln!("locked: simulated {sim:.6e}, FRF(d = inf) {frf:.6e}");
    assert!(((sim - frf) / frf).abs() < 0.02, "{sim} vs {frf}");
}

#[test]
fn slipping_rings_carry_exactly_the_friction_torque_and_events_alternate() {
    let rig = lab_rig();
    let s = FemStructure::new(&rig, &rig.mesh);
    let (mf, d) = (0.4, 0.0);
    let h = simulate(
        &rig,
        &s,
        &brake_load(&rig, 2.5, 54.4),
        &[],
        &options(54.4, 200, 20, mf, d, Start::Rest),
    )
    .unwrap();
    for k in 0..2 {
        for (slip, torque) in h.slip_rad_s[k].iter().zip(&h.damper_torque_nm[k]) {
            if *slip != 0.0 {
                assert!(
                    (torque.abs() - mf).abs() < 1e-12,
                    "slipping: |T| = {torque}"
                );
            } else {
                assert!(
                    torque.abs() <= mf * (1.0 + 1e-9),
                    "stuck: |T| = {torque} > M_F"
                );
            }
        }
        let kinds: Vec<EventKind> = h
            .events
            .iter()
            .filter(|e| e.damper == k)
            .map(|e| e.kind)
            .collect();
        assert!(
            kinds.windows(2).all(|w| w[0] != w[1]),
            "stick and break-away alternate: {kinds:?}"
        );
    }
    let _ = PI;
}

/// Friction off, the steady-state point equals the FRF; with friction it is periodic too.
#[test]
fn steady_point_reaches_a_periodic_state_and_matches_the_frf_without_friction() {
    use tordyn_core::integration::steady::{steady_point, SteadySettings};
    let rig = lab_rig();
    let s = FemStructure::new(&rig, &rig.mesh);
    let settings = SteadySettings {
        load: (rig.station("brake").unwrap(), 2.5),
        friction: false,
        ..SteadySettings::default()
    };
    for (f, i) in [(54.0, 0.0), (54.0, 1.0), (100.0, 0.5)] {
        let p = steady_point(&rig, &s, f, i, &settings).unwrap();
        let d = tordyn_core::integration::steady::damper_parameters(&rig, i)
            .unwrap()
            .1;
        let frf = evaluator(&rig, Path::Fem, 150.0)
            .unwrap()
            .response(
                rig.station("brake").unwrap(),
                &rig.sensor("torque-meter-I").unwrap().kind,
                &d,
                hz_to_rad_s(f),
            )
            .unwrap()
            .norm()
            * 2.5;
        let sim = p.amplitudes[0].fft;
        eprintln!(
            "{f} Hz, {i} A, no friction: {sim:.5} vs FRF {frf:.5} after {} periods",
            p.periods
        );
        assert!(p.periodic);
        assert!(((sim - frf) / frf).abs() < 0.005, "{sim} vs {frf}");
    }
    let with_friction = SteadySettings {
        friction: true,
        ..settings
    };
    let p = steady_point(&rig, &s, 54.0, 1.0, &with_friction).unwrap();
    eprintln!(
        "54 Hz, 1 A, friction: {:.5} (FFT) {:.5} (half p-p), {} periods, {} events",
        p.amplitudes[0].fft, p.amplitudes[0].half_peak_to_peak, p.periods, p.events
    );
    assert!(p.periodic);
}
