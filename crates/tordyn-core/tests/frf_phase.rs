//! Complex frequency response (magnitude AND phase) against the closed form of a primary
//! inertia on a spring with a viscous damper ring, through the three FRF paths and the time
//! domain; and the harmonic start is the periodic solution (no transient).
//!
//! |H| alone cannot see a conjugated ring impedance (only the sign of the phase changes) or a
//! phase error of the start; these tests compare complex values.

mod common;

use common::model;
use num_complex::Complex64;
use std::f64::consts::PI;
use tordyn_core::frequency_response::{evaluator, Path};
use tordyn_core::integration::fem::FemStructure;
use tordyn_core::integration::{simulate, Excitation, SimOptions, Start};
use tordyn_core::model::Model;
use tordyn_core::signal::excitation::TimeFunction;

/// Primary inertia `J` on a spring `k` to ground, a ring `J_r` on it through viscous d
/// (`[[characteristic]]` only for the file; runs and FRFs take d directly).
const J: f64 = 0.05;
const K: f64 = 2.0e4;
const JR: f64 = 0.0125;

fn two_dof() -> Model {
    model(&format!(
        "[[station]]\nname = \"ground\"\nfixed = true\n[[station]]\nname = \"primary\"\n\
         [[coupling]]\nname = \"spring\"\nfrom = \"ground\"\nto = \"primary\"\nstiffness_nm_per_rad = {K:e}\n\
         [[rigid_body]]\nname = \"J\"\nstation = \"primary\"\ninertia_kg_m2 = {J:e}\n\
         [[characteristic]]\nname = \"viscous\"\ncurrent_a = [0.0, 1.0]\nfriction_torque_nm = [0.0, 0.0]\nviscous_damping_nms_per_rad = [0.0, 10.0]\n\
         [[damper]]\nname = \"ring\"\nstation = \"primary\"\nring_inertia_kg_m2 = {JR:e}\ncharacteristic = \"viscous\"\n\
         [[sensor]]\nname = \"angle\"\nkind = \"angle\"\nstation = \"primary\"\n"
    ))
}

/// Closed form: the 2 x 2 system `[[K - w^2 J + i w d, -i w d], [-i w d, -w^2 J_r + i w d]]
/// [Theta; Theta_r] = [1; 0]` solved by Cramer's rule, rad per N m.
fn closed_form(w: f64, d: f64) -> Complex64 {
    let iwd = Complex64::new(0.0, w * d);
    let a = Complex64::new(K - w * w * J, 0.0) + iwd;
    let b = Complex64::new(-w * w * JR, 0.0) + iwd;
    b / (a * b - iwd * iwd)
}

fn natural_rad_s() -> f64 {
    (K / J).sqrt()
}

/// The damping values: well below, at and well above Den Hartog's optimum for mu = 0.25.
fn dampings() -> [f64; 3] {
    let mu = JR / J;
    let d_opt = 2.0 * JR * natural_rad_s() / (2.0 * (1.0 + mu) * (2.0 + mu)).sqrt();
    [0.1 * d_opt, d_opt, 10.0 * d_opt]
}

#[test]
fn complex_frf_of_every_path_matches_the_two_dof_closed_form() {
    let m = two_dof();
    let input = m.station("primary").unwrap();
    let sensor = m.sensor("angle").unwrap().kind;
    let wn = natural_rad_s();
    let fmax = 3.0 * wn / (2.0 * PI);
    for path in [Path::Fem, Path::Exact, Path::Modal] {
        let r = evaluator(&m, path, fmax).unwrap();
        let mut worst = 0.0f64;
        let mut phases = Vec::new();
        for d in dampings() {
            // Off round fractions of w_n: at w = w_n exactly the modal path's undamped free-ring
            // mode divides by w_n^2 - w^2 ~ rounding (error ~ 1e-16 w_n / |w - w_n|, 8 % there).
            for i in 1..=60 {
                let w = wn * (0.05 * i as f64 - 0.0173);
                let h = r.response(input, &sensor, &[d], w).unwrap();
                let exact = closed_form(w, d);
                worst = worst.max((h - exact).norm() / exact.norm());
                phases.push(exact.arg());
            }
        }
        eprintln!(
            "{}: worst complex relative error {worst:.2e}",
            path.as_str()
        );
        // Reason: no shaft, so every path is exact up to rounding of a 2 x 2 (or 1-mode) solve;
        // observed <= 1e-14 (modal, 0.017 w_n from its mode), so 1e-13.
        assert!(worst < 1e-13, "{path:?}: {worst:e}");
        // The check covers phase: the grid spans lag angles from ~0 to ~-pi.
        assert!(phases.iter().any(|&p| p < -3.0) && phases.iter().any(|&p| p > -0.1));
    }
}

fn run(d: f64, f_hz: f64, phase_rad: f64, start: Start, periods: usize, per: usize) -> Vec<f64> {
    let m = two_dof();
    let s = FemStructure::new(&m, &m.mesh);
    let load = vec![Excitation {
        station: m.station("primary").unwrap(),
        torque: TimeFunction::Harmonic {
            mean_nm: 0.0,
            amplitude_nm: 1.0,
            frequency_hz: f_hz,
            phase_rad,
        },
    }];
    let options = SimOptions {
        steady: None,
        dt_s: 1.0 / (f_hz * per as f64),
        duration_s: periods as f64 / f_hz,
        record_every: 1,
        start,
        friction_nm: vec![0.0],
        viscous_nms_per_rad: vec![d],
        coupling: Default::default(),
    };
    simulate(&m, &s, &load, &[], &options).unwrap().sensors[0]
        .1
        .clone()
}

/// The trapezoidal rule's steady state under `e^{i w t}` sampled at steps h is exactly the
/// continuous one at the warped frequency `(2 / h) tan(w h / 2)` (insert `x_n = X e^{i w t_n}`
/// into `(x_{n+1} - x_n) / h = A (x_{n+1} + x_n) / 2 + ...`).
fn warp(w: f64, f: f64, per: usize) -> f64 {
    let h = 1.0 / (f * per as f64);
    2.0 / h * (w * h / 2.0).tan()
}

/// `sin(w t + phi) = Re(-i e^{i phi} e^{i w t})`: the steady angle `Re(H (-i e^{i phi}) e^{i w t})`.
fn steady_angle(h: Complex64, phase_rad: f64, w: f64, t: f64) -> f64 {
    (h * Complex64::new(0.0, -1.0) * Complex64::from_polar(1.0, phase_rad + w * t)).re
}

/// The harmonic start is the stepper's own periodic solution, the closed form at the warped
/// frequency (`integration::start`): exact up to the rounding of the 2 x 2 solve and of 800
/// steps (observed <= 3e-14 of |H|), so 1e-12. (The continuous steady state is `(w h)^2 / 12`
/// = 5e-6 away in frequency, 1.7-3.2e-5 of |H| near the resonance: a start there fails this.)
const STEADY_TOLERANCE: f64 = 1e-12;

#[test]
fn harmonic_start_is_the_periodic_solution_of_the_closed_form() {
    let wn = natural_rad_s();
    let per = 800;
    for d in dampings() {
        for (ratio, phase) in [(0.7, 0.0), (0.9, 1.1), (1.3, -2.0)] {
            let f = ratio * wn / (2.0 * PI);
            let w = 2.0 * PI * f;
            let h = closed_form(warp(w, f, per), d);
            let x = run(d, f, phase, Start::Harmonic { frequency_hz: f }, 1, per);
            let scale = h.norm();
            let err = x
                .iter()
                .enumerate()
                .map(|(k, &v)| (v - steady_angle(h, phase, w, k as f64 / (f * per as f64))).abs())
                .fold(0.0, f64::max)
                / scale;
            eprintln!("d {d:.3}, f/fn {ratio}, phase {phase}: first period off the warped closed form by {err:.2e} of |H|");
            // Reason: see STEADY_TOLERANCE; a start off the steady state leaves a transient of
            // the order of the error, decaying with zeta <= 0.3 over the first period: O(1).
            assert!(err < STEADY_TOLERANCE, "d {d}, f/fn {ratio}: {err:e}");
        }
    }
}

#[test]
fn steady_state_from_rest_has_the_closed_form_phase_by_dft() {
    let wn = natural_rad_s();
    let per = 800;
    let d = dampings()[1];
    for ratio in [0.8, 1.0, 1.25] {
        let f = ratio * wn / (2.0 * PI);
        let w = 2.0 * PI * f;
        // zeta >= 0.1 at the optimum: 120 periods shed the transient to e^{-2 pi 0.1 110} ~ 1e-30.
        let (periods, tail) = (120, 10);
        let x = run(d, f, 0.0, Start::Rest, periods, per);
        let last = &x[x.len() - 1 - tail * per..x.len() - 1];
        // The tail starts at an integer period (t = 110 T): the DFT bin `tail`,
        // (2 / n) sum x e^{-i w t}, is c for x = Re(c e^{i w t}); the closed form's c is H (-i).
        // Summed directly with each twiddle from its own sin_cos: independent of the library's
        // one-bin DFT (signal::spectrum), and no FFT crate compiled into this test for one bin.
        let n = last.len();
        let c = last
            .iter()
            .enumerate()
            .map(|(j, &v)| {
                v * Complex64::from_polar(1.0, -2.0 * PI * (tail * j % n) as f64 / n as f64)
            })
            .sum::<Complex64>()
            * (2.0 / n as f64);
        let exact = closed_form(warp(w, f, per), d) * Complex64::new(0.0, -1.0);
        let err = (c - exact).norm() / exact.norm();
        eprintln!(
            "f/fn {ratio}: DFT {c:.6e} vs closed form {exact:.6e}: {err:.2e} (phase {:.4} vs {:.4} rad)",
            c.arg(),
            exact.arg()
        );
        // Reason: against the warped frequency the trapezoidal steady state is exact up to
        // rounding (the transient left is e^-69) (observed <= 9e-14), so 1e-12.
        assert!(err < 1e-12, "f/fn {ratio}: {err:e}");
    }
}
