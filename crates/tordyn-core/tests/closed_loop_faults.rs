//! Faults of the sampled-data loop (issue 13 items 5, 7) and the measurement model's noise and
//! quantizer: a dead controller leaves the passive 0 A train, an amplifier power loss lets the
//! coil current decay as i0 exp(-t/T), sensor faults read what they state, no fault makes the
//! train unstable; the same seed gives the same run and the noise has its stated spread.

mod loop_rig;

use loop_rig::{case, held_options, options, rig_with_speeds, F1_HZ};
use tordyn_core::control::{Fault, FaultKind, LoopSettings, Measurement, OnOff, OnOffSettings};
use tordyn_core::integration::fem::FemStructure;
use tordyn_core::integration::{simulate, simulate_controlled, ControlledHistory, Start};
use tordyn_core::Model;

const SENSORS: [&str; 3] = ["torque-meter-II", "speed-damper-1", "speed-damper-2"];

fn loop_settings() -> LoopSettings {
    LoopSettings {
        sensors: SENSORS.iter().map(|s| s.to_string()).collect(),
        ..LoopSettings::default()
    }
}

fn on_off(model: &Model, settings: &LoopSettings) -> OnOff {
    OnOff::new(
        model,
        settings,
        OnOffSettings {
            speed_sensors: vec!["speed-damper-1".into(), "speed-damper-2".into()],
            ..OnOffSettings::default()
        },
    )
    .unwrap()
}

fn run_on_off(model: &Model, settings: &LoopSettings, duration_s: f64) -> ControlledHistory {
    let fem = FemStructure::new(model, &model.mesh);
    let (e, drives, start) = case(model, &fem, false, 2.5, F1_HZ);
    let mut strategy = on_off(model, settings);
    simulate_controlled(
        model,
        &fem,
        &e,
        &drives,
        &options(1e-4, duration_s, start),
        settings,
        &mut strategy,
    )
    .unwrap()
}

#[test]
fn dead_controller_leaves_exactly_the_passive_train() {
    // Bit for bit when the current is exactly 0 A at every step: coils starting at 0 A, or
    // at 1.5 A without lag (the watchdog's 0 A reaches the coil at t = 0). A step whose
    // current does not change uses the held-current formulas of the open-loop run. (A coil
    // with lag first decays as i0 exp(-t / T): the power-loss test.)
    let rig = rig_with_speeds();
    let fem = FemStructure::new(&rig, &rig.mesh);
    for (initial, start) in [(0.0, None), (1.5, Some(Start::Rest))] {
        let (e, drives, harmonic) = case(&rig, &fem, false, 2.5, F1_HZ);
        let start = start.unwrap_or(harmonic);
        let passive = simulate(
            &rig,
            &fem,
            &e,
            &drives,
            &held_options(&rig, 1e-4, 0.3, start, 0.0),
        )
        .unwrap();
        let settings = LoopSettings {
            initial_current_a: vec![initial; 2],
            faults: vec![Fault {
                time_s: 0.0,
                kind: FaultKind::ControllerStops,
            }],
            ..loop_settings()
        };
        let mut strategy = on_off(&rig, &settings);
        let mut dead = simulate_controlled(
            &rig,
            &fem,
            &e,
            &drives,
            &options(1e-4, 0.3, start),
            &settings,
            &mut strategy,
        )
        .unwrap();
        assert!(dead
            .history
            .coil_current_a
            .iter()
            .flatten()
            .all(|&i| i == 0.0));
        assert_eq!(dead.faults.len(), 1);
        assert_eq!(dead.faults[0].time_s, 0.0);
        dead.history.coil_current_a.clear();
        assert_eq!(dead.history, passive, "coils from {initial} A");
        eprintln!(
            "dead controller, coils from {initial} A: {} steps identical to 0 A",
            passive.steps
        );
    }
}

#[test]
fn amplifier_power_loss_lets_the_current_decay_through_the_coil_lag() {
    let mut rig = rig_with_speeds();
    let tc = 0.004;
    for d in &mut rig.dampers {
        d.coil.time_constant_s = tc;
    }
    let t_fault = 0.0500;
    let settings = LoopSettings {
        initial_current_a: vec![1.5; 2],
        slew_rate_a_per_s: 200.0,
        faults: vec![Fault {
            time_s: t_fault,
            kind: FaultKind::AmplifierPowerLoss { damper: None },
        }],
        ..loop_settings()
    };
    let run = run_on_off(&rig, &settings, 0.1);
    let h = &run.history;
    let k0 = h.time_s.iter().position(|&t| t >= t_fault - 1e-12).unwrap();
    assert!((h.time_s[k0] - t_fault).abs() < 1e-12);
    assert_eq!(run.faults[0].time_s, h.time_s[k0]);
    let mut worst = 0.0f64;
    for i in &h.coil_current_a {
        let i0 = i[k0];
        assert!(
            i0 > 0.1,
            "the strategy had current on at the fault ({i0} A)"
        );
        for (t, ik) in h.time_s[k0..].iter().zip(&i[k0..]) {
            let exact = i0 * (-(t - t_fault) / tc).exp();
            worst = worst.max((ik - exact).abs() / i0);
        }
    }
    for s in &run.setpoint_a {
        assert!(
            s[k0..].iter().all(|&c| c == 0.0),
            "the command stays 0 after the loss"
        );
    }
    eprintln!("power loss: coil current against i0 exp(-t/T), largest relative error {worst:.2e}");
    // Exact per step (no slew after the loss); the product of 500 step factors
    // exp(-h/T) against exp(-t/T) differs by rounding only.
    assert!(worst < 1e-13, "{worst}");
}

#[test]
fn sensor_faults_read_what_they_state() {
    let rig = rig_with_speeds();
    let (t_freeze, t_drop) = (0.0503, 0.0801);
    let settings = LoopSettings {
        faults: vec![
            Fault {
                time_s: t_freeze,
                kind: FaultKind::SensorFreeze {
                    sensor: "torque-meter-II".into(),
                },
            },
            Fault {
                time_s: t_drop,
                kind: FaultKind::SensorDropout {
                    sensor: "speed-damper-1".into(),
                },
            },
        ],
        ..loop_settings()
    };
    let run = run_on_off(&rig, &settings, 0.15);
    let t = &run.sample_time_s;
    let frozen = &run.measured[0].1;
    // The first sample at or after the fault (1 kHz: 0.051 s) holds the one before (0.050 s).
    let kf = t.iter().position(|&x| x >= t_freeze).unwrap();
    assert!(frozen[kf..].iter().all(|&v| v == frozen[kf - 1]));
    assert_ne!(
        frozen[kf - 1],
        frozen[kf - 2],
        "the signal moved before the freeze"
    );
    let kd = t.iter().position(|&x| x >= t_drop).unwrap();
    assert!(run.measured[1].1[kd..].iter().all(|&v| v == 0.0));
    assert!(run.measured[1].1[kd - 1] != 0.0);
    // The dropped-out damper falls back to its low current (0 A), the other keeps switching.
    let step_of = |ts: f64| {
        run.history
            .time_s
            .iter()
            .position(|&x| x >= ts - 1e-12)
            .unwrap()
    };
    let kd_step = step_of(t[kd]);
    assert!(run.setpoint_a[0][kd_step..].iter().all(|&c| c == 0.0));
    assert!(run.setpoint_a[1][kd_step..].iter().any(|&c| c > 0.0));
    let kinds: Vec<&FaultKind> = run.faults.iter().map(|f| &f.kind).collect();
    assert!(matches!(
        kinds[..],
        [
            FaultKind::SensorFreeze { .. },
            FaultKind::SensorDropout { .. }
        ]
    ));
    eprintln!("faults reported: {:?}", run.faults);
}

#[test]
fn controller_stop_drops_the_command_after_the_delay() {
    let rig = rig_with_speeds();
    let (t_stop, delay) = (0.06, 0.003);
    let settings = LoopSettings {
        delay_s: delay,
        faults: vec![Fault {
            time_s: t_stop,
            kind: FaultKind::ControllerStops,
        }],
        ..loop_settings()
    };
    let run = run_on_off(&rig, &settings, 0.12);
    let t = &run.history.time_s;
    // Answers sent before t_stop arrive until t_stop + delay (exclusive); from then the
    // watchdog's 0 A.
    let k = t.iter().position(|&x| x >= t_stop + delay - 1e-12).unwrap();
    for s in &run.setpoint_a {
        assert!(s[k..].iter().all(|&c| c == 0.0));
    }
    assert!(run
        .setpoint_a
        .iter()
        .any(|s| s[k - 30..k].iter().any(|&c| c > 0.0)));
    // Nothing reaches the amplifier before the first answer's delay: the initial 0 A.
    let first = t.iter().position(|&x| x >= delay - 1e-12).unwrap();
    assert!(run
        .setpoint_a
        .iter()
        .all(|s| s[..first].iter().all(|&c| c == 0.0)));
}

#[test]
fn no_fault_makes_the_train_unstable() {
    // Every fault at 0.1 s under resonant excitation (0.4 s in all). The semi-active promise:
    // the run stays finite and its energy balance closes (the run checks it), every damper
    // still only dissipates at every step, the currents stay in [0, 1.5] A, and over the last
    // 0.1 s no torque sensor exceeds the peak of the passive 0 A train (the least damped
    // state a dissipative damper can leave: the free rings at resonance; the peak includes
    // its start transient) by more than 5 % (an unstable train would grow without bound).
    let rig = rig_with_speeds();
    let fem = FemStructure::new(&rig, &rig.mesh);
    let (e, drives, start) = case(&rig, &fem, false, 2.5, F1_HZ);
    let torques: Vec<usize> = rig
        .sensors
        .iter()
        .enumerate()
        .filter(|(_, s)| matches!(s.kind, tordyn_core::model::SensorKind::Torque { .. }))
        .map(|(k, _)| k)
        .collect();
    let peak = |h: &tordyn_core::integration::TimeHistory, from: usize| -> Vec<f64> {
        torques
            .iter()
            .map(|&k| {
                h.sensors[k].1[from..]
                    .iter()
                    .fold(0.0f64, |a, v| a.max(v.abs()))
            })
            .collect()
    };
    let passive = peak(
        &simulate(
            &rig,
            &fem,
            &e,
            &drives,
            &held_options(&rig, 1e-4, 0.4, start, 0.0),
        )
        .unwrap(),
        0,
    );
    let kinds = [
        FaultKind::SensorFreeze {
            sensor: "speed-damper-1".into(),
        },
        FaultKind::SensorDropout {
            sensor: "speed-damper-2".into(),
        },
        FaultKind::AmplifierPowerLoss {
            damper: Some("MR-damper-1".into()),
        },
        FaultKind::ControllerStops,
    ];
    for kind in kinds {
        let settings = LoopSettings {
            faults: vec![Fault {
                time_s: 0.1,
                kind: kind.clone(),
            }],
            ..loop_settings()
        };
        let run = run_on_off(&rig, &settings, 0.4);
        let h = &run.history;
        assert!(h.sensors.iter().all(|s| s.1.iter().all(|v| v.is_finite())));
        assert!(h
            .coil_current_a
            .iter()
            .flatten()
            .all(|&i| (0.0..=1.5).contains(&i)));
        let worst_power = run
            .damper_power_w
            .iter()
            .flatten()
            .fold(f64::MIN, |a, &p| a.max(p));
        let last = h.time_s.len() - 1000;
        let ratio = peak(h, last)
            .iter()
            .zip(&passive)
            .fold(0.0f64, |a, (f, p)| a.max(f / p));
        eprintln!("{kind:?}: last 0.1 s peak / passive peak {ratio:.3}, largest damper power {worst_power:.1e} W");
        // Rounding of a step's power (values ~1 W): far below 1e-9 W.
        assert!(
            worst_power <= 1e-9,
            "{kind:?}: a damper injected {worst_power} W"
        );
        assert!(ratio < 1.05, "{kind:?}: {ratio}");
    }
}

#[test]
fn seeded_noise_repeats_and_has_its_spread_and_the_quantizer_its_step() {
    let rig = rig_with_speeds();
    let (sigma, q) = (0.02, 0.005);
    let noisy = |seed: u64| LoopSettings {
        seed,
        measurement: vec![
            Measurement {
                noise_std: sigma,
                ..Measurement::default()
            },
            Measurement {
                quantization_step: q,
                ..Measurement::default()
            },
            Measurement::default(),
        ],
        ..loop_settings()
    };
    let a = run_on_off(&rig, &noisy(7), 0.5);
    let b = run_on_off(&rig, &noisy(7), 0.5);
    assert_eq!(a, b, "the same seed gives the same run");
    let c = run_on_off(&rig, &noisy(8), 0.5);
    assert_ne!(a.measured[0], c.measured[0]);
    // Noise: measured - true at the samples (every 10th step) are N independent draws.
    let truth = |name: &str| &a.history.sensors.iter().find(|s| s.0 == name).unwrap().1;
    let residual: Vec<f64> = a.measured[0]
        .1
        .iter()
        .enumerate()
        .map(|(k, m)| m - truth("torque-meter-II")[10 * k])
        .collect();
    let n = residual.len() as f64;
    let mean = residual.iter().sum::<f64>() / n;
    let std = (residual.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    eprintln!("noise: {n} samples, mean {mean:.2e}, std {std:.5} (sigma {sigma})");
    // 5 standard errors: sigma / sqrt(N) for the mean, sigma / sqrt(2 N) for the std.
    assert!(mean.abs() < 5.0 * sigma / n.sqrt(), "{mean}");
    assert!(
        (std - sigma).abs() < 5.0 * sigma / (2.0 * n).sqrt(),
        "{std}"
    );
    // Quantizer: multiples of q, within q / 2 of the truth.
    for (k, m) in a.measured[1].1.iter().enumerate() {
        assert!((m / q - (m / q).round()).abs() < 1e-9, "{m}");
        assert!((m - truth("speed-damper-1")[10 * k]).abs() <= 0.5 * q * (1.0 + 1e-9));
    }
}
