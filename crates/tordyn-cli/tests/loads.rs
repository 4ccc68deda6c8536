//! The load kinds of the model file (`harmonic`, `chirp`, `table`, `step`) as `tordyn simulate`
//! applies them, checked against independent descriptions of the same torque and against the
//! linearity of the train: a linear three-disk train (viscous damper, no friction, ideal drive,
//! every run from rest) responds to a sum of loads with the sum of the responses, and the same
//! torque written as a harmonic, as a chirp from 50 Hz to 50 Hz or as a sampled table gives the
//! same response.

mod common;

use common::{scratch, stderr, tordyn};
use std::path::Path;

/// Step length simulate chooses for a 50 Hz load (256 steps per period), s.
const DT_S: f64 = 1.0 / 12800.0;

/// A linear train: no friction torque at any current, so nothing sticks and the trapezoidal
/// rule is a linear map from the load history to the response.
const TRAIN: &str = r#"
[[material]]
name = "steel"
shear_modulus_pa = 80.0e9
density_kg_m3 = 7850.0
[[station]]
name = "a"
[[station]]
name = "b"
[[station]]
name = "c"
[[rigid_body]]
name = "disk-a"
station = "a"
inertia_kg_m2 = 0.02
[[rigid_body]]
name = "disk-b"
station = "b"
inertia_kg_m2 = 0.004
[[rigid_body]]
name = "disk-c"
station = "c"
inertia_kg_m2 = 0.01
[[shaft]]
name = "shaft"
from = "a"
to = "b"
length_m = 0.3
outer_diameter_m = 0.021
material = "steel"
retardation_time_s = 2.0e-5
[[coupling]]
name = "coupling"
from = "b"
to = "c"
stiffness_nm_per_rad = 1500.0
retardation_time_s = 2.0e-5
[[characteristic]]
name = "viscous"
current_a = [0.0, 2.0]
friction_torque_nm = [0.0, 0.0]
viscous_damping_nms_per_rad = [0.3, 2.6]
[[damper]]
name = "mr-1"
station = "b"
ring_inertia_kg_m2 = 0.003
characteristic = "viscous"
[[motor]]
name = "drive"
station = "a"
kind = "constant-torque"
torque_nm = 0.0
[[sensor]]
name = "coupling-torque"
kind = "torque"
element = "coupling"
[[sensor]]
name = "shaft-torque"
kind = "torque"
element = "shaft"
"#;

/// simulate needs a harmonic load (its frequency sets the step): amplitude 0 when the run is
/// about another load.
fn harmonic(amplitude_nm: f64) -> String {
    format!(
        "[[load]]\nname = \"exciter\"\nstation = \"c\"\nkind = \"harmonic\"\n\
         amplitude_nm = {amplitude_nm:?}\nfrequency_hz = 50.0\n"
    )
}

fn table(station: &str) -> String {
    format!("[[load]]\nname = \"sampled\"\nstation = \"{station}\"\nkind = \"table\"\nfile = \"sine.csv\"\n")
}

fn step(before_nm: f64, after_nm: f64, time_s: f64) -> String {
    format!(
        "[[load]]\nname = \"kick\"\nstation = \"a\"\nkind = \"step\"\ntorque_nm = {before_nm:?}\n\
         time_s = {time_s:?}\nafter_nm = {after_nm:?}\n"
    )
}

const CHIRP_AT_50_HZ: &str = "[[load]]\nname = \"run-up\"\nstation = \"c\"\nkind = \"chirp\"\n\
     amplitude_nm = 1.0\nf0_hz = 50.0\nf1_hz = 50.0\nduration_s = 0.1\n";

/// `simulate --from-rest` of the train with `loads` for 0.1 s at 0 A: the two torque sensors
/// at every step, N m.
fn run(dir: &Path, name: &str, loads: &str) -> Vec<[f64; 2]> {
    let model = dir.join(format!("{name}.toml"));
    std::fs::write(&model, format!("{TRAIN}{loads}")).unwrap();
    let out_dir = dir.join(name);
    let out = tordyn(&[
        "simulate",
        model.to_str().unwrap(),
        "--from-rest",
        "--current",
        "0",
        "--duration",
        "0.1",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{name}: {}", stderr(&out));
    let mut reader = csv::Reader::from_path(out_dir.join("simulate.csv")).unwrap();
    let header = reader.headers().unwrap().clone();
    assert_eq!(
        &header.iter().take(4).collect::<Vec<_>>(),
        &["current_a", "time_s", "coupling-torque", "shaft-torque"]
    );
    let rows: Vec<[f64; 2]> = reader
        .records()
        .map(|r| {
            let r = r.unwrap();
            [r[2].parse().unwrap(), r[3].parse().unwrap()]
        })
        .collect();
    // One row per step from t = 0 (the step is simulate's choice for a 50 Hz load).
    assert_eq!(rows.len(), 1281, "{name}: steps of {DT_S} s over 0.1 s");
    rows
}

fn peak(a: &[[f64; 2]]) -> f64 {
    a.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()))
}

/// Largest difference of two histories relative to the peak of the first.
fn relative_difference(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    let d = a
        .iter()
        .flatten()
        .zip(b.iter().flatten())
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    d / peak(a)
}

#[test]
fn loads_superpose_and_each_kind_applies_its_own_torque() {
    let dir = scratch("loads-superpose");
    // The 50 Hz sine sampled every 5 us: linear interpolation errs by at most
    // A (2 pi f dx)^2 / 8 = 3.1e-7 A between the points.
    let mut sine = String::from("time_s,torque_nm\n");
    for k in 0..=20000 {
        let t = k as f64 * 0.1 / 20000.0;
        sine += &format!(
            "{t:?},{:?}\n",
            (2.0 * std::f64::consts::PI * 50.0 * t).sin()
        );
    }
    std::fs::write(dir.join("sine.csv"), sine).unwrap();

    let harmonic_run = run(&dir, "harmonic", &harmonic(1.0));
    assert!(peak(&harmonic_run) > 1.0, "the load excites the train");

    // The same torque as a chirp from 50 Hz to 50 Hz: equal to rounding (the phase is
    // 2 pi (f0 t) instead of 2 pi f t; 1.1e-15 of the peak observed).
    let chirp_run = run(&dir, "chirp", &format!("{}{CHIRP_AT_50_HZ}", harmonic(0.0)));
    let e = relative_difference(&harmonic_run, &chirp_run);
    assert!(e < 1e-13, "chirp at 50 Hz against the harmonic: {e:.2e}");

    // As a table: the interpolation error, 3.1e-7 of the amplitude, is all that differs
    // (2.0e-7 of the peak observed; the train's gain at the error's frequencies is below its
    // gain at 50 Hz, so 1e-6 bounds it with margin).
    let table_run = run(&dir, "table-c", &format!("{}{}", harmonic(0.0), table("c")));
    let e = relative_difference(&harmonic_run, &table_run);
    assert!(e < 1e-6, "sampled table against the harmonic: {e:.2e}");
    assert!(
        e > 0.0,
        "the table is interpolated, not the harmonic itself"
    );

    // A step is its height (after - before: the ideal drive balances the level before it) at
    // its time: the response to a step of 0.3 N m at 0.05 s is 0.3 times the response to a
    // unit step at 0, shifted by 0.05 s (640 steps). Both steps lie halfway between two step
    // times, so both runs switch at the same step of their own clocks; to rounding.
    let unit_step = run(
        &dir,
        "unit-step",
        &format!("{}{}", harmonic(0.0), step(0.0, 1.0, DT_S / 2.0)),
    );
    let late_step = run(
        &dir,
        "late-step",
        &format!("{}{}", harmonic(0.0), step(0.2, 0.5, 0.05 + DT_S / 2.0)),
    );
    let shifted: Vec<[f64; 2]> = (0..late_step.len())
        .map(|n| {
            if n < 640 {
                [0.0; 2]
            } else {
                unit_step[n - 640].map(|v| 0.3 * v)
            }
        })
        .collect();
    // 1.3e-15 of the peak observed: rounding of the scaled responses.
    let e = relative_difference(&late_step, &shifted);
    assert!(e < 1e-13, "the step against the shifted unit step: {e:.2e}");
    assert!(
        peak(&late_step[..640]) == 0.0,
        "nothing moves before the step"
    );

    // Three loads at three stations together: the sum of the three runs (the table now at
    // b), to rounding (2.4e-15 of the peak observed).
    let table_b = run(&dir, "table-b", &format!("{}{}", harmonic(0.0), table("b")));
    let together = run(
        &dir,
        "together",
        &format!(
            "{}{}{}",
            harmonic(1.0),
            table("b"),
            step(0.2, 0.5, 0.05 + DT_S / 2.0)
        ),
    );
    let sum: Vec<[f64; 2]> = (0..together.len())
        .map(|n| std::array::from_fn(|s| harmonic_run[n][s] + table_b[n][s] + late_step[n][s]))
        .collect();
    let e = relative_difference(&together, &sum);
    assert!(
        e < 1e-13,
        "three loads against the sum of their runs: {e:.2e}"
    );
    // The table's station matters: at b it is not the response it gives at c.
    assert!(relative_difference(&table_run, &table_b) > 0.1);
}

#[test]
fn a_table_whose_times_do_not_increase_is_refused_with_its_file_named() {
    let dir = scratch("loads-bad-table");
    std::fs::write(dir.join("sine.csv"), "time_s,torque_nm\n0,0\n0,1\n").unwrap();
    let model = dir.join("bad.toml");
    std::fs::write(&model, format!("{TRAIN}{}{}", harmonic(1.0), table("c"))).unwrap();
    let out_dir = dir.join("out");
    let out = tordyn(&[
        "simulate",
        model.to_str().unwrap(),
        "--from-rest",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("sine.csv: times must increase strictly"),
        "{}",
        stderr(&out)
    );
    assert!(!out_dir.exists(), "no output for a refused model");
}
