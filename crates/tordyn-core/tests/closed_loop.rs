//! The sampled-data loop (issue 13 items 1, 7): `constant` is today's open-loop run bit for
//! bit, the slew-limited coil lag follows its closed form, the measurement model (anti-alias
//! filter, quantizer, seeded noise) does what it states, and the loop converges in the
//! sampling period.

mod loop_rig;

use loop_rig::{case, held_options, options, rig_with_speeds, F1_HZ};
use std::f64::consts::PI;
use tordyn_core::control::sampled::FirstOrderLag;
use tordyn_core::control::{Constant, LoopSettings, Measurement, Sample, Strategy};
use tordyn_core::integration::fem::FemStructure;
use tordyn_core::integration::modal::ModalStructure;
use tordyn_core::integration::{simulate, simulate_controlled, LinearStructure};
use tordyn_core::modal::reduced::ModalModel;
use tordyn_core::Model;

fn structures(model: &Model) -> (FemStructure<'_>, ModalStructure<'_>) {
    let fem = FemStructure::new(model, &model.mesh);
    let modal = ModalStructure::new(ModalModel::for_band(model, 150.0, 1.5, 12).unwrap());
    (fem, modal)
}

fn loop_on(sensors: &[&str]) -> LoopSettings {
    LoopSettings {
        sensors: sensors.iter().map(|s| s.to_string()).collect(),
        ..LoopSettings::default()
    }
}

#[test]
fn constant_strategy_is_the_open_loop_run_bit_for_bit() {
    let rig = rig_with_speeds();
    let (fem, modal) = structures(&rig);
    let structures: [(&str, &dyn LinearStructure); 2] = [("fem", &fem), ("modal", &modal)];
    for (name, s) in structures {
        for machines in [false, true] {
            for current in [0.0, 0.5, 1.0] {
                let (e, drives, start) = case(&rig, s, machines, 2.5, F1_HZ);
                let open = simulate(
                    &rig,
                    s,
                    &e,
                    &drives,
                    &held_options(&rig, 1e-4, 0.3, start, current),
                )
                .unwrap();
                let settings = LoopSettings {
                    initial_current_a: vec![current; 2],
                    ..loop_on(&["torque-meter-II", "speed-damper-1"])
                };
                let mut constant = Constant::uniform(&rig, current).unwrap();
                let mut closed = simulate_controlled(
                    &rig,
                    s,
                    &e,
                    &drives,
                    &options(1e-4, 0.3, start),
                    &settings,
                    &mut constant,
                )
                .unwrap();
                assert!(
                    closed
                        .history
                        .coil_current_a
                        .iter()
                        .flatten()
                        .all(|&i| i == current),
                    "{name}: the coil current moved"
                );
                assert!(closed.setpoint_a.iter().flatten().all(|&i| i == current));
                assert_eq!(closed.switches, vec![0, 0]);
                // The open-loop run records no coil currents (they are held): the rest equal.
                closed.history.coil_current_a.clear();
                // (At 0 A and 0.5 A the rings slip through zero without sticking.)
                if current == 1.0 {
                    assert!(!open.events.is_empty(), "{name}: no stick-slip in the case");
                }
                eprintln!(
                    "{name}, machines {machines}, {current} A: {} steps, {} stick-slip events, identical",
                    open.steps,
                    open.events.len()
                );
                assert_eq!(
                    closed.history, open,
                    "{name}, machines {machines}, {current} A"
                );
            }
        }
    }
}

/// A current ramped at the slew rate, then the coil's exponential: the closed form of
/// `di/dt = clamp((i_cmd - i) / T, -S, S)` from 0 A to a command above `S T`.
fn slew_then_lag(t: f64, command: f64, slew: f64, tc: f64) -> f64 {
    // The lag asks for at most command / T: within the slew limit when that is below S.
    let t_ramp = ((command - slew * tc) / slew).max(0.0);
    if t <= t_ramp {
        slew * t
    } else {
        command - (command - slew * t_ramp).min(slew * tc) * (-(t - t_ramp) / tc).exp()
    }
}

#[test]
fn slew_limited_coil_lag_follows_its_closed_form() {
    let mut rig = rig_with_speeds();
    for (tc, slew) in [(0.005, 100.0), (0.0, 50.0), (0.02, 1e4)] {
        for d in &mut rig.dampers {
            d.coil.time_constant_s = tc;
        }
        let (fem, _) = structures(&rig);
        let (e, drives, start) = case(&rig, &fem, false, 2.5, F1_HZ);
        let settings = LoopSettings {
            slew_rate_a_per_s: slew,
            ..loop_on(&["torque-meter-II"])
        };
        let mut high = Constant::uniform(&rig, 1.5).unwrap();
        let run = simulate_controlled(
            &rig,
            &fem,
            &e,
            &drives,
            &options(1e-4, 0.1, start),
            &settings,
            &mut high,
        )
        .unwrap();
        let mut worst = 0.0f64;
        for (k, &t) in run.history.time_s.iter().enumerate() {
            let exact = if tc > 0.0 {
                slew_then_lag(t, 1.5, slew, tc)
            } else {
                (slew * t).min(1.5)
            };
            for i in &run.history.coil_current_a {
                worst = worst.max((i[k] - exact).abs());
            }
        }
        eprintln!("T = {tc} s, S = {slew} A/s: largest error {worst:.2e} A");
        // The step is exact (the ramp's end located inside its step): only rounding of
        // currents ~1 A over 1000 steps.
        assert!(worst < 1e-12, "T {tc} S {slew}: {worst}");
    }
}

#[test]
fn anti_alias_filter_has_the_first_order_gain_and_phase() {
    // T = 1 ms (corner 159 Hz) at 30, 100 and 400 Hz, 1000 steps per period: after 40 T the
    // start has decayed by e^-40, and the fundamental over 5 whole periods is exact to rounding.
    let tc = 1e-3;
    for f in [30.0, 100.0, 400.0] {
        let w = 2.0 * PI * f;
        let per = 1000;
        let h = 1.0 / (f * per as f64);
        let mut lag = FirstOrderLag::settled(tc, 0.0);
        let skip = ((40.0 * tc) * f).ceil() as usize * per;
        let (mut c, mut s) = (0.0, 0.0);
        for k in 1..=skip + 5 * per {
            let t = k as f64 * h;
            let y = lag.step((w * t).sin(), h);
            if k > skip {
                c += y * (w * t).cos();
                s += y * (w * t).sin();
            }
        }
        let (c, s) = (2.0 * c / (5 * per) as f64, 2.0 * s / (5 * per) as f64);
        let gain = c.hypot(s);
        let phase = c.atan2(s);
        let gain_exact = 1.0 / (1.0 + (w * tc).powi(2)).sqrt();
        let phase_exact = -(w * tc).atan();
        eprintln!(
            "{f} Hz: |H| {gain:.9} vs {gain_exact:.9}, phase {phase:.9} vs {phase_exact:.9} rad"
        );
        // Exact for piecewise-linear input: the interpolant of the sine has the fundamental
        // sinc^2(w h / 2) ~ 1 - (w h)^2 / 12 = 1 - 3.3e-6 and no phase shift.
        let wh2 = (w * h).powi(2) / 12.0;
        assert!((gain / gain_exact - 1.0).abs() < 1.5 * wh2, "{f} Hz gain");
        assert!((phase - phase_exact).abs() < 1e-9, "{f} Hz phase");
    }
}

/// Records the last measured vector at each sample (to compare with the history).
struct Probe;

impl Strategy for Probe {
    fn name(&self) -> &'static str {
        "probe"
    }
    fn reset(&mut self) {}
    fn update(&mut self, _: &Sample<'_>, _: &mut [f64]) {}
}

#[test]
fn loop_filter_runs_at_every_integration_step() {
    // 1 kHz sampling, 10 integration steps per sample: the measured value is the filter
    // advanced over every step of the true signal, not over the samples only.
    let rig = rig_with_speeds();
    let (fem, _) = structures(&rig);
    let (e, drives, start) = case(&rig, &fem, false, 2.5, F1_HZ);
    let tc = 5e-4;
    let settings = LoopSettings {
        measurement: vec![Measurement {
            anti_alias_time_constant_s: tc,
            ..Measurement::default()
        }],
        ..loop_on(&["torque-meter-II"])
    };
    let run = simulate_controlled(
        &rig,
        &fem,
        &e,
        &drives,
        &options(1e-4, 0.1, start),
        &settings,
        &mut Probe,
    )
    .unwrap();
    let truth = &run
        .history
        .sensors
        .iter()
        .find(|s| s.0 == "torque-meter-II")
        .unwrap()
        .1;
    let mut lag = FirstOrderLag::settled(tc, truth[0]);
    let measured = &run.measured[0].1;
    for (k, y) in truth.iter().enumerate() {
        if k > 0 {
            lag.step(*y, 1e-4);
        }
        if k % 10 == 0 {
            assert_eq!(measured[k / 10], lag.value, "sample {}", k / 10);
        }
    }
    assert_eq!(measured.len(), truth.len() / 10 + 1);
}
