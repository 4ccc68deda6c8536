//! The on-off (skyhook-analogue) strategy and the loop's convergence in the sampling period
//! (issue 13 item 7): no damper ever injects energy, the ring observer tracks the true ring
//! slip, and 20 kHz and 40 kHz sampling agree.

mod common;
mod loop_rig;

use loop_rig::{case, options, rig_with_speeds, F1_HZ};
use tordyn_core::control::{LoopSettings, OnOff, OnOffSettings, Sample, Strategy};
use tordyn_core::integration::fem::FemStructure;
use tordyn_core::integration::modal::ModalStructure;
use tordyn_core::integration::{simulate_controlled, ControlledHistory, LinearStructure};
use tordyn_core::modal::reduced::ModalModel;
use tordyn_core::Model;

const SENSORS: [&str; 3] = ["torque-meter-II", "speed-damper-1", "speed-damper-2"];

fn loop_at(sampling_hz: f64) -> LoopSettings {
    LoopSettings {
        sampling_hz,
        sensors: SENSORS.iter().map(|s| s.to_string()).collect(),
        ..LoopSettings::default()
    }
}

fn on_off(model: &Model, settings: &LoopSettings) -> OnOff {
    let speeds = vec!["speed-damper-1".into(), "speed-damper-2".into()];
    OnOff::new(
        model,
        settings,
        OnOffSettings {
            speed_sensors: speeds,
            ..OnOffSettings::default()
        },
    )
    .unwrap()
}

fn run(
    model: &Model,
    s: &dyn LinearStructure,
    machines: bool,
    dt_s: f64,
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
        &options(dt_s, duration_s, start),
        settings,
        strategy,
    )
    .unwrap()
}

#[test]
fn on_off_never_makes_a_damper_inject_energy() {
    // Resonant excitation with exact Bingham stick-slip; coils without lag (currents jump at
    // the samples) and with a 3 ms lag and a 500 A/s slew limit (currents change inside steps:
    // M_F and d trapezoidal over the step); FEM and modal structures, ideal drive and machines.
    let mut rig = rig_with_speeds();
    for (tc, slew) in [(0.0, f64::INFINITY), (0.003, 500.0)] {
        for d in &mut rig.dampers {
            d.coil.time_constant_s = tc;
        }
        let fem = FemStructure::new(&rig, &rig.mesh);
        let modal = ModalStructure::new(ModalModel::for_band(&rig, 150.0, 1.5, 12).unwrap());
        let structures: [(&str, &dyn LinearStructure); 2] = [("fem", &fem), ("modal", &modal)];
        for (name, s) in structures {
            for machines in [false, true] {
                let settings = LoopSettings {
                    slew_rate_a_per_s: slew,
                    ..loop_at(1000.0)
                };
                let mut strategy = on_off(&rig, &settings);
                let r = run(&rig, s, machines, 1e-4, 0.5, &settings, &mut strategy);
                let h = &r.history;
                // The step's mean power (the energy balance's term) and the instantaneous
                // M_D dOmega at every step end.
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
                    "{name}, machines {machines}, T {tc} s: {} switchings, {} events; largest step power {mean:.1e} W, instantaneous {instant:.1e} W (scale {scale:.2} W)",
                    r.switches.iter().sum::<usize>(),
                    h.events.len()
                );
                // The loop's per-step damper energies add up to the run's own account of the
                // damper dissipation (the same sub-step terms, summed per step first): rounding.
                for (k, p) in r.damper_power_w.iter().enumerate() {
                    let from_steps = -p.iter().sum::<f64>() * 1e-4;
                    let total = h.energy.damper_dissipation_j[k];
                    assert!(total > 0.0, "{name}: damper {k} dissipates");
                    assert!(
                        (from_steps - total).abs() <= 1e-12 * total,
                        "{name}: damper {k}: {from_steps} J from the steps, {total} J in all"
                    );
                }
                assert!(r.switches.iter().all(|&n| n > 10), "the strategy switched");
                assert!(!h.events.is_empty(), "stick-slip occurred");
                // Rounding: powers ~1 W, so 1e-12 W is 1e4 ulps; the instantaneous value at an
                // event's end carries the located slip's residual (1e-11 of its change).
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
fn ring_observer_tracks_the_true_slip() {
    let rig = rig_with_speeds();
    let fem = FemStructure::new(&rig, &rig.mesh);
    let mut errors = Vec::new();
    for sampling_hz in [1000.0, 5000.0] {
        let settings = loop_at(sampling_hz);
        let mut strategy = on_off(&rig, &settings);
        let r = run(&rig, &fem, false, 1e-4, 0.5, &settings, &mut strategy);
        let per = (1e4 / sampling_hz) as usize;
        for k in 0..2 {
            let observed = &r.diagnostics[2 * k + 1].1;
            let truth = &r.history.slip_rad_s[k];
            // After 0.1 s (5 J / d(0) of the wrong start) the start has decayed.
            let from = (0.1 * sampling_hz) as usize;
            let (mut err, mut amp) = (0.0f64, 0.0f64);
            for (j, o) in observed.iter().enumerate().skip(from) {
                err = err.max((o - truth[j * per]).abs());
                amp = amp.max(truth[j * per].abs());
            }
            // One period's friction speed change h M_F(1.5 A) / J (a stick or a slip reversal
            // is found only on the sample grid) plus 2 % of the slip amplitude (the shaft
            // speed linear between samples, the trapezoidal viscous part).
            let mf_max = 0.57;
            let bound = mf_max / (sampling_hz * rig.dampers[k].ring_inertia_kg_m2) + 0.02 * amp;
            eprintln!("{sampling_hz} Hz, damper {k}: observer error {err:.3e} rad/s of slip amplitude {amp:.3} (bound {bound:.3e})");
            assert!(err < bound, "{sampling_hz} Hz damper {k}: {err}");
            errors.push(err);
        }
    }
    // Faster sampling tracks better: at least halved from 1 to 5 kHz.
    assert!(
        errors[2] < 0.5 * errors[0] && errors[3] < 0.5 * errors[1],
        "{errors:?}"
    );
}

/// A strategy whose output is continuous in time: the current follows the measured torque,
/// `i = 0.75 (1 + tanh(T / 10 N m))` A.
struct Follow;

impl Strategy for Follow {
    fn name(&self) -> &'static str {
        "follow"
    }
    fn reset(&mut self) {}
    fn update(&mut self, s: &Sample<'_>, out: &mut [f64]) {
        let i = 0.75 * (1.0 + (s.measured[0] / 10.0).tanh());
        out.fill(i);
    }
}

#[test]
fn sampling_at_20_and_40_khz_agree() {
    let mut rig = rig_with_speeds();
    for d in &mut rig.dampers {
        d.coil.time_constant_s = 0.003;
    }
    let fem = FemStructure::new(&rig, &rig.mesh);
    let dt = 2.5e-5;
    let torque = |r: &ControlledHistory| r.history.sensors[1].1.clone();
    let runs: Vec<Vec<f64>> = [10e3, 20e3, 40e3]
        .iter()
        .map(|&f| torque(&run(&rig, &fem, false, dt, 0.3, &loop_at(f), &mut Follow)))
        .collect();
    let diff = |a: &[f64], b: &[f64]| {
        let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        a.iter()
            .zip(b)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
            / scale
    };
    let (d10, d20) = (diff(&runs[0], &runs[1]), diff(&runs[1], &runs[2]));
    eprintln!("torque-meter-II, largest difference / peak: 10-20 kHz {d10:.3e}, 20-40 kHz {d20:.3e}, ratio {:.2}", d10 / d20);
    // The zero-order hold delays the set-point by T_s / 2 on average: the loop's error is first
    // order in the sampling period, so halving it halves the difference (ratio 2), and the
    // 20-40 kHz difference estimates the 40 kHz run's own error. The integration step is the
    // same in all three runs, so this is the sampling's error alone.
    assert!(
        (1.8..2.2).contains(&(d10 / d20)),
        "not first order: {}",
        d10 / d20
    );
    assert!(d20 < 2e-3, "20 and 40 kHz differ by {d20:e} of the peak");
}

#[test]
fn the_recorded_damper_torque_obeys_the_ring_equation_across_the_loops_current_jumps() {
    // Coils without lag: the currents jump at the samples, between two steps, so the torque
    // recorded at a step's end must be the one under the new currents (for a stuck ring: the
    // holding torque recomputed after the jump). The ring's equation J_r dw/dt = -T, which the
    // trapezoidal rule takes as J_r (w1 - w0) = -h (T0 + T1) / 2, then holds on every step
    // that no event splits and that does not end at a jump, the steps after a jump included.
    let mut rig = rig_with_speeds();
    for d in &mut rig.dampers {
        d.coil.time_constant_s = 0.0;
    }
    // The modal structure: its accelerations couple every station at once, so a stuck ring's
    // holding torque depends on the other ring's friction (in the FEM chain only through the
    // shaft elements between them).
    let s = ModalStructure::new(ModalModel::for_band(&rig, 150.0, 1.5, 12).unwrap());
    let settings = loop_at(1000.0);
    // Damper 1 held at 1.5 A (its ring sticks for long spells) while damper 2 toggles between
    // 0.5 and 1 A every 3 ms: the jumps come while ring 1 is stuck and ring 2 slips, so ring
    // 1's holding torque changes with ring 2's friction at the jump (2e-5 s steps keep ring
    // 2's slip clear of zero on most steps after a jump).
    struct Toggle;
    impl Strategy for Toggle {
        fn name(&self) -> &'static str {
            "toggle"
        }
        fn reset(&mut self) {}
        fn update(&mut self, sample: &Sample<'_>, setpoints_a: &mut [f64]) {
            setpoints_a[0] = 1.5;
            let phase = (sample.time_s / 3e-3).round() as usize;
            setpoints_a[1] = if phase % 2 == 0 { 0.5 } else { 1.0 };
        }
    }
    // A load small enough for 1.5 A to hold ring 1 most of the time.
    let (e, drives, start) = case(&rig, &s, false, 0.5, F1_HZ);
    let r = simulate_controlled(
        &rig,
        &s,
        &e,
        &drives,
        &options(2e-5, 0.3, start),
        &settings,
        &mut Toggle,
    )
    .unwrap();
    let h = &r.history;
    let station_speed = |k: usize| {
        let name = format!("speed-damper-{}", k + 1);
        &h.sensors.iter().find(|(n, _)| *n == name).unwrap().1
    };
    let (mut after_jump, mut jumps_checked) = (0, 0);
    for k in 0..2 {
        let (worst, _) = common::ring_equation_residual(
            h,
            station_speed(k),
            k,
            rig.dampers[k].ring_inertia_kg_m2,
            2e-5,
            |i| {
                // From the second step on: whether a current jumped is read against the step
                // before.
                if i == 0 {
                    return false;
                }
                // A slipping ring can pass through zero slip inside a step without sticking
                // (its holding torque beyond M_F there: no event is recorded): the friction
                // torque flips there, and the step is split at that instant for every ring.
                // Only steps on which every ring is stuck at both ends, or slips farther from
                // zero than twice the step's change of slip, are taken.
                let calm = |r: usize| {
                    let (a, b) = (h.slip_rad_s[r][i], h.slip_rad_s[r][i + 1]);
                    (a == 0.0 && b == 0.0)
                        || (a.signum() == b.signum() && a.abs().min(b.abs()) > 2.0 * (b - a).abs())
                };
                // A step that ends at a jump ran under the old currents, but its end is
                // recorded under the new ones: left out, as steps split by an event are.
                let ends_at_jump = h.coil_current_a.iter().any(|c| c[i + 1] != c[i]);
                if !(0..2).all(calm) || ends_at_jump {
                    return false;
                }
                if h.coil_current_a.iter().any(|c| c[i] != c[i - 1]) {
                    jumps_checked += 1;
                    if h.slip_rad_s[k][i] == 0.0 && h.slip_rad_s[k][i + 1] == 0.0 {
                        after_jump += 1;
                    }
                }
                true
            },
        );
        eprintln!("damper {k}: ring equation off by {worst:.2e} N m");
        // Reason: as for the uncontrolled run (time_domain.rs): rounding of a difference of
        // recorded speeds times J_r / h against torques of ~1 N m, observed <= 3.2e-13 N m;
        // a holding torque left from before a jump is off by 2.8e-11 here (the modal
        // coupling of the two stations is weak), so 1e-11.
        assert!(worst < 1e-11, "damper {k}: {worst:e} N m");
    }
    let stuck_steps: usize = h
        .slip_rad_s
        .iter()
        .map(|s| s.iter().filter(|v| **v == 0.0).count())
        .sum();
    eprintln!("{after_jump} steps of a stuck ring right after a current jump, {jumps_checked} after a jump, {stuck_steps} stuck samples, {} switches", r.switches.iter().sum::<usize>());
    assert!(
        after_jump > 10,
        "the case has stuck rings at jumps: {after_jump}"
    );
}
