//! The CLI's options change what is computed the way they say: each `optimize` variant
//! (`--per-damper`, `--input`, `--sensor`) equals the library's optimizer on the same problem,
//! and the reported worst cases and reduction are the library's worst case at the reported d.

use std::process::Command;
use tordyn_core::control::open_loop::{optimize, worst_case, OptimumProblem};
use tordyn_core::frequency_response::{evaluator, Path};
use tordyn_core::Model;

fn lab_rig_path() -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/lab-rig.toml").to_string()
}

fn lab_rig() -> Model {
    let text = std::fs::read_to_string(lab_rig_path()).unwrap();
    tordyn_core::parse_model(&text, "lab-rig.toml").unwrap()
}

fn json(args: &[&str]) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_tordyn"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn numbers(v: &serde_json::Value) -> Vec<f64> {
    match v.as_array() {
        Some(a) => a.iter().map(|x| x.as_f64().unwrap()).collect(),
        None => vec![v.as_f64().unwrap()],
    }
}

#[test]
fn optimize_variants_equal_the_library_optimizer_and_its_worst_case() {
    let rig = lab_rig();
    let frf = evaluator(&rig, Path::Exact, 150.5).unwrap();
    // 0 A of the RD-2087-01 characteristic: d = 0.2 N m s/rad per damper (the passive setting).
    let passive_d = [0.2, 0.2];
    let mut common_worst = None;
    for (extra, input, sensor, per_damper) in [
        (vec![], "brake", "torque-meter-I", false),
        (vec!["--per-damper"], "brake", "torque-meter-I", true),
        (
            vec!["--input", "motor", "--sensor", "torque-meter-II"],
            "motor",
            "torque-meter-II",
            false,
        ),
    ] {
        let model = lab_rig_path();
        let mut args = vec!["optimize", model.as_str(), "--json"];
        args.extend_from_slice(&extra);
        let v = json(&args);
        assert_eq!(v["input"], input);
        // The CLI's problem (commands/optimize.rs): the model's default band, 0.5:150.5 Hz
        // (as optimum.json says), and the library's defaults for the model (scan step band /
        // 1500, the modes on the scan grid, the search range of d from the rings' transition
        // and the characteristic, as optimum.json's search_range_nms_per_rad says).
        assert_eq!(v["band_hz"], serde_json::json!([0.5, 150.5]));
        let modes = tordyn_core::modal::band::band_of_interest(&rig).unwrap();
        let problem = OptimumProblem::for_model(
            &rig,
            &modes,
            rig.station(input).unwrap(),
            vec![(sensor.into(), rig.sensor(sensor).unwrap().kind)],
            (0.5, 150.5),
            per_damper,
        );
        assert_eq!(problem.scan_step_hz, (150.5 - 0.5) / 1500.0);
        assert_eq!(
            v["search_range_nms_per_rad"],
            serde_json::json!([problem.d_range.0, problem.d_range.1])
        );
        let lib = optimize(frf.as_ref(), &problem).unwrap();
        let d = numbers(&v["optimal_damping_nms_per_rad"]);
        let d_full: Vec<f64> = if d.len() == 1 {
            vec![d[0]; 2]
        } else {
            d.clone()
        };
        let at_d = worst_case(frf.as_ref(), &problem, &d_full).unwrap().max_frf;
        let passive = worst_case(frf.as_ref(), &problem, &passive_d)
            .unwrap()
            .max_frf;
        let min_max = v["min_max_frf"].as_f64().unwrap();
        let reduction = v["reduction"].as_f64().unwrap();
        eprintln!(
            "{extra:?}: CLI d {d:?}, library {:?}; min max {min_max} vs worst case at d {at_d}; reduction {reduction} vs {}",
            lib.optimal_damping_nms_per_rad,
            passive / at_d
        );
        // Reason: the CLI runs the same deterministic library call (JSON float_roundtrip keeps
        // every bit): agreement to rounding, so 1e-12.
        for (a, b) in d_full.iter().zip(&lib.optimal_damping_nms_per_rad) {
            assert!((a - b).abs() <= 1e-12 * b, "{a} vs {b}");
        }
        assert!(
            (min_max - at_d).abs() <= 1e-12 * at_d,
            "{min_max} vs {at_d}"
        );
        assert!(
            (v["passive_max_frf"].as_f64().unwrap() - passive).abs() <= 1e-12 * passive,
            "passive"
        );
        assert!((reduction - passive / at_d).abs() <= 1e-12 * reduction);
        if per_damper {
            // Two free coefficients contain the common one: the optimum can only be lower
            // (up to the optimizer's relative tolerance).
            let common: f64 = common_worst.unwrap();
            assert!(min_max <= common * (1.0 + 1e-6), "{min_max} vs {common}");
            assert_eq!(d.len(), 2);
        } else if input == "brake" {
            common_worst = Some(min_max);
        }
    }
}

/// `check`'s total inertia against the rigid-body mode of the assembled mass matrix: the mode
/// of all-ones shape has modal inertia `1^T M 1`, the train's inertia (rings locked: with them).
#[test]
fn check_prints_the_inertia_of_the_rigid_body_mode() {
    use tordyn_core::assembly::RingState;
    use tordyn_core::modal::{analyze_modes, ModeOptions};
    let out = Command::new(env!("CARGO_BIN_EXE_tordyn"))
        .args(["check", &lab_rig_path()])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let line = text
        .lines()
        .find(|l| l.starts_with("total inertia: "))
        .unwrap_or_else(|| panic!("{text}"));
    let printed: Vec<f64> = line
        .split_whitespace()
        .filter_map(|w| w.parse().ok())
        .collect();
    assert_eq!(printed.len(), 2, "{line}");
    let rig = lab_rig();
    let rigid_inertia = |rings| {
        let opts = ModeOptions {
            count: 3,
            rings,
            damped: false,
            ..ModeOptions::default()
        };
        analyze_modes(&rig, &opts)
            .unwrap()
            .modes
            .iter()
            .filter(|m| m.rigid)
            .map(|m| m.modal_inertia_kg_m2)
            .fold(0.0, f64::max)
    };
    let (free, locked) = (
        rigid_inertia(RingState::Free),
        rigid_inertia(RingState::Locked),
    );
    eprintln!("{line}; rigid modes: {free:.7} (rings free), {locked:.7} (locked)");
    // Reason: printed with 5 decimals, so within 5e-6 kg m^2 of the exact sums.
    assert!(
        (printed[0] - free).abs() <= 5e-6,
        "{} vs {free}",
        printed[0]
    );
    assert!(
        (printed[1] - locked).abs() <= 5e-6,
        "{} vs {locked}",
        printed[1]
    );
}

/// `sweep --no-friction --drive ideal`: every steady-state point equals the library FRF (the
/// FEM path, the integrator's structure) at that current's viscous coefficient, for a torque
/// and a speed sensor. The lab rig's load has a mean torque; the ideal drive removes it, else
/// the free train would run away and no point would be periodic.
#[test]
fn no_friction_sweep_points_equal_the_frf() {
    use tordyn_core::integration::steady::damper_parameters;
    use tordyn_core::units::hz_to_rad_s;
    let model = lab_rig_path();
    let amplitude = 2.5;
    let v = json(&[
        "sweep",
        &model,
        "--currents",
        "0,1",
        "--f",
        "30:90:30",
        "--no-friction",
        "--model",
        "fem",
        "--drive",
        "ideal",
        "--amplitude",
        "2.5",
        "--json",
    ]);
    let rig = lab_rig();
    let input = rig.station(v["load_station"].as_str().unwrap()).unwrap();
    let frf = evaluator(&rig, Path::Fem, 150.0).unwrap();
    let mut worst = 0.0f64;
    for c in v["curves"].as_array().unwrap() {
        let sensor = c["sensor"].as_str().unwrap();
        let unit = if sensor == "motor-speed" {
            "rad_s"
        } else {
            "nm"
        };
        let i = c["current_a"].as_f64().unwrap();
        let d = damper_parameters(&rig, i).unwrap().1;
        let kind = rig.sensor(sensor).unwrap().kind;
        for (k, f) in numbers(&c["frequency_hz"]).into_iter().enumerate() {
            assert_eq!(c["periodic"][k], true, "{sensor} {i} A {f} Hz");
            let sim = c[format!("amplitude_{unit}")][k].as_f64().unwrap();
            let want = frf
                .response(input, &kind, &d, hz_to_rad_s(f))
                .unwrap()
                .norm()
                * amplitude;
            let rel = (sim - want) / want;
            eprintln!("{sensor} {i} A {f} Hz: sweep {sim:.6} vs FRF {want:.6} ({rel:.2e})");
            worst = worst.max(rel.abs());
        }
    }
    eprintln!("worst relative difference {worst:.2e}");
    // Reason: the sweep's stated tolerance, 2e-3: its steady state stops when the change still
    // to come is below half of it, and the step's warping is refined below the other half.
    assert!(worst < 2e-3, "{worst:e}");
}

/// The `frf` surface rows (d, f, |H|) of a run with `extra` options.
fn frf_surface(name: &str, extra: &[&str]) -> Vec<(f64, f64, f64)> {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    let model = lab_rig_path();
    let mut args = vec![
        "frf",
        model.as_str(),
        "--model",
        "fem",
        "--f",
        "40:60:5",
        "--d",
        "0.5:1.5:0.5",
        "--out",
        dir.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let out = Command::new(env!("CARGO_BIN_EXE_tordyn"))
        .args(&args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::read_to_string(dir.join("frf_surface.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            (v[0], v[1], v[2])
        })
        .collect()
}

/// `frf --vary`, `--others`, `--input` and `--sensor`: each surface point equals the library
/// FRF with the varied damper at the grid value and the other at `--others`, for the given
/// input and sensor; at the grid value equal to `--others` it is the all-equal surface.
#[test]
fn frf_vary_others_input_and_sensor_equal_the_library_frf() {
    use tordyn_core::units::hz_to_rad_s;
    let rig = lab_rig();
    let frf = evaluator(&rig, Path::Fem, 150.0).unwrap();
    let all = frf_surface("claims_frf_all", &[]);
    let varied = frf_surface(
        "claims_frf_vary",
        &["--vary", "MR-damper-2", "--others", "1.0"],
    );
    let moved = frf_surface(
        "claims_frf_input",
        &[
            "--input",
            "motor",
            "--sensor",
            "mid-train",
            "--vary",
            "MR-damper-1",
            "--others",
            "0.7",
        ],
    );
    assert_eq!(all.len(), 3 * 5);
    let mut worst = 0.0f64;
    for (rows, input, sensor, d_of) in [
        (
            &all,
            "brake",
            "torque-meter-I",
            (|d: f64| [d, d]) as fn(f64) -> [f64; 2],
        ),
        (&varied, "brake", "torque-meter-I", |d| [1.0, d]),
        (&moved, "motor", "mid-train", |d| [d, 0.7]),
    ] {
        let kind = rig.sensor(sensor).unwrap().kind;
        for &(d, f, h) in rows.iter() {
            let want = frf
                .response(rig.station(input).unwrap(), &kind, &d_of(d), hz_to_rad_s(f))
                .unwrap()
                .norm();
            worst = worst.max(((h - want) / want).abs());
        }
    }
    eprintln!("worst relative difference from the library FRF {worst:.2e}");
    // Reason: the CSV keeps 10 significant digits (5e-10 relative rounding), so 1e-9.
    assert!(worst < 1e-9, "{worst:e}");
    // The varied run at d = --others is the all-equal run (same points, same digits).
    let at = |rows: &[(f64, f64, f64)]| -> Vec<f64> {
        rows.iter().filter(|r| r.0 == 1.0).map(|r| r.2).collect()
    };
    assert_eq!(at(&varied), at(&all));
    // and differs elsewhere (the option has an effect).
    assert_ne!(varied[0].2, all[0].2);
}

/// `simulate --from-rest` and the default harmonic start reach the same periodic state: the
/// late-period amplitudes approach each other as the run gets longer (the start only changes
/// the transient), and they differ early on (the option has an effect).
#[test]
fn from_rest_late_periods_approach_the_harmonic_start() {
    let run = |duration: &str, from_rest: bool| -> Vec<f64> {
        let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("claims_rest_{duration}_{from_rest}"));
        let _ = std::fs::remove_dir_all(&dir);
        let model = lab_rig_path();
        let mut args = vec![
            "simulate",
            model.as_str(),
            "--current",
            "1",
            "--duration",
            duration,
            "--drive",
            "ideal",
            "--model",
            "fem",
            "--out",
            dir.to_str().unwrap(),
        ];
        if from_rest {
            args.push("--from-rest");
        }
        let out = Command::new(env!("CARGO_BIN_EXE_tordyn"))
            .args(&args)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("simulate.json")).unwrap())
                .unwrap();
        v["runs"][0]["amplitudes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| {
                a["amplitude_nm"]
                    .as_f64()
                    .or(a["amplitude_rad_s"].as_f64())
                    .unwrap()
            })
            .collect()
    };
    let gap = |duration: &str| {
        let (a, b) = (run(duration, false), run(duration, true));
        a.iter()
            .zip(&b)
            .map(|(x, y)| ((x - y) / x).abs())
            .fold(0.0, f64::max)
    };
    let (early, late) = (gap("0.15"), gap("0.6"));
    eprintln!(
        "relative gap of the last periods' amplitudes: {early:.2e} at 0.15 s, {late:.2e} at 0.6 s"
    );
    assert!(early > 1e-3, "the start must matter early: {early:e}");
    // Reason: only the transient differs and it decays (observed 1.1e-1 -> 2.4e-5 over
    // 0.45 s): 10x the observed late gap, which still fails if --from-rest changed the
    // periodic state itself.
    assert!(late < 2.5e-4, "{late:e}");
    assert!(late < early / 100.0, "{late:e} vs {early:e}");
}

/// `tune --inertia`: the tuner may change rigid-body inertias (without the flag it may not),
/// the written model has exactly the reported values, and its hybrid modes (the tuner's
/// default model, rings free) meet the targets.
#[test]
fn tune_inertia_changes_rigid_bodies_and_the_written_model_meets_the_targets() {
    use tordyn_core::modal::{analyze_modes, ModeOptions, StructuralModel};
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("claims_tune");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let targets = [52.0, 108.0];
    for inertia in [true, false] {
        let out_path = dir.join(format!("tuned-{inertia}.toml"));
        let model = lab_rig_path();
        let mut args = vec![
            "tune",
            model.as_str(),
            "--target",
            "52,108",
            "--json",
            "--write",
            out_path.to_str().unwrap(),
        ];
        if inertia {
            args.push("--inertia");
        }
        let v = json(&args);
        let changes = v["changes"].as_array().unwrap();
        let rigid: Vec<_> = changes
            .iter()
            .filter(|c| c["parameter"]["kind"] == "rigid-body-inertia")
            .collect();
        assert_eq!(!rigid.is_empty(), inertia, "{changes:?}");
        let tuned =
            tordyn_core::parse_model(&std::fs::read_to_string(&out_path).unwrap(), "tuned.toml")
                .unwrap();
        for c in &rigid {
            let body = tuned
                .rigid_bodies
                .iter()
                .find(|b| b.name == c["name"].as_str().unwrap())
                .unwrap();
            assert_eq!(body.inertia_kg_m2, c["after"].as_f64().unwrap());
        }
        let opts = ModeOptions {
            structure: StructuralModel::Hybrid,
            count: 3,
            damped: false,
            ..ModeOptions::default()
        };
        let modes = analyze_modes(&tuned, &opts).unwrap().modes;
        for (k, want) in targets.iter().enumerate() {
            let f = modes[k + 1].frequency_hz;
            eprintln!(
                "--inertia {inertia}: mode {} {f:.9} Hz vs target {want}",
                k + 1
            );
            // Reason: the tuner stops at 1e-7 relative (tests/tuning.rs); observed <= 2.4e-8
            // after writing and re-reading, so 1e-6.
            assert!(((f - want) / want).abs() < 1e-6, "{f} vs {want}");
        }
    }
}

/// `damper`'s tables against the closed forms: the characteristic is the piecewise-linear
/// interpolation of the file's table (extrapolated from the last segment beyond 1 A), and the
/// torque curve is Bingham's M_F(i) sign(w) + d(i) w at every point.
#[test]
fn damper_tables_follow_the_interpolated_characteristic_and_bingham() {
    // The lab rig's RD-2087-01 table (examples/lab-rig.toml).
    let (ci, mf, dv) = ([0.0, 0.5, 1.0], [0.02, 0.23, 0.40], [0.20, 0.25, 1.30]);
    let lerp = |y: [f64; 3], i: f64| {
        let k = if i <= 0.5 { 0 } else { 1 };
        y[k] + (y[k + 1] - y[k]) * (i - ci[k]) / (ci[k + 1] - ci[k])
    };
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("claims_damper");
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_tordyn"))
        .args(["damper", &lab_rig_path(), "--out", dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows = |file: &str| -> Vec<Vec<String>> {
        std::fs::read_to_string(dir.join(file))
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(str::to_string).collect())
            .collect()
    };
    let num = |s: &String| s.parse::<f64>().unwrap();
    // Reason: the CSV keeps 7 significant digits: 1e-6 relative covers its rounding.
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * b.abs().max(1e-2);
    let mut worst = 0.0f64;
    let characteristic = rows("damper_characteristic.csv");
    assert!(characteristic.len() > 10);
    for r in &characteristic {
        let i = num(&r[1]);
        let (m, d) = (lerp(mf, i), lerp(dv, i));
        worst = worst.max(
            ((num(&r[2]) - m) / m)
                .abs()
                .max(((num(&r[3]) - d) / d).abs()),
        );
        assert!(
            close(num(&r[2]), m) && close(num(&r[3]), d),
            "{r:?} vs ({m}, {d})"
        );
        assert_eq!(r[4] == "true", i > 1.0, "{r:?}");
    }
    let torque = rows("damper_torque.csv");
    assert!(torque.len() > 10);
    for r in &torque {
        let (i, w, t) = (num(&r[1]), num(&r[2]), num(&r[3]));
        let want = lerp(mf, i) * w.signum() * (w != 0.0) as u8 as f64 + lerp(dv, i) * w;
        assert!(close(t, want), "{r:?} vs {want}");
    }
    eprintln!(
        "characteristic: worst relative {worst:.2e}; {} torque points",
        torque.len()
    );
}

/// `check --json`'s machine figures against independent relations of the T-circuit: the
/// synchronous speed is 60 f / p; at the nominal point the input power is the stator copper
/// loss plus the air-gap power T w_sync (no iron losses in the model); the breakdown torque is
/// the maximum of the library's torque-slip curve found by a fine scan.
#[test]
fn check_machine_figures_obey_the_power_balance_and_the_torque_curve_maximum() {
    use tordyn_core::model::MotorKind;
    let v = json(&["check", &lab_rig_path(), "--json"]);
    let fig = &v["motors"][0]["machine"];
    let g = |k: &str| fig[k].as_f64().unwrap_or_else(|| panic!("{k}: {fig}"));
    let rig = lab_rig();
    let MotorKind::Asynchronous { machine, supply } = &rig.motors[0].kind else {
        panic!("the lab rig's drive is asynchronous")
    };
    let (u, f) = supply.steady();
    let p = machine.pole_pairs as f64;
    assert!((g("synchronous_speed_rpm") - 60.0 * f / p).abs() < 1e-9);
    let nominal = &fig["nominal"];
    let n = |k: &str| nominal[k].as_f64().unwrap();
    let w_sync = 2.0 * std::f64::consts::PI * f / p;
    let balance = 3.0 * n("stator_current_rms_a").powi(2) * machine.stator_resistance_ohm
        + n("torque_nm") * w_sync;
    let rel = (balance - n("input_power_w")) / n("input_power_w");
    // Scan the slip in (0, 1] finely, then refine around the best point.
    let torque = |s: f64| machine.circuit(s, u, f).torque_nm;
    let (mut best_s, mut best) = (0.0, f64::MIN);
    for k in 1..=100_000 {
        let s = k as f64 * 1e-5;
        if torque(s) > best {
            (best_s, best) = (s, torque(s));
        }
    }
    let (tb, sb) = (g("breakdown_torque_nm"), g("breakdown_slip"));
    eprintln!(
        "power balance off by {rel:.2e}; breakdown {tb} N m at {sb} vs scan {best} N m at {best_s}"
    );
    // Reason: an identity of the circuit, rounding only.
    assert!(rel.abs() < 1e-12, "{balance} vs {}", n("input_power_w"));
    // Reason: the curve is flat at its maximum, so a 1e-5 slip grid misses it by
    // O((1e-5 / s_b)^2) ~ 1e-9 relative (observed 1.7e-11); the breakdown can never lie
    // below the scan.
    assert!(
        tb >= best * (1.0 - 1e-12) && tb - best < 1e-9 * tb,
        "{tb} vs {best}"
    );
    assert!((sb - best_s).abs() <= 2e-5, "{sb} vs {best_s}");
    assert!((g("starting_torque_nm") - torque(1.0)).abs() < 1e-12 * torque(1.0));
}
