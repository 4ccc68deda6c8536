//! The `scheduled` strategy on the lab rig (issue 13 items 2 and 7): it locks onto the load
//! frequency within the estimator's stated settling time, then applies the map's current, and
//! on a steady resonant load it equals the open-loop run at that current (the claim the paper
//! cites: with one dominant frequency, open loop is as good as closed loop); it follows a chirp
//! within its stated lag; a growing delay never improves it; it never injects energy.

mod loop_rig;

use loop_rig::{case, held_options, options, rig_with_speeds, F1_HZ};
use tordyn_core::control::{LoopSettings, Scheduled, ScheduledSettings};
use tordyn_core::integration::fem::FemStructure;
use tordyn_core::integration::{simulate, simulate_controlled, ControlledHistory, Excitation};
use tordyn_core::signal::excitation::TimeFunction;
use tordyn_core::Model;

const DT_S: f64 = 1e-4;

fn loop_settings(delay_s: f64) -> LoopSettings {
    LoopSettings {
        sensors: vec!["torque-meter-I".into(), "torque-meter-II".into()],
        delay_s,
        ..LoopSettings::default()
    }
}

fn strategy(model: &Model, settings: &LoopSettings) -> Scheduled {
    let s = ScheduledSettings {
        frequency_sensor: Some("torque-meter-II".into()),
        ..ScheduledSettings::default()
    };
    Scheduled::new(model, settings, s).unwrap()
}

fn diagnostic<'h>(r: &'h ControlledHistory, name: &str) -> &'h [f64] {
    &r.diagnostics.iter().find(|d| d.0 == name).unwrap().1
}

/// Peak of the dynamic torque (minus its mean) at torque-meter II after `from_s`.
fn peak(time_s: &[f64], sensors: &[(String, Vec<f64>)], from_s: f64) -> f64 {
    let tm = &sensors.iter().find(|s| s.0 == "torque-meter-II").unwrap().1;
    let k0 = time_s.iter().position(|&t| t >= from_s).unwrap();
    let v = &tm[k0..];
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    v.iter().fold(0.0f64, |m, x| m.max((x - mean).abs()))
}

/// Samples (indices into the loop's samples) from `from_s` on.
fn samples_from(r: &ControlledHistory, from_s: f64) -> Vec<usize> {
    (0..r.sample_time_s.len())
        .filter(|&k| r.sample_time_s[k] >= from_s)
        .collect()
}

#[test]
fn on_a_resonant_load_it_locks_and_equals_the_open_loop_run_at_the_map_current() {
    let rig = rig_with_speeds();
    let fem = FemStructure::new(&rig, &rig.mesh);
    let settings = loop_settings(0.0);
    let mut s = strategy(&rig, &settings);
    let settle = s.settling_time_s(F1_HZ);
    let (e, drives, start) = case(&rig, &fem, false, 2.5, F1_HZ);
    let duration = 3.0;
    let r = simulate_controlled(
        &rig,
        &fem,
        &e,
        &drives,
        &options(DT_S, duration, start),
        &settings,
        &mut s,
    )
    .unwrap();
    let f = diagnostic(&r, "estimated_frequency_hz");
    let locked = diagnostic(&r, "locked");
    let first_lock = r.sample_time_s[locked.iter().position(|&l| l == 1.0).unwrap()];
    eprintln!("settling bound {settle:.3} s, first lock at {first_lock:.3} s");
    // Reason: the estimator's documented bound (signal/frequency_estimator.rs) for a periodic
    // torque; the stick-slip harmonics lie outside its band-pass.
    assert!(
        first_lock <= settle,
        "locked at {first_lock} s > {settle} s"
    );
    // At 54.4 Hz the map asks for 1.5 A: the rings lock, and the locked train's own mode
    // (49 Hz, lightly damped) rings out over about a second, beating with the load in the
    // torque the estimator reads (observed: the estimate swings by up to 2.6 Hz in the first
    // second). Over the last second that transient has decayed.
    let tail = samples_from(&r, duration - 1.0);
    let worst = tail
        .iter()
        .map(|&k| (f[k] - F1_HZ).abs())
        .fold(0.0, f64::max);
    eprintln!("last second: estimate within {worst:.3} Hz of {F1_HZ} Hz");
    // Reason: observed 0.05 Hz (the decayed beating and the crossings' interpolation); the
    // map's current is flat within 0.3 Hz of F1 (checked below).
    assert!(worst < 0.3, "{worst}");
    assert!(tail.iter().all(|&k| locked[k] == 1.0));
    let (lo, hi) = (-30..=30)
        .map(|k| s.map().current_at(0, F1_HZ + 0.01 * k as f64))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), i| {
            (a.min(i), b.max(i))
        });
    let applied = *r.setpoint_a[0].last().unwrap();
    assert!(
        applied >= lo - 1e-12 && applied <= hi + 1e-12,
        "{applied} not in [{lo}, {hi}]"
    );
    // The open-loop run at the same constant current: once the current is held, both trains
    // obey the same equations, so their steady responses agree over the last 0.5 s. Reason
    // for 3 %: the closed-loop run spent its first 0.13 s at the fallback 0 A and switched,
    // and the locked mode's transient of that switch has decayed to a few percent by then.
    let open = simulate(
        &rig,
        &fem,
        &e,
        &drives,
        &held_options(&rig, DT_S, duration, start, applied),
    )
    .unwrap();
    let passive = simulate(
        &rig,
        &fem,
        &e,
        &drives,
        &held_options(&rig, DT_S, duration, start, 0.0),
    )
    .unwrap();
    let from = duration - 0.5;
    let closed_peak = peak(&r.history.time_s, &r.history.sensors, from);
    let open_peak = peak(&open.time_s, &open.sensors, from);
    let passive_peak = peak(&passive.time_s, &passive.sensors, from);
    eprintln!("torque-meter II peak over the last 0.5 s: scheduled {closed_peak:.3}, open loop at {applied:.3} A {open_peak:.3}, 0 A {passive_peak:.3} N m");
    assert!(
        (closed_peak - open_peak).abs() <= 0.03 * open_peak,
        "{closed_peak} vs {open_peak}"
    );
    assert!(closed_peak < 0.5 * passive_peak);
}

#[test]
fn it_follows_a_chirp_within_the_estimators_lag() {
    let rig = rig_with_speeds();
    let fem = FemStructure::new(&rig, &rig.mesh);
    let settings = loop_settings(0.0);
    let mut s = strategy(&rig, &settings);
    // 40 -> 70 Hz over 3 s: 10 Hz/s, the rate of the estimator's own chirp test.
    let (f0, f1, span) = (40.0, 70.0, 3.0);
    let rate = (f1 - f0) / span;
    let e = vec![Excitation {
        station: rig.station("brake").unwrap(),
        torque: TimeFunction::Chirp {
            mean_nm: 0.0,
            amplitude_nm: 2.5,
            f0_hz: f0,
            f1_hz: f1,
            duration_s: span,
        },
    }];
    let start = tordyn_core::integration::Start::Rest;
    let r = simulate_controlled(
        &rig,
        &fem,
        &e,
        &[],
        &options(DT_S, span, start),
        &settings,
        &mut s,
    )
    .unwrap();
    let f = diagnostic(&r, "estimated_frequency_hz");
    let locked = diagnostic(&r, "locked");
    // The set-point changes where the map switches the rings from free to locked (51-54 Hz
    // on the sweep up): the locked mode's transient (49 Hz, decay time 1 / (zeta w) ~ 0.6 s)
    // then beats with the load in the torque, and the estimate with it (observed: up to
    // 1.9 Hz, 0.4 Hz still 0.3 s after the switch). Away from such a switch the estimate is
    // the swept frequency of the estimator's stated lag ago.
    let record_dt = r.history.time_s[1] - r.history.time_s[0];
    let mut last_change = f64::NEG_INFINITY;
    let mut previous = r.setpoint_a[0][0];
    let mut worst = 0.0f64;
    let mut counted = 0;
    for (k, &t) in r.sample_time_s.iter().enumerate() {
        let sp = r.setpoint_a[0][((t / record_dt).round() as usize).min(r.setpoint_a[0].len() - 1)];
        if (sp - previous).abs() > 0.1 {
            last_change = t;
        }
        previous = sp;
        if t < s.settling_time_s(f0) + 0.2 || locked[k] != 1.0 || t < last_change + 0.6 {
            continue;
        }
        let truth = f0 + rate * t;
        let expected = truth - rate * s.tracking_lag_s(truth);
        worst = worst.max((f[k] - expected).abs());
        counted += 1;
    }
    eprintln!("chirp {rate} Hz/s: {counted} locked samples, worst deviation from the lagged truth {worst:.3} Hz");
    // Reason: the estimator's own chirp test on a clean sine deviates from its stated lag by
    // 2.3e-4 Hz; the train's torque is no clean chirp: observed 0.38 Hz at 50-51 Hz on the
    // approach to the 54.4 Hz resonance, where the response's phase against the load turns
    // (group delay 8-14 ms there, -d arg H / d omega of the FRF: 0.1 Hz at 10 Hz/s) and the
    // free vibration left by the start still rings. 0.5 Hz: well inside the 3 Hz over which
    // the map's current moves from 0 to 1.5 A near the resonance.
    assert!(counted > 1500, "{counted}");
    assert!(worst < 0.5, "{worst}");
}

#[test]
fn a_growing_delay_never_improves_it_and_it_never_injects_energy() {
    // Once locked, the set-point is constant on a steady load; a delay only postpones when the
    // map's current arrives. Over the first second the peak is the locked mode's transient,
    // whose size depends on the phase at which the rings lock (observed: it can fall with the
    // delay there); over the last second of 3 s that transient has decayed, and a later
    // current cannot leave a smaller response. Margin 2 % of the undelayed peak.
    let rig = rig_with_speeds();
    let fem = FemStructure::new(&rig, &rig.mesh);
    let (e, drives, start) = case(&rig, &fem, false, 2.5, F1_HZ);
    let mut last: Option<f64> = None;
    let mut first: Option<f64> = None;
    for delay_ms in [0.0, 2.0, 5.0] {
        let settings = loop_settings(delay_ms * 1e-3);
        let mut s = strategy(&rig, &settings);
        let r = simulate_controlled(
            &rig,
            &fem,
            &e,
            &drives,
            &options(DT_S, 3.0, start),
            &settings,
            &mut s,
        )
        .unwrap();
        let p = peak(&r.history.time_s, &r.history.sensors, 2.0);
        eprintln!("delay {delay_ms} ms: peak over the last second {p:.3} N m");
        let base = *first.get_or_insert(p);
        if let Some(p0) = last {
            assert!(p >= p0 - 0.02 * base, "{delay_ms} ms: {p} < {p0}");
        }
        last = Some(p);
        let scale = r
            .damper_power_w
            .iter()
            .flatten()
            .fold(0.0f64, |a, v| a.max(v.abs()));
        let worst = r
            .damper_power_w
            .iter()
            .flatten()
            .fold(f64::NEG_INFINITY, |a, &v| a.max(v));
        // Reason: the damper's power is -(M_F |slip| + d slip^2) <= 0; rounding only.
        assert!(worst <= 1e-12 * scale, "{worst} W against {scale} W");
    }
}
