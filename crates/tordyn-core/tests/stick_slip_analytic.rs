//! Stick-slip event timing against the closed-form Coulomb solution: a free disk J driven by
//! T0 sin(w t) carries one Bingham ring J_r with d = 0 (pure Coulomb friction M_F). While
//! stuck both turn together, (J + J_r) a = T, and the ring holds J_r T / (J + J_r); it breaks
//! away where that reaches M_F. While slipping, J a = T - s M_F and J_r a_r = s M_F, so the
//! slip is a closed form in t; the ring sticks again where it returns to zero (if the holding
//! torque is then within M_F, else it slips the other way without an event).

mod common;

use common::{model, roots};
use std::f64::consts::PI;
use tordyn_core::integration::fem::FemStructure;
use tordyn_core::integration::{simulate, EventKind, Excitation, SimOptions, Start};
use tordyn_core::signal::excitation::TimeFunction;

const J: f64 = 0.02;
const JR: f64 = 0.004;
const T0: f64 = 1.0;
const F_HZ: f64 = 20.0;

/// Reference events (time, kind) up to `end_s` from rest (stuck at t = 0).
fn reference(mf: f64, end_s: f64) -> Vec<(f64, EventKind)> {
    let w = 2.0 * PI * F_HZ;
    let torque = |t: f64| T0 * (w * t).sin();
    let hold = |t: f64| JR * torque(t) / (J + JR);
    let mut out = Vec::new();
    let (mut t, mut stuck, mut s) = (0.0, true, 0.0);
    // Fine scans (1e-6 of a period) plus bisection: far below the simulation's step.
    let scan = |a: f64| (a, a + 1.0 / F_HZ, 200_000);
    while t < end_s {
        if stuck {
            let (a, b, n) = scan(t + 1e-12);
            let Some(&tb) = roots(|x| mf - hold(x).abs(), a, b, n).first() else {
                break;
            };
            t = tb;
            s = torque(t).signum();
            stuck = false;
            out.push((t, EventKind::BreakAway));
        } else {
            let t_b = t;
            let slip = move |x: f64| {
                T0 / (J * w) * ((w * t_b).cos() - (w * x).cos())
                    - s * mf * (x - t_b) * (1.0 / J + 1.0 / JR)
            };
            let (a, b, n) = scan(t + 1e-9);
            let Some(&tz) = roots(slip, a, b, n).first() else {
                break;
            };
            t = tz;
            if hold(t).abs() <= mf {
                stuck = true;
                out.push((t, EventKind::Stick));
            } else {
                s = -s;
            }
        }
    }
    out.retain(|e| e.0 <= end_s);
    out
}

#[test]
fn stick_and_break_away_times_match_the_coulomb_closed_form() {
    let m = model(&format!(
        "[[station]]\nname = \"s\"\n\
         [[rigid_body]]\nname = \"disk\"\nstation = \"s\"\ninertia_kg_m2 = {J}\n\
         [[characteristic]]\nname = \"mr\"\ncurrent_a = [0.0, 1.0]\nfriction_torque_nm = [0.1, 0.1]\nviscous_damping_nms_per_rad = [0.0, 0.0]\n\
         [[damper]]\nname = \"d\"\nstation = \"s\"\nring_inertia_kg_m2 = {JR}\ncharacteristic = \"mr\"\n\
         [[sensor]]\nname = \"w\"\nkind = \"speed\"\nstation = \"s\"\n"
    ));
    let s = FemStructure::new(&m, &m.mesh);
    let load = vec![Excitation {
        station: m.station("s").unwrap(),
        torque: TimeFunction::Harmonic {
            mean_nm: 0.0,
            amplitude_nm: T0,
            frequency_hz: F_HZ,
            phase_rad: 0.0,
        },
    }];
    for (mf, per) in [(0.1, 400), (0.1, 1600), (0.15, 400)] {
        let periods = 5;
        let h = 1.0 / (F_HZ * per as f64);
        let sim = simulate(
            &m,
            &s,
            &load,
            &[],
            &SimOptions {
                steady: None,
                dt_s: h,
                duration_s: periods as f64 / F_HZ,
                record_every: 1,
                start: Start::Rest,
                friction_nm: vec![mf],
                viscous_nms_per_rad: vec![0.0],
                coupling: Default::default(),
            },
        )
        .unwrap();
        let got: Vec<(f64, EventKind)> = sim
            .events
            .iter()
            .filter(|e| e.time_s > 0.0)
            .map(|e| (e.time_s, e.kind))
            .collect();
        // Leave out a reference event within a step of the end (the run may not reach it).
        let want: Vec<_> = reference(mf, periods as f64 / F_HZ - h);
        eprintln!(
            "M_F {mf}, {per}/period: {} events (reference {})",
            got.len(),
            want.len()
        );
        assert_eq!(got.len(), want.len(), "{got:?}\n{want:?}");
        let mut worst = 0.0f64;
        for (g, w) in got.iter().zip(&want) {
            assert_eq!(g.1, w.1, "{got:?}\n{want:?}");
            worst = worst.max((g.0 - w.0).abs());
        }
        eprintln!(
            "  worst event time error {worst:.3e} s = {:.3e} steps = {:.1} h^2 / s",
            worst / h,
            worst / (h * h)
        );
        // Reason: the located event sits on the trapezoidal (second-order) state, so its time
        // errs by O(h^2): observed 19-45 h^2 / s (16x smaller at 4x the steps), so 400 h^2 / s.
        assert!(worst < 400.0 * h * h, "{worst:e} vs step {h:e}");
    }
}
