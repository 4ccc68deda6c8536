//! The model-based strategies `clipped-optimal` (both variants) and `lyapunov` on the lab rig
//! (issue 13 item 7): no damper ever injects energy, each reduces the resonant response
//! against 0 A, and a growing delay never improves clipped-optimal.

mod loop_rig;

use loop_rig::{case, options, rig_with_speeds, F1_HZ};
use tordyn_core::control::{
    ClippedOptimal, ClippedOptimalSettings, ClippedVariant, Constant, LoopSettings, Lyapunov,
    LyapunovSettings, Strategy,
};
use tordyn_core::integration::fem::FemStructure;
use tordyn_core::integration::modal::ModalStructure;
use tordyn_core::integration::{simulate_controlled, ControlledHistory, LinearStructure};
use tordyn_core::modal::reduced::ModalModel;
use tordyn_core::Model;

fn loop_settings(delay_s: f64) -> LoopSettings {
    LoopSettings {
        sensors: vec!["torque-meter-I".into(), "torque-meter-II".into()],
        delay_s,
        ..LoopSettings::default()
    }
}

const LABELS: [&str; 3] = ["clipped-optimal", "clipped-optimal on-off", "lyapunov"];

fn strategies(model: &Model, settings: &LoopSettings) -> Vec<Box<dyn Strategy>> {
    let on_off = ClippedOptimalSettings {
        variant: ClippedVariant::OnOff,
        ..ClippedOptimalSettings::default()
    };
    vec![
        Box::new(ClippedOptimal::new(model, settings, ClippedOptimalSettings::default()).unwrap()),
        Box::new(ClippedOptimal::new(model, settings, on_off).unwrap()),
        Box::new(Lyapunov::new(model, settings, LyapunovSettings::default()).unwrap()),
    ]
}

fn run(
    model: &Model,
    s: &dyn LinearStructure,
    machines: bool,
    duration_s: f64,
    settings: &LoopSettings,
    strategy: &mut dyn Strategy,
) -> ControlledHistory {
    let (e, drives, start) = case(model, s, machines, 2.5, F1_HZ);
    simulate_controlled(
        model,
        s,
        &e,
        &drives,
        &options(1e-4, duration_s, start),
        settings,
        strategy,
    )
    .unwrap()
}

/// Peak and RMS of the dynamic torque (minus its mean) at torque-meter II after `from_s`.
fn peak_rms(r: &ControlledHistory, from_s: f64) -> (f64, f64) {
    let h = &r.history;
    let tm = &h
        .sensors
        .iter()
        .find(|s| s.0 == "torque-meter-II")
        .unwrap()
        .1;
    let k0 = h.time_s.iter().position(|&t| t >= from_s).unwrap();
    let v = &tm[k0..];
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let peak = v.iter().fold(0.0f64, |m, x| m.max((x - mean).abs()));
    let rms = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
    (peak, rms)
}

#[test]
fn no_strategy_makes_a_damper_inject_energy() {
    // Resonant excitation with exact Bingham stick-slip; FEM and modal structures; the ideal
    // drive and the machines (10 N m mean torque in the torque-meters: the mean removal works).
    let rig = rig_with_speeds();
    let fem = FemStructure::new(&rig, &rig.mesh);
    let modal = ModalStructure::new(ModalModel::for_band(&rig, 150.0, 1.5, 12).unwrap());
    let structures: [(&str, &dyn LinearStructure); 2] = [("fem", &fem), ("modal", &modal)];
    let settings = loop_settings(0.0);
    for (name, s) in structures {
        for machines in [false, true] {
            for (label, mut strategy) in LABELS.iter().zip(strategies(&rig, &settings)) {
                let r = run(&rig, s, machines, 0.5, &settings, strategy.as_mut());
                let h = &r.history;
                let mean = r
                    .damper_power_w
                    .iter()
                    .flatten()
                    .fold(f64::MIN, |a, &p| a.max(p));
                let mut instant = f64::MIN;
                let mut scale = 0.0f64;
                for (t, w) in h.damper_torque_nm.iter().zip(&h.slip_rad_s) {
                    for (m, s) in t.iter().zip(w) {
                        instant = instant.max(m * s);
                        scale = scale.max((m * s).abs());
                    }
                }
                eprintln!(
                    "{name}, machines {machines}, {label}: {:?} switchings, {} events; largest step power {mean:.1e} W, instantaneous {instant:.1e} W (scale {scale:.2} W)",
                    r.switches,
                    h.events.len()
                );
                assert!(r.switches.iter().all(|&n| n > 10), "the strategy switched");
                assert!(!h.events.is_empty(), "stick-slip occurred");
                // Rounding, as for on-off (tests/on_off.rs): powers ~1 W, 1e-12 W is 1e4
                // ulps; an event's end carries the located slip's residual.
                assert!(
                    mean <= 1e-12 * scale.max(1.0),
                    "{name}: step power {mean} W"
                );
                assert!(
                    instant <= 1e-9 * scale.max(1.0),
                    "{name}: instantaneous {instant} W"
                );
            }
        }
    }
}

#[test]
fn each_strategy_reduces_the_resonant_response_against_0_a() {
    // Physics: at 54.4 Hz the 0 A train sits at its free-ring resonance with d(0) = 0.2
    // N m s/rad per damper, a fifth of the open-loop optimum (docs/lab-rig.md): a strategy that
    // adds dissipation when and where the damper can remove vibration energy lowers the
    // resonant peak by a large factor. Asserted: peak and RMS at torque-meter II at most half
    // of the 0 A values (the steady second half of a 1 s run).
    let rig = rig_with_speeds();
    let fem = FemStructure::new(&rig, &rig.mesh);
    let settings = loop_settings(0.0);
    let passive = peak_rms(
        &run(
            &rig,
            &fem,
            false,
            1.0,
            &settings,
            &mut Constant::uniform(&rig, 0.0).unwrap(),
        ),
        0.5,
    );
    eprintln!("0 A: peak {:.3} N m, rms {:.3} N m", passive.0, passive.1);
    for i in [0.5, 1.0, 1.5] {
        let r = run(
            &rig,
            &fem,
            false,
            1.0,
            &settings,
            &mut Constant::uniform(&rig, i).unwrap(),
        );
        let (peak, rms) = peak_rms(&r, 0.5);
        eprintln!("constant {i} A: peak {peak:.3} N m, rms {rms:.3} N m (for comparison)");
    }
    for (label, mut strategy) in LABELS.iter().zip(strategies(&rig, &settings)) {
        let r = run(&rig, &fem, false, 1.0, &settings, strategy.as_mut());
        let (peak, rms) = peak_rms(&r, 0.5);
        let energy: f64 = r.coil_energy_j.iter().map(|e| e.unwrap()).sum();
        eprintln!(
            "{label}: peak {peak:.3} N m ({:.3} of 0 A), rms {rms:.3} N m ({:.3}); {:?} switchings, coil energy {energy:.3} J",
            peak / passive.0,
            rms / passive.1,
            r.switches
        );
        assert!(
            peak < 0.5 * passive.0,
            "{label}: peak {peak} vs {}",
            passive.0
        );
        assert!(rms < 0.5 * passive.1, "{label}: rms {rms} vs {}", passive.1);
    }
}

#[test]
fn a_growing_delay_never_improves_clipped_optimal() {
    // The regulator acts on estimates that are `delay` old when the current arrives: at
    // 54.4 Hz, 2 ms and 5 ms are 39 and 98 degrees of phase, which turn part of the desired
    // dissipation into torque at the wrong time (and the clipping then gives 0 A). The
    // response at torque-meter II must not fall with the delay, within a margin of 2 % of the
    // 0 ms value: the runs are deterministic (no noise), but switching instants move with the
    // delay on the 0.1 ms integration grid.
    let rig = rig_with_speeds();
    let fem = FemStructure::new(&rig, &rig.mesh);
    let mut last: Option<(f64, f64)> = None;
    let mut first: Option<(f64, f64)> = None;
    for delay_ms in [0.0, 2.0, 5.0] {
        let settings = loop_settings(delay_ms * 1e-3);
        let mut strategy =
            ClippedOptimal::new(&rig, &settings, ClippedOptimalSettings::default()).unwrap();
        let (peak, rms) = peak_rms(&run(&rig, &fem, false, 1.0, &settings, &mut strategy), 0.5);
        eprintln!("delay {delay_ms} ms: peak {peak:.3} N m, rms {rms:.3} N m");
        let base = *first.get_or_insert((peak, rms));
        if let Some((p0, r0)) = last {
            assert!(
                peak >= p0 - 0.02 * base.0,
                "{delay_ms} ms: peak {peak} < {p0}"
            );
            assert!(rms >= r0 - 0.02 * base.1, "{delay_ms} ms: rms {rms} < {r0}");
        }
        last = Some((peak, rms));
    }
}

#[test]
fn bad_settings_are_clear_errors() {
    use tordyn_core::control::{EstimatorSettings, MeanRemoval};
    let rig = rig_with_speeds();
    let only_speed = LoopSettings {
        sensors: vec!["speed-damper-1".into()],
        ..LoopSettings::default()
    };
    let e = Lyapunov::new(&rig, &only_speed, LyapunovSettings::default()).unwrap_err();
    assert!(e.message.contains("no torque sensor"), "{e}");
    let settings = loop_settings(0.0);
    let with = |estimator: EstimatorSettings| {
        ClippedOptimal::new(
            &rig,
            &settings,
            ClippedOptimalSettings {
                estimator,
                ..ClippedOptimalSettings::default()
            },
        )
        .unwrap_err()
        .message
    };
    let e = with(EstimatorSettings {
        sensors: vec!["mid-train".into()],
        ..EstimatorSettings::default()
    });
    assert!(e.contains("not one of the loop's sensors"), "{e}");
    let e = with(EstimatorSettings {
        mean: MeanRemoval::Known { values: vec![0.0] },
        ..EstimatorSettings::default()
    });
    assert!(e.contains("known mean values"), "{e}");
    let e = with(EstimatorSettings {
        design_current_a: 3.0,
        ..EstimatorSettings::default()
    });
    assert!(e.contains("design current"), "{e}");
    let e = ClippedOptimal::new(
        &rig,
        &settings,
        ClippedOptimalSettings {
            energy_scale_j: -1.0,
            ..ClippedOptimalSettings::default()
        },
    )
    .unwrap_err();
    assert!(e.message.contains("LQR"), "{e}");
}

/// A reading that overflows (a 5e-324 quantizer: y / q is infinite) stops the run as a
/// numerical failure at its first sample, instead of a NaN estimate silently commanding 0 A
/// for the whole run (defect G03).
#[test]
fn a_non_finite_reading_or_estimate_is_an_error_not_a_passive_run() {
    use tordyn_core::control::{Measurement, Sample};
    use tordyn_core::integration::SimError;
    let rig = rig_with_speeds();
    let modal = ModalStructure::new(ModalModel::for_band(&rig, 150.0, 1.5, 12).unwrap());
    let mut settings = loop_settings(0.0);
    settings.measurement = vec![
        Measurement {
            quantization_step: 5e-324,
            ..Measurement::default()
        },
        Measurement::default(),
    ];
    let (e, drives, start) = case(&rig, &modal, false, 2.5, F1_HZ);
    for (label, mut strategy) in LABELS.iter().zip(strategies(&rig, &settings)) {
        let r = simulate_controlled(
            &rig,
            &modal,
            &e,
            &drives,
            &options(1e-4, 0.05, start),
            &settings,
            strategy.as_mut(),
        );
        match r {
            Err(SimError::ControllerState { t_s, message }) => {
                assert_eq!(t_s, 0.0, "{label}: at the first sample");
                // +inf or -inf, by the sign of the torque.
                assert!(
                    message == "loop sensor `torque-meter-I` reads inf"
                        || message == "loop sensor `torque-meter-I` reads -inf",
                    "{label}: {message}"
                );
            }
            other => panic!("{label}: {:?}", other.map(|h| h.strategy)),
        }
    }
    // The estimate itself: an infinite reading given to the strategy directly.
    for (label, mut strategy) in LABELS.iter().zip(strategies(&rig, &loop_settings(0.0))) {
        strategy.reset();
        let mut setpoints = vec![0.0; rig.dampers.len()];
        let sample = Sample {
            time_s: 0.0,
            period_s: 1e-3,
            measured: &[f64::INFINITY, 0.0],
            valid: &[true, true],
            coil_current_a: &[0.0, 0.0],
            last_setpoint_a: &[0.0, 0.0],
        };
        strategy.update(&sample, &mut setpoints);
        let e = strategy.check_state().expect_err(label);
        assert!(
            e.contains("the Kalman estimate is not finite"),
            "{label}: {e}"
        );
    }
}
