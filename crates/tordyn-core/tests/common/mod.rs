//! Closed forms and model builders shared by the validation tests.
#![allow(dead_code)]

pub mod normal;

use std::f64::consts::PI;

use tordyn_core::modal::{analyze_modes, ModeOptions};
use tordyn_core::model::{MassFormulation, MeshSettings};
use tordyn_core::{parse_model, Model};

pub const G_PA: f64 = 80e9;
pub const RHO_KG_M3: f64 = 7850.0;

/// Wave speed of solid steel, m/s.
pub fn steel_wave_speed() -> f64 {
    (G_PA / RHO_KG_M3).sqrt()
}

/// One uniform solid steel shaft of `length_m` and diameter `d_m` between stations a and b,
/// with optional end disks (kg m^2) and an optional fixed end at a.
pub fn uniform_shaft(length_m: f64, d_m: f64, disk_a: f64, disk_b: f64, fixed_a: bool) -> String {
    let mut s = format!(
        "[[material]]\nname = \"steel\"\nshear_modulus_pa = {G_PA:e}\ndensity_kg_m3 = {RHO_KG_M3}\n\
         [[station]]\nname = \"a\"\nfixed = {fixed_a}\n[[station]]\nname = \"b\"\n\
         [[shaft]]\nname = \"s\"\nfrom = \"a\"\nto = \"b\"\nlength_m = {length_m}\nouter_diameter_m = {d_m}\nmaterial = \"steel\"\n"
    );
    for (st, j) in [("a", disk_a), ("b", disk_b)] {
        if j > 0.0 {
            s += &format!(
                "[[rigid_body]]\nname = \"disk-{st}\"\nstation = \"{st}\"\ninertia_kg_m2 = {j:e}\n"
            );
        }
    }
    s
}

/// Chain of rigid inertias joined by massless couplings (no shaft: the FEM model is exact).
pub fn inertia_chain(inertias: &[f64], stiffnesses: &[f64]) -> String {
    let mut s = String::new();
    for (i, j) in inertias.iter().enumerate() {
        s += &format!("[[station]]\nname = \"s{i}\"\n[[rigid_body]]\nname = \"j{i}\"\nstation = \"s{i}\"\ninertia_kg_m2 = {j:e}\n");
    }
    for (i, k) in stiffnesses.iter().enumerate() {
        s += &format!("[[coupling]]\nname = \"k{i}\"\nfrom = \"s{i}\"\nto = \"s{}\"\nstiffness_nm_per_rad = {k:e}\n", i + 1);
    }
    s
}

pub fn model(text: &str) -> Model {
    parse_model(text, "test.toml").unwrap_or_else(|e| panic!("{e}\n{text}"))
}

/// Natural frequencies in Hz (rigid modes included) with a given number of elements per
/// segment and mass formulation.
pub fn frequencies_hz(
    model: &Model,
    elements: usize,
    mass: MassFormulation,
    count: usize,
) -> Vec<f64> {
    let mesh = MeshSettings {
        max_element_length_m: f64::INFINITY,
        elements_per_segment: elements,
        mass,
    };
    let opts = ModeOptions {
        count,
        mesh: Some(mesh),
        damped: false,
        ..ModeOptions::default()
    };
    analyze_modes(model, &opts)
        .unwrap()
        .modes
        .iter()
        .map(|m| m.frequency_hz)
        .collect()
}

/// Leading discretization error of linear elements for a mode of wavenumber k on mesh h:
/// `(k h)^2 / 24` relative (physics-notes §2; consistent +, lumped -).
pub fn fem_error_bound(frequency_hz: f64, wave_speed: f64, h_m: f64) -> f64 {
    let kh = 2.0 * PI * frequency_hz / wave_speed * h_m;
    kh * kh / 24.0
}

/// Roots of `f` on (a, b) by sign changes on a fine scan plus bisection.
pub fn roots(f: impl Fn(f64) -> f64, a: f64, b: f64, scan: usize) -> Vec<f64> {
    let mut out = Vec::new();
    let step = (b - a) / scan as f64;
    let mut x0 = a;
    let mut f0 = f(x0);
    for i in 1..=scan {
        let x1 = a + step * i as f64;
        let f1 = f(x1);
        if f0 * f1 < 0.0 {
            let (mut lo, mut hi) = (x0, x1);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if f(lo) * f(mid) <= 0.0 {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            out.push(0.5 * (lo + hi));
        }
        x0 = x1;
        f0 = f1;
    }
    out
}

/// The shipped example `examples/lab-rig.toml`.
pub fn lab_rig() -> Model {
    lab_rig_edited(|text| text)
}

/// The shipped example with its text changed by `edit` first (a key replaced, a section added).
pub fn lab_rig_edited(edit: impl FnOnce(String) -> String) -> Model {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/lab-rig.toml");
    let text = edit(std::fs::read_to_string(path).unwrap());
    parse_model(&text, "lab-rig.toml").unwrap()
}

/// The worst residual, N m, of damper `k`'s ring equation `J_r dw/dt = -T` as the trapezoidal
/// rule takes it on a step, `J_r (w1 - w0) / h = -(T0 + T1) / 2`, over the recorded steps `i ->
/// i + 1` that `take(i)` accepts, with the ring speed from its station's speed record
/// `station_speed` less the recorded slip; and the number of steps checked. Steps split by an
/// event are never taken: their end points miss the equation. `step_s`: the run's step, every
/// step recorded (the difference of two time stamps would add their rounding, ulp(t) / h).
pub fn ring_equation_residual(
    h: &tordyn_core::integration::TimeHistory,
    station_speed: &[f64],
    k: usize,
    ring_inertia_kg_m2: f64,
    step_s: f64,
    mut take: impl FnMut(usize) -> bool,
) -> (f64, usize) {
    let ring: Vec<f64> = station_speed
        .iter()
        .zip(&h.slip_rad_s[k])
        .map(|(v, s)| v - s)
        .collect();
    let torque = &h.damper_torque_nm[k];
    let (mut worst, mut checked) = (0.0f64, 0);
    for i in 0..ring.len() - 1 {
        let (t0, t1) = (h.time_s[i], h.time_s[i + 1]);
        if h.events.iter().any(|e| e.time_s > t0 && e.time_s <= t1) || !take(i) {
            continue;
        }
        let lhs = ring_inertia_kg_m2 * (ring[i + 1] - ring[i]) / step_s;
        let rhs = -0.5 * (torque[i] + torque[i + 1]);
        worst = worst.max((lhs - rhs).abs());
        checked += 1;
    }
    (worst, checked)
}
