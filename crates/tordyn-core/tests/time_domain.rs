//! Time integration with MR dampers: steady state equals the FRF (friction off) at the
//! trapezoidal rule's warped frequency, the energy balance closes and matches the recorded
//! power, the recorded damper torque obeys the ring's equation of motion, and the exact
//! Bingham stick-slip behaves.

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
use tordyn_core::units::{hz_to_rad_s, rad_s_to_hz};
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

/// The trapezoidal rule's periodic solution under `e^{i w t}` at `per` steps per period is
/// exactly the continuous one at `(2 / h) tan(w h / 2)` (tests/frf_phase.rs checks it to 1e-13):
/// comparing there leaves only the transient and rounding.
fn warped_rad_s(f_hz: f64, per_period: usize) -> f64 {
    let h = 1.0 / (f_hz * per_period as f64);
    2.0 / h * (hz_to_rad_s(f_hz) * h / 2.0).tan()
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
                // The integrator carries the plain truncated eq. (3.4): compare with its FRF.
                Path::Modal => ModalModel::for_band(&rig, 150.0, 1.5, 16)
                    .unwrap()
                    .without_static_correction()
                    .frf_at(&rig, rad_s_to_hz(warped_rad_s(f, per)), 1.3),
                _ => evaluator(&rig, *path, 150.0)
                    .unwrap()
                    .response(
                        rig.station("brake").unwrap(),
                        &rig.sensor("torque-meter-I").unwrap().kind,
                        &[1.3, 1.3],
                        warped_rad_s(f, per),
                    )
                    .unwrap()
                    .norm(),
            } * 2.5;
            eprintln!(
                "{name} {f} Hz: simulated {sim:.9} N m, FRF {frf:.9} N m, relative {:.2e}",
                (sim - frf) / frf
            );
            // Reason: at the warped frequency only the transient left after 70 periods and
            // rounding remain (observed <= 1.5e-9, at 90 Hz), so 1e-8.
            assert!(
                ((sim - frf) / frf).abs() < 1e-8,
                "{name} {f} Hz: {sim} vs {frf}"
            );
        }
    }
}

/// The lab rig with speed sensors at the brake and at the damper stations, appended after the
/// file's sensors (ring speed = station speed - slip).
fn rig_with_speed_sensors() -> (Model, usize) {
    use tordyn_core::model::{Sensor, SensorKind};
    let mut rig = lab_rig();
    let first = rig.sensors.len();
    let stations = ["brake".to_string()]
        .into_iter()
        .chain(
            rig.dampers
                .iter()
                .map(|d| rig.stations[d.station].name.clone()),
        )
        .collect::<Vec<_>>();
    for name in stations {
        let station = rig.station(&name).unwrap();
        rig.sensors.push(Sensor {
            name: format!("{name}-speed"),
            kind: SensorKind::Speed { station },
        });
    }
    (rig, first)
}

/// Work of the load and dissipation of the dampers from the recorded load, brake speed, damper
/// torque and slip, integrated with the trapezoidal rule's own step means
/// (`(a0 + a1) / 2 (b0 + b1) / 2 h`), exact for the discrete solution on every step no event
/// splits; and the |work| + |dissipation| on the steps an event splits.
fn recorded_energy(
    a: &tordyn_core::integration::TimeHistory,
    brake_speed: &[f64],
    load: impl Fn(f64) -> f64,
) -> (f64, f64, f64) {
    let t = &a.time_s;
    let (mut work, mut dissipated, mut split) = (0.0, 0.0, 0.0);
    for i in 0..t.len() - 1 {
        let h = t[i + 1] - t[i];
        let mut p =
            0.25 * h * (load(t[i]) + load(t[i + 1])) * (brake_speed[i] + brake_speed[i + 1]);
        work += p;
        for (torque, slip) in a.damper_torque_nm.iter().zip(&a.slip_rad_s) {
            let d = -0.25 * h * (torque[i] + torque[i + 1]) * (slip[i] + slip[i + 1]);
            dissipated += d;
            p = p.abs() + d.abs();
        }
        if a.events
            .iter()
            .any(|e| e.time_s > t[i] && e.time_s <= t[i + 1])
        {
            split += p;
        }
    }
    (work, dissipated, split)
}

#[test]
fn energy_balance_closes_with_friction_and_matches_the_recorded_power() {
    let (rig, first) = rig_with_speed_sensors();
    let s = FemStructure::new(&rig, &rig.mesh);
    let (f, amplitude) = (54.4, 2.5);
    let load = |t: f64| amplitude * (2.0 * PI * f * t).sin();
    for mf in [0.0, 0.4] {
        let a = simulate(
            &rig,
            &s,
            &brake_load(&rig, amplitude, f),
            &[],
            &options(f, 200, 30, mf, 1.3, Start::Rest),
        )
        .unwrap();
        let e = &a.energy;
        eprintln!("M_F {mf}: work {:.6e} J, structural {:?}, dampers {:?}, stored {:.6e}, residual {:.3e} (relative {:.3e}), {} events", e.work_in_j, e.structural_dissipation_j.iter().map(|x| x.1).sum::<f64>(), e.damper_dissipation_j, e.stored_change_j, e.residual_j, e.relative_residual, a.events.len());
        // Reason: the trapezoidal rule conserves the discrete energy exactly, events included
        // (located sub-steps), so only rounding over ~6000 steps remains: observed <= 5.6e-14.
        assert!(e.relative_residual < 1e-12, "{}", e.relative_residual);
        assert_eq!(
            a.events.is_empty(),
            mf == 0.0,
            "M_F = 0.4 N m at resonance must stick and break away"
        );
        // Independent of the stepper's bookkeeping: the same energies from the recorded
        // histories.
        let (work, dissipated, split) = recorded_energy(&a, &a.sensors[first].1, load);
        let total: f64 = e.damper_dissipation_j.iter().sum();
        let (dw, dd) = ((work - e.work_in_j).abs(), (dissipated - total).abs());
        eprintln!("M_F {mf}: recorded work {work:.9e} J (off by {dw:.2e}), dissipation {dissipated:.9e} J (off by {dd:.2e}), |power| on event steps {split:.3e} J");
        // Reason: exact up to rounding on unsplit steps (observed <= 1e-14 relative without
        // events); a step split by an event has a kink in its power that the end-point
        // trapezoid misses by O(h / T) = 5e-3 of that step's energy (observed 1.7e-4).
        let bound = 1e-12 * e.work_in_j + 5e-3 * split;
        assert!(
            dw <= bound && dd <= bound,
            "work {dw:e}, dissipation {dd:e}, bound {bound:e}"
        );
    }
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
            warped_rad_s(f, per),
        )
        .unwrap()
        .norm()
        * 0.01;
    eprintln!(
        "locked: simulated {sim:.9e}, FRF(d = inf) {frf:.9e}, relative {:.2e}",
        (sim - frf) / frf
    );
    // Reason: the locked train is damped by the structure alone (Voigt: zeta = w tau / 2 ~ 3e-3), so its
    // transient is not gone after 100 periods: observed 6.3e-5 at the warped frequency, so 1e-3.
    assert!(((sim - frf) / frf).abs() < 1e-3, "{sim} vs {frf}");
}

#[test]
fn recorded_damper_torque_obeys_the_ring_equation_of_motion_and_events_alternate() {
    let (rig, first) = rig_with_speed_sensors();
    let s = FemStructure::new(&rig, &rig.mesh);
    for (mf, d) in [(0.4, 0.0), (0.4, 0.5)] {
        let h = simulate(
            &rig,
            &s,
            &brake_load(&rig, 2.5, 54.4),
            &[],
            &options(54.4, 200, 20, mf, d, Start::Rest),
        )
        .unwrap();
        for k in 0..2 {
            // The ring feels minus the torque on the shaft: J_r dw/dt = -T, which the
            // trapezoidal rule takes as J_r (w1 - w0) = -h (T0 + T1) / 2 on every step; steps
            // split by an event or a slip reversal are left out (their end points miss it).
            let (worst, checked) = common::ring_equation_residual(
                &h,
                &h.sensors[first + 1 + k].1,
                k,
                rig.dampers[k].ring_inertia_kg_m2,
                1.0 / (54.4 * 200.0),
                |i| {
                    let (s0, s1) = (h.slip_rad_s[k][i], h.slip_rad_s[k][i + 1]);
                    s0.signum() == s1.signum() && (s0 == 0.0) == (s1 == 0.0)
                },
            );
            let torque = &h.damper_torque_nm[k];
            eprintln!("M_F {mf}, d {d}, damper {k}: ring equation off by {worst:.2e} N m on {checked} steps, {} events", h.events.iter().filter(|e| e.damper == k).count());
            // Reason: rounding of the ring speed (a difference of recorded speeds) times J_r / h,
            // against torques of M_F = 0.4 N m: observed <= 8.1e-13 N m, so 1e-11.
            assert!(worst < 1e-11, "M_F {mf}, d {d}, damper {k}: {worst:e}");
            assert!(checked > h.time_s.len() / 2);
            for (slip, t) in h.slip_rad_s[k].iter().zip(torque) {
                if *slip == 0.0 {
                    // Reason: the holding torque stays within M_F by the stick condition; 1e-9
                    // for the rounding of the located event.
                    assert!(t.abs() <= mf * (1.0 + 1e-9), "stuck: |T| = {t} > M_F");
                }
            }
            let kinds: Vec<EventKind> = h
                .events
                .iter()
                .filter(|e| e.damper == k)
                .map(|e| e.kind)
                .collect();
            assert!(kinds.len() >= 2, "stick-slip expected: {kinds:?}");
            assert!(
                kinds.windows(2).all(|w| w[0] != w[1]),
                "stick and break-away alternate: {kinds:?}"
            );
        }
    }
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
        // Reason: steady_point's tolerance, 2e-3: half for the change still to come, half for
        // the step's warping.
        assert!(
            ((sim - frf) / frf).abs() < settings.tolerance,
            "{sim} vs {frf}"
        );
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
