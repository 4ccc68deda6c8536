//! `tordyn optimize MODEL --per-frequency`: the files it writes, their agreement with the
//! library's map (control/schedule.rs), and the physics at the passive first resonance.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use tordyn_core::control::schedule::{optimum_map, MapProblem};
use tordyn_core::frequency_response::{evaluator, Path as FrfPath};

fn tordyn(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tordyn"))
        .args(args)
        .output()
        .expect("run tordyn")
}

fn lab_rig_path() -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/lab-rig.toml").to_string()
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn per_frequency_files_equal_the_library_map_and_lock_the_rings_at_the_passive_peak() {
    let dir = scratch("optimize-per-frequency");
    let out = tordyn(&[
        "optimize",
        &lab_rig_path(),
        "--per-frequency",
        "--f",
        "40:70:0.25",
        "--out",
        dir.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let printed: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let file = std::fs::read_to_string(dir.join("optimize_per_frequency.json")).unwrap();
    assert_eq!(
        printed,
        serde_json::from_str::<serde_json::Value>(&file).unwrap()
    );
    let svg = std::fs::read_to_string(dir.join("optimize_per_frequency.svg")).unwrap();
    for label in [
        "Optimal coil current i0 [A]",
        "Excitation frequency [Hz]",
        "at 0 A (passive)",
    ] {
        assert!(svg.contains(label), "the figure lacks `{label}`");
    }
    let csv = std::fs::read_to_string(dir.join("optimize_per_frequency.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "frequency_hz,d_opt_nms_per_rad,current_a,bound,current_extrapolated,\
         response_opt_nm_per_nm,response_0a_nm_per_nm,response_imax_nm_per_nm"
    );
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    assert_eq!(rows.len(), 121);

    // The library's map on the same problem: the CLI's numbers are its numbers, bit for bit
    // (shortest round-trip decimals in both files).
    let text = std::fs::read_to_string(lab_rig_path()).unwrap();
    let rig = tordyn_core::parse_model(&text, "lab-rig.toml").unwrap();
    let frf = evaluator(&rig, FrfPath::Exact, 70.0).unwrap();
    let grid: Vec<f64> = rows.iter().map(|r| r[0].parse().unwrap()).collect();
    let problem = MapProblem {
        input: rig.station("brake").unwrap(),
        sensor: (
            "torque-meter-I".into(),
            rig.sensor("torque-meter-I").unwrap().kind,
        ),
        frequency_hz: grid,
        per_damper: false,
    };
    let map = optimum_map(&rig, frf.as_ref(), &problem).unwrap();
    let points = printed["points"].as_array().unwrap();
    for ((row, q), p) in rows.iter().zip(&map.points).zip(points) {
        let v = |k: usize| row[k].parse::<f64>().unwrap();
        assert_eq!(v(1), q.d_opt_nms_per_rad[0]);
        assert_eq!(v(2), q.current_a[0]);
        assert_eq!(
            [v(5), v(6), v(7)],
            [
                q.response_opt,
                q.response_zero_current,
                q.response_max_current
            ]
        );
        assert_eq!(p["current_a"].as_f64().unwrap(), q.current_a[0]);
        assert_eq!(
            p["response_opt_nm_per_nm"].as_f64().unwrap(),
            q.response_opt
        );
    }

    // Physics: at the grid point of the largest 0 A response (the passive first resonance,
    // 54.4 Hz with free rings) the excitation lies above the mode's invariant point, so the
    // map locks the rings as far as the admissible current allows: i0 = i_max = 1.5 A,
    // inside [0, 1.5 A], flagged as clipped. The library test finds a 5.52x reduction at the
    // exact peak (tests/control_schedule.rs); on this 0.25 Hz grid the peak is missed by at
    // most 0.125 Hz, where the passive peak (half-power width ~2 zeta f ~ 1 Hz) is lower by
    // a few per cent at most: more than 5x.
    let peak = rows
        .iter()
        .max_by(|a, b| {
            a[6].parse::<f64>()
                .unwrap()
                .total_cmp(&b[6].parse().unwrap())
        })
        .unwrap();
    let f: f64 = peak[0].parse().unwrap();
    let current: f64 = peak[2].parse().unwrap();
    let reduction = peak[6].parse::<f64>().unwrap() / peak[5].parse::<f64>().unwrap();
    eprintln!("0 A peak on the grid at {f} Hz: i0 = {current} A, reduction {reduction:.3}x");
    assert!((53.5..55.5).contains(&f), "{f}");
    assert!(
        (0.0..=1.5).contains(&current) && current == 1.5,
        "{current}"
    );
    assert_eq!(peak[3], "above-range");
    assert!(reduction > 5.0, "{reduction}");
}

#[test]
fn per_frequency_refuses_two_sensors_and_a_grid_without_the_flag() {
    let rig = lab_rig_path();
    let two = tordyn(&[
        "optimize",
        &rig,
        "--per-frequency",
        "--sensor",
        "torque-meter-I,torque-meter-II",
    ]);
    assert_eq!(two.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&two.stderr).contains("one sensor"));
    let grid_alone = tordyn(&["optimize", &rig, "--f", "40:70:1"]);
    assert_eq!(grid_alone.status.code(), Some(2));
    let band_too = tordyn(&["optimize", &rig, "--per-frequency", "--band", "0:100"]);
    assert_eq!(band_too.status.code(), Some(2));
}

#[test]
fn per_damper_map_writes_one_column_set_per_damper() {
    let dir = scratch("optimize-per-frequency-per-damper");
    let out = tordyn(&[
        "optimize",
        &lab_rig_path(),
        "--per-frequency",
        "--per-damper",
        "--f",
        "70:90:2",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("optimize_per_frequency.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    for d in ["MR-damper-1", "MR-damper-2"] {
        assert!(header.contains(&format!("current_a_{d}")), "{header}");
    }
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("optimize_per_frequency.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(json["points"][0]["current_a"].as_array().unwrap().len(), 2);
}
