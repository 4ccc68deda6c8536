//! Regression tests of the defect reproducers about input (issue 11: F01, F02, F04, F08, F10,
//! F11, F15): every absurd, non-finite or unbounded request is refused before any work with
//! exit 2, a message naming what is wrong and what is allowed (`file:line:column` where a file
//! is at fault), and nothing written. Each runs in well under a second: a refusal that took
//! long would mean the work started.

mod common;

use std::path::Path;

use common::{defect, scratch, stderr, tordyn, tree};

fn lab_rig() -> String {
    format!("{}/../../examples/lab-rig.toml", env!("CARGO_MANIFEST_DIR"))
}

/// Run, expect exit 2 with every `needles` in stderr and no file in `out` (if given).
fn refused(args: &[&str], needles: &[&str], out: Option<&Path>) {
    let o = tordyn(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: `{n}` not in: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
    // Messages print readable numbers, never the 309 digits of 1e308 in full.
    assert!(
        !err.contains("00000000000000000000"),
        "unreadable number: {err}"
    );
    if let Some(dir) = out {
        assert!(
            !dir.exists() || tree(dir).is_empty(),
            "{args:?} wrote {:?}",
            tree(dir)
        );
    }
}

#[test]
fn f01_unbounded_hybrid_pieces_are_refused_not_panicking() {
    let three = defect("F01", "three-disk.toml");
    let out = scratch("f01");
    let o = out.to_str().unwrap();
    for band in ["0:1e308", "0:1e15", "0:1e9"] {
        refused(
            &["optimize", &three, "--band", band],
            &["band", "100000"],
            None,
        );
    }
    refused(
        &["optimize", &lab_rig(), "--band", "0:1e308"],
        &["band"],
        None,
    );
    refused(
        &[
            "frf",
            &three,
            "--model",
            "hybrid",
            "--f",
            "0:1e308:1e303",
            "--d",
            "0:1:1",
            "--out",
            o,
        ],
        &["--f", "1e308 Hz"],
        Some(&out),
    );
    refused(
        &["simulate", &three, "--load-frequency", "1e300", "--out", o],
        &["--load-frequency", "1e300 Hz"],
        Some(&out),
    );
    // A density of 1e308 kg/m^3 made the wave speed 0 and the piece count overflow.
    refused(
        &["optimize", &defect("F01", "dense.toml")],
        &[
            "dense.toml:13:17",
            "density_kg_m3",
            "1 <= density_kg_m3 <= 100000",
        ],
        None,
    );
}

#[test]
fn f02_unbounded_meshes_are_refused_by_check() {
    refused(
        &["check", &defect("F02", "tiny-h.toml")],
        &["tiny-h.toml:6:24", "max_element_length_m = 1e-12 m"],
        None,
    );
    refused(
        &["modes", &defect("F02", "long-shaft.toml")],
        &["long-shaft.toml:40:12", "length_m = 1e12 m", "<= 10000 m"],
        None,
    );
}

#[test]
fn mesh_element_limit_names_the_count_and_the_mesh_table() {
    // 10 m of shaft at 1e-6 m per element: 1e7 elements, above the 2e6 limit.
    let text = std::fs::read_to_string(defect("F02", "long-shaft.toml"))
        .unwrap()
        .replace("length_m = 1e12", "length_m = 10.0")
        .replace("max_element_length_m = 0.05", "max_element_length_m = 1e-6");
    let dir = scratch("mesh-limit");
    let path = dir.join("m.toml");
    std::fs::write(&path, text).unwrap();
    refused(
        &["check", path.to_str().unwrap()],
        &["m.toml:", "1e7 elements", "above the limit of 2e6"],
        None,
    );
}

#[test]
fn f04_nan_and_negative_currents_are_refused_everywhere() {
    let out = scratch("f04");
    let o = out.to_str().unwrap();
    for current in ["nan", "-inf", "-1e-300", "inf"] {
        refused(
            &[
                "simulate",
                &lab_rig(),
                &format!("--current={current}"),
                "--duration",
                "0.05",
                "--drive",
                "ideal",
                "--out",
                o,
            ],
            &["--current"],
            Some(&out),
        );
    }
    refused(
        &[
            "sweep",
            &defect("F04", "three-disk.toml"),
            "--currents",
            "nan",
            "--f",
            "20:40:10",
            "--out",
            o,
        ],
        &["--currents", "NaN"],
        Some(&out),
    );
    refused(
        &[
            "study",
            &lab_rig(),
            "--study",
            &defect("F04", "nan-current.study.toml"),
            "--out",
            o,
        ],
        &["nan-current.study.toml:1:14", "currents_a contains NaN"],
        Some(&out),
    );
}

#[test]
fn f08_hangs_and_unbounded_work_are_refused_before_work() {
    let three = defect("F04", "three-disk.toml");
    let out = scratch("f08");
    let o = out.to_str().unwrap();
    refused(
        &["modes", &defect("F08", "k-1e308.toml")],
        &["k-1e308.toml:50:24", "stiffness_nm_per_rad = 1e308", "1e16"],
        None,
    );
    refused(
        &["optimize", &defect("F08", "soft-G.toml")],
        &["soft-G.toml:12:20", "shear_modulus_pa = 0.5 Pa", "1000 <="],
        None,
    );
    for (f, d) in [("0:1e6:1", "0:1e6:1"), ("0:1:1e-6", "0:1:1e-6")] {
        refused(
            &["frf", &three, "--f", f, "--d", d, "--out", o],
            &["1000001 points"],
            Some(&out),
        );
    }
    // Each axis within its limit, the surface beyond the output limit.
    refused(
        &[
            "frf",
            &three,
            "--f",
            "0:1e4:0.1",
            "--d",
            "0:100:0.1",
            "--out",
            o,
        ],
        &["(frequency, d) points", "above the limit of 1e7"],
        Some(&out),
    );
    refused(
        &[
            "simulate",
            &three,
            "--load-frequency",
            "1e6",
            "--current",
            "0",
            "--out",
            o,
        ],
        &["--load-frequency"],
        Some(&out),
    );
    // (A sweep from 1e-9 Hz is no longer refused: its work is counted in steps, a few hundred
    // per point there; files::f07 checks it against the FRF.)
    // Within every single limit, but 4 currents x 1.5e4 points of up to ~1e6 steps each.
    refused(
        &[
            "sweep",
            &three,
            "--currents",
            "0,0,0,0",
            "--f",
            "0.2:3000:0.2",
            "--out",
            o,
        ],
        &["time steps of the whole sweep", "above the limit of 2e10"],
        Some(&out),
    );
}

#[test]
fn f10_absurd_magnitudes_are_refused_by_check_with_the_range() {
    refused(
        &["check", &defect("F10", "inertia-1e308.toml")],
        &[
            "inertia-1e308.toml:25:17",
            "1.79769e308 kg m^2",
            "1e-12 <= inertia_kg_m2 <= 1e8",
        ],
        None,
    );
    refused(
        &["modes", &defect("F10", "lab-diameter-5e-324.toml")],
        &[
            "lab-diameter-5e-324.toml:169:20",
            "outer_diameter_m = 4.94066e-324 m",
        ],
        None,
    );
    refused(
        &["modes", &defect("F10", "lab-length-1e-308.toml")],
        &["lab-length-1e-308.toml:123:12", "length_m = 1e-308 m"],
        None,
    );
    let three = defect("F04", "three-disk.toml");
    let out = scratch("f10");
    let o = out.to_str().unwrap();
    refused(
        &["frf", &lab_rig(), "--curves", "nan", "--out", o],
        &["--curves"],
        Some(&out),
    );
    refused(
        &[
            "frf",
            &lab_rig(),
            "--vary",
            "MR-damper-1",
            "--others",
            "nan",
            "--out",
            o,
        ],
        &["--others"],
        Some(&out),
    );
    refused(
        &[
            "sweep",
            &three,
            "--currents",
            "0",
            "--f",
            "20:30:10",
            "--amplitude",
            "nan",
            "--out",
            o,
        ],
        &["--amplitude"],
        Some(&out),
    );
    refused(
        &["optimize", &three, "--band", "0:1e-300"],
        &["too narrow"],
        None,
    );
    refused(
        &["frf", &three, "--curves=-1", "--f", "0:150:10", "--out", o],
        &["damper coefficient must lie in 0 to 1e9"],
        Some(&out),
    );
    let step = scratch("f10-study").join("s.toml");
    std::fs::write(&step, "frequency_step_hz = 1e-9\n").unwrap();
    refused(
        &[
            "study",
            &lab_rig(),
            "--study",
            step.to_str().unwrap(),
            "--out",
            o,
        ],
        &["s.toml:1:21", "frequency_step_hz = 1e-9 Hz"],
        Some(&out),
    );
}

#[test]
fn f11_invalid_utf8_names_line_and_column() {
    refused(
        &["check", &defect("F11", "latin1-comment.toml")],
        &["latin1-comment.toml:6:6", "not valid UTF-8"],
        None,
    );
}

#[test]
fn f15_messages_state_the_real_limits_and_a_located_characteristic_error() {
    let out = scratch("f15");
    let o = out.to_str().unwrap();
    // The file extrapolates to max_current_a = 1.5 A: that is the limit the message states.
    refused(
        &["simulate", &lab_rig(), "--current", "1.6", "--out", o],
        &["1.6 A", "admits (0 to 1.5 A)"],
        Some(&out),
    );
    refused(
        &["simulate", &lab_rig(), "--current", "1e308", "--out", o],
        &["1e308 A"],
        Some(&out),
    );
    refused(
        &["frf", &lab_rig(), "--f", "1e300:1e301:1e299", "--out", o],
        &["1e301 Hz"],
        Some(&out),
    );
    refused(
        &["simulate", &lab_rig(), "--duration", "1e-300", "--out", o],
        &["--duration 1e-300 s"],
        Some(&out),
    );
    refused(
        &["optimize", &defect("F15", "char-not-from-zero.toml")],
        &[
            "char-not-from-zero.toml:55:13",
            "starts at 1e-30 A, not at 0 A",
        ],
        None,
    );
}

#[test]
fn f15_frf_curves_have_unique_columns_and_decimal_frequencies() {
    let out = scratch("f15-frf");
    let o = tordyn(&[
        "frf",
        &lab_rig(),
        "--d",
        "0:1.3:0.1",
        "--f",
        "0:2:0.1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(out.join("frf_curves.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let mut unique = header.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(unique.len(), header.len(), "duplicate columns: {header:?}");
    let f: Vec<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(
        f[3], "0.3",
        "grid point printed as written, not 0.30000000000000004"
    );
    assert!(f.iter().all(|x| x.len() <= 4), "{f:?}");
}

#[test]
fn a_missing_table_load_is_found_by_check_with_the_model_location() {
    let dir = scratch("table-load");
    let text = std::fs::read_to_string(defect("F04", "three-disk.toml")).unwrap()
        + "\n[[load]]\nname = \"recorded\"\nstation = \"a\"\nkind = \"table\"\nfile = \"missing.csv\"\n";
    let path = dir.join("m.toml");
    std::fs::write(&path, &text).unwrap();
    let line = text
        .lines()
        .position(|l| l.contains("missing.csv"))
        .unwrap()
        + 1;
    refused(
        &["check", path.to_str().unwrap()],
        &[
            &format!("m.toml:{line}:8"),
            "load `recorded`",
            "missing.csv",
        ],
        None,
    );
}

#[test]
fn check_json_carries_machine_figures_and_warnings() {
    let o = tordyn(&["check", &lab_rig(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let m = &v["motors"][0]["machine"];
    // Independent of the code path: the synchronous speed of a 2-pole-pair machine on 50 Hz.
    assert_eq!(m["synchronous_speed_rpm"].as_f64(), Some(1500.0));
    // The T-circuit's breakdown torque exceeds its starting torque and the nominal torque.
    let (tb, ts) = (
        m["breakdown_torque_nm"].as_f64().unwrap(),
        m["starting_torque_nm"].as_f64().unwrap(),
    );
    let tn = m["nominal"]["torque_nm"].as_f64().unwrap();
    assert!(tb > ts && ts > tn && tn > 0.0, "{m}");
    assert!(m.get("starting_stator_current_rms_a").is_some());
    assert_eq!(
        v["warnings"].as_array().unwrap().len(),
        0,
        "{}",
        v["warnings"]
    );
    // The three-disk model drives 1 N m into a free train with no mean load: a warning.
    let o = tordyn(&["check", &defect("F04", "three-disk.toml"), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let w = v["warnings"].as_array().unwrap();
    assert!(
        w.iter()
            .any(|w| w.as_str().unwrap().contains("do not balance")),
        "{w:?}"
    );
}
