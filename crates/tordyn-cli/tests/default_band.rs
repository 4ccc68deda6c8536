//! One default band and one default structural model across commands: `frf --f`,
//! `optimize --band`, `optimize --per-frequency --f` and `sweep --f` left out all give the
//! band the study uses, built from the model's modes, on the lab rig and on the tutorial's
//! three-disk train; and every command's help says so.

mod common;

use common::tordyn;
use serde_json::Value;

fn example(name: &str) -> String {
    format!("{}/../../examples/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn json_of(args: &[&str]) -> Value {
    let o = tordyn(args);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

fn read_json(path: &std::path::Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// Elastic natural frequencies of the hybrid model, Hz, rings free or locked.
fn elastic_modes_hz(model: &str, rings: &str) -> Vec<f64> {
    let v = json_of(&[
        "modes", model, "--model", "hybrid", "--rings", rings, "--count", "6", "--json",
    ]);
    v["modes"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| m["rigid"] == false)
        .map(|m| m["frequency_hz"].as_f64().unwrap())
        .collect()
}

/// Each command's default band `[first, last]` and step (None: a band without a grid), and
/// its structural model.
fn defaults_of(
    model: &str,
    dir: &std::path::Path,
) -> Vec<(&'static str, [f64; 2], Option<f64>, String)> {
    let mut out = Vec::new();
    let frf_dir = dir.join("frf");
    let o = tordyn(&[
        "frf",
        model,
        "--d",
        "0:1:1",
        "--curves",
        "0.5",
        "--out",
        frf_dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let frf = read_json(&frf_dir.join("frf.json"));
    let f = numbers(&frf["frequency_hz"]);
    out.push((
        "frf --f",
        [f[0], f[f.len() - 1]],
        Some(f[1] - f[0]),
        frf["structural_model"].as_str().unwrap().to_string(),
    ));
    let opt = json_of(&["optimize", model, "--json"]);
    let band = numbers(&opt["band_hz"]);
    out.push((
        "optimize --band",
        [band[0], band[1]],
        None,
        opt["structural_model"].as_str().unwrap().to_string(),
    ));
    let map = json_of(&["optimize", model, "--per-frequency", "--json"]);
    let f: Vec<f64> = map["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["frequency_hz"].as_f64().unwrap())
        .collect();
    out.push((
        "optimize --per-frequency --f",
        [f[0], f[f.len() - 1]],
        Some(f[1] - f[0]),
        map["structural_model"].as_str().unwrap().to_string(),
    ));
    let sweep = json_of(&["sweep", model, "--currents", "0", "--json"]);
    let f = numbers(&sweep["curves"][0]["frequency_hz"]);
    out.push((
        "sweep --f",
        [f[0], f[f.len() - 1]],
        Some(f[1] - f[0]),
        sweep["structural_model"].as_str().unwrap().to_string(),
    ));
    out
}

/// The band every command must default to, from the modes alone (the rule of
/// docs/tutorial.md, "Frequency band"): the first run of modes that locking the rings moves
/// by 5 % or more, up to 4/3 of the highest, on the 0.5 Hz grid from 0.5 Hz.
fn band_from_modes(model: &str) -> (f64, [f64; 2]) {
    let free = elastic_modes_hz(model, "free");
    let locked = elastic_modes_hz(model, "locked");
    let mut top = None;
    for (f, l) in free.iter().zip(&locked) {
        let acted = (f - l) / f >= 0.05;
        if acted {
            top = Some(*f);
        } else if top.is_some() {
            break;
        }
    }
    let top = top.unwrap_or(free[0]);
    let end = 0.5 + 0.5 * ((4.0 / 3.0 * top - 0.5) / 0.5).ceil();
    (top, [0.5, end])
}

fn check_model(file: &str, expected_band: [f64; 2], mode_inside_hz: f64) {
    let model = example(file);
    let dir = common::scratch(&format!("default-band-{file}"));
    let (top_mode, band) = band_from_modes(&model);
    assert_eq!(band, expected_band, "{file}: the rule on the model's modes");
    for (what, got, step, structure) in defaults_of(&model, &dir) {
        // reason: the grids are rounded to one decimal, the band's ends are on the 0.5 Hz grid
        assert!(
            (got[0] - band[0]).abs() < 1e-9 && (got[1] - band[1]).abs() < 1e-9,
            "{file}: {what} defaults to {got:?}, the model's band is {band:?}"
        );
        assert!(
            got[0] < mode_inside_hz && mode_inside_hz < got[1] && top_mode < got[1],
            "{file}: {what} {got:?} leaves out the mode at {mode_inside_hz} Hz"
        );
        if let Some(step) = step {
            let want = if what == "frf --f" { 0.1 } else { 0.5 };
            // reason: differences of grid values rounded to one decimal
            assert!((step - want).abs() < 1e-9, "{file}: {what} step {step}");
        }
        // One structural model: the hybrid one, in its modal form where a command integrates.
        let want = if what == "sweep --f" {
            "modal"
        } else {
            "hybrid-exact"
        };
        assert_eq!(structure, want, "{file}: {what}");
    }
}

#[test]
fn every_command_defaults_to_the_lab_rigs_paper_band() {
    // The paper's band, which the study has always used on the lab rig; mode 2 at 112.7 Hz.
    check_model("lab-rig.toml", [0.5, 150.5], 112.67);
}

#[test]
fn every_command_defaults_to_a_band_over_the_three_disk_trains_second_mode() {
    // Mode 2 (217.9 Hz, the one the ring moves) is inside every default band.
    check_model("three-disk.toml", [0.5, 291.0], 217.9);
}

/// `sweep --currents` and `damper --currents` left out step over the dampers' range as the
/// study does: 0 to 1.5 A on the lab rig (its table ends at 1 A, extrapolation admitted to
/// 1.5 A), 0 to 2 A on the three-disk train.
#[test]
fn sweep_and_damper_default_to_the_studys_currents() {
    for (file, want) in [
        ("lab-rig.toml", vec![0.0, 0.5, 1.0, 1.5]),
        ("three-disk.toml", vec![0.0, 0.5, 1.0, 1.5, 2.0]),
    ] {
        let model = example(file);
        let sweep = json_of(&["sweep", &model, "--f", "50:51:1", "--json"]);
        let mut got: Vec<f64> = sweep["curves"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c["current_a"].as_f64().unwrap())
            .collect();
        got.dedup();
        assert_eq!(got, want, "{file}: sweep");
        let dir = common::scratch(&format!("default-currents-{file}"));
        let o = tordyn(&["damper", &model, "--out", dir.to_str().unwrap()]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let damper = read_json(&dir.join("damper.json"));
        let got: Vec<f64> = damper["characteristics"][0]["at_currents"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c["current_a"].as_f64().unwrap())
            .collect();
        assert_eq!(got, want, "{file}: damper");
    }
}

#[test]
fn help_states_the_model_derived_defaults_in_the_accepted_form() {
    for (command, options) in [
        ("frf", vec!["--f <A:B:STEP>"]),
        ("optimize", vec!["--band <A:B>", "--f <A:B:STEP>"]),
        ("sweep", vec!["--f <A:B:STEP>"]),
    ] {
        let o = tordyn(&[command, "--help"]);
        let help = String::from_utf8_lossy(&o.stdout).into_owned();
        for option in options {
            let at = help
                .find(option)
                .unwrap_or_else(|| panic!("`{command} --help` has no {option}"));
            let text: String = help[at..]
                .lines()
                .skip(1)
                .take_while(|l| !l.trim_start().starts_with("--"))
                .collect::<Vec<_>>()
                .join(" ");
            assert!(
                text.contains("[default: the model's band, from its modes")
                    && text.contains("docs/tutorial.md, \"Frequency band\""),
                "`{command} --help`, {option}: {text}"
            );
        }
        // The structural model's default is the hybrid model's form for the command.
        let want = if command == "sweep" {
            "[default: modal]"
        } else {
            "[default: hybrid]"
        };
        assert!(help.contains(want), "`{command} --help` lacks {want}");
    }
    for command in ["modes", "tune"] {
        let o = tordyn(&[command, "--help"]);
        assert!(String::from_utf8_lossy(&o.stdout).contains("[default: hybrid]"));
    }
    // The section the help points to exists.
    let tutorial = std::fs::read_to_string(format!(
        "{}/../../docs/tutorial.md",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    assert!(tutorial.contains("## Frequency band and structural model"));
}

/// A model without an elastic mode has no band to default to: each command says which option
/// gives one (exit 2), and runs with it.
#[test]
fn without_an_elastic_mode_the_commands_ask_for_the_band() {
    let dir = common::scratch("default-band-rigid");
    let model = dir.join("one-disk.toml");
    std::fs::write(
        &model,
        r#"
[[station]]
name = "a"
[[rigid_body]]
name = "A"
station = "a"
inertia_kg_m2 = 0.02
[[characteristic]]
name = "c"
current_a = [0.0, 1.0]
friction_torque_nm = [0.0, 1.0]
viscous_damping_nms_per_rad = [0.1, 1.0]
[[damper]]
name = "d"
station = "a"
ring_inertia_kg_m2 = 0.005
characteristic = "c"
[[sensor]]
name = "speed-a"
kind = "speed"
station = "a"
"#,
    )
    .unwrap();
    let m = model.to_str().unwrap();
    let out = dir.join("frf");
    for (args, option) in [
        (
            vec!["frf", m, "--out", out.to_str().unwrap()],
            "--f A:B:STEP",
        ),
        (vec!["optimize", m], "--band A:B"),
    ] {
        let o = tordyn(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains("no elastic mode") && e.contains(option), "{e}");
    }
    let o = tordyn(&[
        "frf",
        m,
        "--f",
        "1:10:1",
        "--d",
        "0:1:1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}
