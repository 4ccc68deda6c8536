//! One vocabulary across commands (issue 11, item 6): model names with one meaning, mode
//! numbers that agree between commands, keys that carry their true units, JSON without files.

mod common;

use common::{defect, stderr, tordyn};

fn lab_rig() -> String {
    format!("{}/../../examples/lab-rig.toml", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn hybrid_means_the_untruncated_model_and_modal_the_truncated_one_everywhere() {
    // The time domain has no untruncated hybrid form: `hybrid` is not offered there.
    let o = tordyn(&[
        "simulate",
        &lab_rig(),
        "--model",
        "hybrid",
        "--out",
        "unused",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("modal"), "{}", stderr(&o));
    // sweep --json needs no output directory and names the model it integrated.
    let o = tordyn(&[
        "sweep",
        &defect("F04", "three-disk.toml"),
        "--currents",
        "0",
        "--f",
        "20:30:10",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["structural_model"], "modal");
    // The same steady state by FEM and by the modal model agree (two independent structures):
    // the modal model keeps every mode below 1.5 x 150 Hz, the FEM mesh converges at O(h^2).
    let o_fem = tordyn(&[
        "sweep",
        &defect("F04", "three-disk.toml"),
        "--currents",
        "0",
        "--f",
        "20:30:10",
        "--json",
        "--model",
        "fem",
    ]);
    assert!(o_fem.status.success(), "{}", stderr(&o_fem));
    let w: serde_json::Value = serde_json::from_slice(&o_fem.stdout).unwrap();
    assert_eq!(w["structural_model"], "fem");
    let a = v["curves"][0]["amplitude_nm"][0].as_f64().unwrap();
    let b = w["curves"][0]["amplitude_nm"][0].as_f64().unwrap();
    // reason: observed 3.3e-8 at 20 Hz (far below the first mode the mesh and the truncation
    // hardly matter); 1e-6 leaves 30x for platform differences in the integration
    assert!(((a - b) / b).abs() < 1e-6, "modal {a} vs fem {b}");
}

#[test]
fn modes_are_numbered_alike_in_modes_compare_and_tune() {
    let dir = common::scratch("vocabulary-modes");
    let o = tordyn(&[
        "modes",
        &lab_rig(),
        "--count",
        "3",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(dir.join("modes.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(rows[0][0], "mode");
    // The rigid-body mode is named as such; 54.4 Hz, the paper's first mode, is mode 1.
    assert_eq!((rows[1][0], rows[1][2]), ("rigid-1", "true"));
    assert_eq!(rows[2][0], "1");
    let f1: f64 = rows[2][1].parse().unwrap();
    assert!((f1 - 54.4).abs() < 0.05, "{f1}");
    let shapes = std::fs::read_to_string(dir.join("mode_shapes.csv")).unwrap();
    assert!(shapes.lines().next().unwrap().contains("mode_1_rad"));
    let o = tordyn(&["modes", &lab_rig(), "--count", "3", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["modes"][0]["elastic_index"].is_null());
    assert_eq!(v["modes"][1]["elastic_index"], 1);
    // damping_ratio: null for the rigid mode, a number for the elastic ones (one rule).
    assert!(v["modes"][0]["damping_ratio"].is_null());
    assert!(v["modes"][1]["damping_ratio"].as_f64().unwrap() > 0.0);
    let o = tordyn(&["compare", &lab_rig(), "--count", "3", "--json"]);
    let c: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(c["modes"][1]["mode"], "1", "{}", c["modes"]);
    // tune names the 54.4 Hz target mode 1 as well.
    let o = tordyn(&["tune", &lab_rig(), "--target", "54.4,112.7"]);
    let text = String::from_utf8_lossy(&o.stdout);
    let line = text
        .lines()
        .find(|l| l.trim_start().starts_with("1 "))
        .unwrap();
    assert!(line.contains("54.4000"), "{line}");
}

/// The page's text without the figures and markup (what a reader reads).
fn page_text(html: &str) -> String {
    let mut text = String::new();
    let mut rest = html.find("<body>").map_or(html, |k| &html[k..]);
    // Drop the inline SVGs: their labels are the model's own names, checked elsewhere.
    while let Some(k) = rest.find("<svg") {
        text += &rest[..k];
        rest = rest[k..].find("</svg>").map_or("", |e| &rest[k + e + 6..]);
    }
    text += rest;
    let mut plain = String::new();
    let mut in_tag = false;
    for c in text.chars() {
        match c {
            '<' => in_tag = true,
            '>' => {
                in_tag = false;
                plain.push(' ');
            }
            _ if !in_tag => plain.push(c),
            _ => {}
        }
    }
    plain.split_whitespace().collect::<Vec<_>>().join(" ")
}

#[test]
fn the_study_of_a_three_disk_model_speaks_about_that_model() {
    let model = format!(
        "{}/../../examples/three-disk.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let dir = common::scratch("vocabulary-three-disk");
    let out = dir.join("study");
    let o = tordyn(&["study", &model, "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    let text = page_text(&html);
    // Nothing of the lab rig: its damper, its brake, its sensors, its story.
    for leak in [
        "LORD",
        "RD-2087",
        "brake",
        "torque-meter",
        "lab-rig",
        " rig ",
        " rig.",
        "with the motors",
        "ideal drive motor in the loop",
        "the resonance cut",
        "150.5",
        "Operating point",
    ] {
        let hit = text
            .find(leak)
            .map(|k| &text[k.saturating_sub(80)..(k + 80).min(text.len())]);
        assert!(hit.is_none(), "`{leak}` in the three-disk report: {hit:?}");
    }
    // Its own names instead.
    for own in [
        "mr-1",
        "middle-disk",
        "small-mr",
        "exciter-end",
        "coupling-torque",
    ] {
        assert!(text.contains(own), "{own} missing");
    }
    // The defaults follow the model: the 2 A range, a band above the 217.9 Hz mode.
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("study.json")).unwrap()).unwrap();
    let settings = &v["study"]["settings"];
    assert_eq!(
        settings["currents_a"],
        serde_json::json!([0.0, 0.5, 1.0, 1.5, 2.0])
    );
    let top = settings["band_hz"][1].as_f64().unwrap();
    let mode_2 = v["study"]["band"]["modes"][1]["free_hz"].as_f64().unwrap();
    assert!((217.0..219.0).contains(&mode_2), "{mode_2}");
    assert!(
        top >= 4.0 / 3.0 * mode_2 && top < 4.0 / 3.0 * mode_2 + 0.5,
        "{top}"
    );
    // No claim the numbers do not carry: the reductions are below the stated threshold.
    let reduction = v["results"]["optimum"]["reduction"].as_f64().unwrap();
    assert!(reduction < v["results"]["cut_factor"].as_f64().unwrap());
    assert!(text.contains("no cut") && !text.contains("(cut)"), "{text}");
    assert!(text.contains("report calls a reduction a cut from a factor 1.25 on"));
    // Steps the model has no use for are named with the reason, not run.
    assert!(text.contains("direct-on-line start-up: left out, the model has no asynchronous motor"));
    assert!(!out.join("startup").exists());
    // Provenance on the first screen: version, command line, the model's SHA-256, the date.
    use sha2::Digest;
    let hash: String = sha2::Sha256::digest(std::fs::read(&model).unwrap())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    let first_screen = &text[..text.find("Key numbers").unwrap()];
    let version = format!("tordyn {}", env!("CARGO_PKG_VERSION"));
    for needle in [
        version.as_str(),
        hash.as_str(),
        "tordyn study ",
        "date (UTC)",
        "band_hz",
    ] {
        assert!(
            first_screen.contains(needle),
            "{needle} not on the first screen"
        );
    }
    // The key numbers of study.json are on the page as printed.
    let d0 = v["results"]["optimum"]["optimal_damping_nms_per_rad"]
        .as_f64()
        .unwrap();
    assert!(text.contains(&format!("{d0:.3}")), "d0 {d0:.3}");
    // Every figure links the JSON of its directory.
    for json in [
        "damper/damper.json",
        "frf/frf.json",
        "sweep/sweep.json",
        "optimize/optimum.json",
    ] {
        assert!(
            html.contains(&format!("href=\"{json}\"")),
            "{json} not linked"
        );
        assert!(out.join(json).is_file(), "{json} not written");
    }
}

#[test]
fn init_writes_the_tutorial_model_and_the_tutorial_commands_run_on_it() {
    let dir = common::scratch("vocabulary-init");
    let model = dir.join("my-train.toml");
    let m = model.to_str().unwrap();
    let o = tordyn(&["init", m]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The written model is the example the tutorial quotes.
    let example = format!(
        "{}/../../examples/three-disk.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    assert_eq!(
        std::fs::read_to_string(&model).unwrap(),
        std::fs::read_to_string(example).unwrap()
    );
    // Never over a user's file.
    let again = tordyn(&["init", m]);
    assert_eq!(again.status.code(), Some(2));
    assert!(stderr(&again).contains("exists"), "{}", stderr(&again));
    // docs/tutorial.md's commands, in its order (the study is checked in its own test).
    let out = |sub: &str| dir.join(sub).display().to_string();
    for args in [
        vec!["check", m],
        vec!["modes", m, "--count", "4"],
        vec!["modes", m, "--rings", "locked", "--count", "4"],
        vec!["optimize", m, "--out", &out("optimize")],
        vec![
            "sweep",
            m,
            "--currents",
            "0,1,2",
            "--f",
            "40:100:1",
            "--out",
            &out("sweep"),
        ],
        vec![
            "simulate",
            m,
            "--current",
            "0,1",
            "--load-frequency",
            "66",
            "--duration",
            "0.3",
            "--out",
            &out("sim"),
        ],
    ] {
        let o = tordyn(&args);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    }
    // The tutorial's numbers are what the commands print.
    let o = tordyn(&["optimize", m, "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // The band the tutorial quotes is the model's default.
    assert_eq!(v["band_hz"], serde_json::json!([0.5, 291.0]));
    assert_eq!(
        format!("{:.4}", v["optimal_damping_nms_per_rad"].as_f64().unwrap()),
        "1.1486"
    );
    assert_eq!(format!("{:.2}", v["reduction"].as_f64().unwrap()), "1.12");
    let tutorial = std::fs::read_to_string(format!(
        "{}/../../docs/tutorial.md",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    assert!(tutorial.contains("d0 = 1.1486 N m s/rad") && tutorial.contains("reduction 1.12x"));
}
