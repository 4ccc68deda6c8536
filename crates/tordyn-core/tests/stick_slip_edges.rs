//! Event handling at its edges: a step far shorter than the usual ones still advances the
//! train, and a ring whose friction switches on inside a step (coil current leaving a current
//! with no friction torque) has its slip reversal there handled like any other: eq. (2.1)'s
//! friction torque always opposes the slip.

mod common;
mod loop_rig;

use common::{lab_rig, lab_rig_edited};

use loop_rig::{options, F1_HZ as F_HZ};
use std::f64::consts::PI;
use tordyn_core::integration::fem::FemStructure;
use tordyn_core::integration::{
    simulate, simulate_with_coils, CoilCurrents, Excitation, SimOptions, Start,
};
use tordyn_core::signal::excitation::TimeFunction;
use tordyn_core::Model;

fn load(model: &Model, phase_rad: f64) -> Vec<Excitation> {
    vec![Excitation {
        station: model.station("brake").unwrap(),
        torque: TimeFunction::Harmonic {
            mean_nm: 0.0,
            amplitude_nm: 2.5,
            frequency_hz: F_HZ,
            phase_rad,
        },
    }]
}

#[test]
fn a_tenth_of_a_microsecond_step_still_advances_the_train() {
    // The step loop ends a step's integration within 1e-12 of the nominal step of its end
    // (rounding of t); a loop that ended "close enough" in absolute time would skip whole
    // short steps. The response to the load from rest after n steps of h, and after n / 2
    // of 2 h, agree at second order (the trapezoidal rule), and neither is zero.
    let m = lab_rig_edited(|t| {
        t + "\n[[sensor]]\nname = \"brake-speed\"\nkind = \"speed\"\nstation = \"brake\"\n"
    });
    let s = FemStructure::new(&m, &m.mesh);
    let mut held = options(1e-7, 2e-5, Start::Rest);
    held.friction_nm = vec![0.0; 2];
    held.viscous_nms_per_rad = vec![1.3; 2];
    let fine = simulate(&m, &s, &load(&m, 0.5), &[], &held).unwrap();
    let coarse = simulate(
        &m,
        &s,
        &load(&m, 0.5),
        &[],
        &SimOptions {
            dt_s: 2e-7,
            ..held.clone()
        },
    )
    .unwrap();
    assert_eq!(fine.steps, 200);
    let speed = |h: &tordyn_core::integration::TimeHistory| {
        *h.sensors
            .iter()
            .find(|(n, _)| n == "brake-speed")
            .unwrap()
            .1
            .last()
            .unwrap()
    };
    let (a, b) = (speed(&fine), speed(&coarse));
    eprintln!("brake speed after 20 us: {a:e} rad/s (h = 0.1 us), {b:e} (h = 0.2 us)");
    assert!(a.abs() > 0.0, "the train moved");
    // Reason: the two differ by the trapezoidal rule's O(h^2) error, observed 1.1e-9 of the
    // response: 1e-7. A skipped step would change it at first order.
    assert!((a - b).abs() < 1e-7 * a.abs(), "{a} {b}");
}

#[test]
fn a_slip_reversal_in_the_step_where_friction_switches_on_is_located() {
    // A characteristic without friction torque at 0 A and a constant viscous part, and a coil
    // current stepped from 0 to 1.5 A at t = 0 through a 3 ms lag: in the first step M_F
    // rises from 0. The load's phase puts a zero crossing of damper 1's slip in the middle of
    // that step (found from the viscous run, where the current stays at 0).
    let d_nms = 0.3;
    let mut m = lab_rig_edited(|t| {
        t.replace(
            "friction_torque_nm = [0.02, 0.23, 0.40]",
            "friction_torque_nm = [0.0, 0.23, 0.40]",
        )
        .replace(
            "viscous_damping_nms_per_rad = [0.20, 0.25, 1.30]",
            "viscous_damping_nms_per_rad = [0.3, 0.3, 0.3]",
        )
    });
    for d in &mut m.dampers {
        d.coil.time_constant_s = 0.003;
    }
    let s = FemStructure::new(&m, &m.mesh);
    let h = 1.0 / (F_HZ * 200.0);
    let start = Start::Harmonic { frequency_hz: F_HZ };
    let coils = |command: f64| CoilCurrents {
        initial_a: vec![0.0; 2],
        command_a: vec![command; 2],
        friction: true,
    };
    // The viscous run (0 A throughout: no friction at all), one period: the first downward
    // zero crossing of damper 1's slip, by linear interpolation between samples.
    let free = simulate_with_coils(
        &m,
        &s,
        &load(&m, 0.0),
        &[],
        &options(h, 1.0 / F_HZ, start),
        &coils(0.0),
    )
    .unwrap();
    let slip = &free.slip_rad_s[0];
    let n = (1..slip.len())
        .find(|&n| slip[n - 1] > 0.0 && slip[n] <= 0.0)
        .expect("the slip reverses within a period");
    let t_zero = free.time_s[n - 1] + h * slip[n - 1] / (slip[n - 1] - slip[n]);
    let phase = 2.0 * PI * F_HZ * (t_zero - 0.5 * h);
    let run = simulate_with_coils(
        &m,
        &s,
        &load(&m, phase),
        &[],
        &options(h, 0.02, start),
        &coils(1.5),
    )
    .unwrap();
    let slip = &run.slip_rad_s[0];
    assert!(
        slip[0] > 0.0 && slip[1] < 0.0,
        "the slip reverses in the first step: {} -> {}",
        slip[0],
        slip[1]
    );
    assert!(run.coil_current_a[0][1] > 0.0, "the current has left 0 A");
    // M_D = -M_F sgn(slip) - d slip: with d constant, M_D + d slip is the friction part,
    // which opposes the slip at every slipping sample.
    for k in 0..2 {
        for (i, (torque, s)) in run.damper_torque_nm[k]
            .iter()
            .zip(&run.slip_rad_s[k])
            .enumerate()
        {
            if *s != 0.0 {
                let friction = torque + d_nms * s;
                // Rounding of the recorded torque (~1 N m): 1e-12 N m.
                assert!(
                    friction * s.signum() <= 1e-12,
                    "damper {k}, sample {i}: friction part {friction} N m at slip {s} rad/s"
                );
            }
        }
    }
}

#[test]
fn each_stick_slip_event_is_located_in_a_few_trial_substeps() {
    // Event location is regula falsi for the first trial, then a safeguarded inverse
    // quadratic interpolation: superlinear, so from a bracket of one step to 1e-11 of it
    // takes about four trials per event (4.27 observed) where regula falsi alone takes eight
    // to ten and bisection ~37 (log2 1e11). Reason for 5: a bisection in place of the first
    // falsi trial costs 5.7 per event, a wrong parabola 7.7 to 8.2 (both measured).
    let m = lab_rig();
    let s = FemStructure::new(&m, &m.mesh);
    let mut held = options(1.0 / (F_HZ * 200.0), 20.0 / F_HZ, Start::Rest);
    held.friction_nm = vec![0.4; 2];
    held.viscous_nms_per_rad = vec![0.5; 2];
    let h = simulate(&m, &s, &load(&m, 0.0), &[], &held).unwrap();
    let events = h.events.len();
    let per_event = h.event_trial_steps as f64 / events as f64;
    eprintln!(
        "{events} events, {} trial sub-steps: {per_event:.2} per event",
        h.event_trial_steps
    );
    assert!(events >= 10, "stick-slip: {events} events");
    // At least 1: an event inside a step costs at least the trial at its root.
    assert!(
        (1.0..=5.0).contains(&per_event),
        "{per_event} trial sub-steps per event"
    );
}
