//! Output in the CLI's own words (issue 33 item 3): the text output and the JSON files of
//! every command (init, tune, study, check, modes, frf, optimize, damper, simulate, sweep,
//! campbell, compare, export, control, serve, simulate --controller, log, and bench, whose
//! JSON numbers are data) are searched for Rust debug spellings, which must not reach a user: a scalar in
//! brackets (`i0 = [0.8196501896942633] A`), a CamelCase enum name (`(LockStep)`,
//! `FieldOriented`), `Some(..)`, and 14 or more digits after a decimal point in prose (float
//! noise such as `x=0.30000000000000004`; JSON numbers are data and keep every digit).

mod common;

use common::{scratch, stderr, tordyn};
use std::path::Path;

fn example(name: &str) -> String {
    format!("{}/../../examples/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// The debug spellings in `text`, each with the line it was found in.
fn debug_spellings(text: &str, prose: bool) -> Vec<String> {
    let mut found = Vec::new();
    for line in text.lines() {
        let words: Vec<&str> = line
            .split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
            .filter(|w| !w.is_empty())
            .collect();
        // CamelCase: an upper-case letter, lower-case ones, then another upper-case letter.
        let camel = words.iter().find(|w| {
            let b = w.as_bytes();
            b[0].is_ascii_uppercase()
                && b.len() > 3
                && b[1].is_ascii_lowercase()
                && b[2..].iter().any(u8::is_ascii_uppercase)
                && b.iter().all(u8::is_ascii_alphabetic)
        });
        if let Some(w) = camel {
            found.push(format!("CamelCase `{w}` in: {line}"));
        }
        if line.contains("Some(") || line.contains("None)") {
            found.push(format!("Option debug in: {line}"));
        }
        if prose {
            // `[` number `]`: a one-element Vec printed with {:?}.
            let b = line.as_bytes();
            for (k, _) in line.match_indices('[') {
                let rest = &line[k + 1..];
                if let Some(end) = rest.find(']') {
                    let inner = &rest[..end];
                    if !inner.is_empty() && inner.parse::<f64>().is_ok() {
                        found.push(format!("bracketed scalar `[{inner}]` in: {line}"));
                    }
                }
            }
            let mut run = 0;
            let mut after_point = false;
            for &c in b {
                if c == b'.' {
                    after_point = true;
                    run = 0;
                } else if c.is_ascii_digit() && after_point {
                    run += 1;
                    if run == 14 {
                        found.push(format!("float noise in: {line}"));
                    }
                } else {
                    after_point = false;
                    run = 0;
                }
            }
        }
    }
    found
}

/// Every string value (and key) of a JSON document, one per line.
fn json_strings(v: &serde_json::Value, out: &mut String) {
    match v {
        serde_json::Value::String(s) => {
            out.push_str(s);
            out.push('\n');
        }
        serde_json::Value::Array(a) => a.iter().for_each(|x| json_strings(x, out)),
        serde_json::Value::Object(o) => {
            for (k, x) in o {
                out.push_str(k);
                out.push('\n');
                json_strings(x, out);
            }
        }
        _ => {}
    }
}

/// Every file under `dir` whose name ends in `.ext`.
fn files_with(dir: &Path, ext: &str, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() {
            files_with(&p, ext, out);
        } else if p.extension().is_some_and(|x| x == ext) {
            out.push(p);
        }
    }
}

const CONTROL: &str = r#"
[loop]
sampling_hz = 1000.0
sensors = ["torque-meter-I", "torque-meter-II"]

[[strategy]]
name = "clipped-optimal"
kind = "clipped-optimal"

[[strategy]]
name = "held"
kind = "constant"
current_a = 0.8

[[scenario]]
name = "resonant"
kind = "resonant"
duration_s = 0.1
drive = "ideal"
"#;

#[test]
fn no_command_speaks_in_rust_debug_spellings() {
    let dir = scratch("spellings");
    let rig = example("lab-rig.toml");
    let pump = example("pump-train.toml");
    let control = dir.join("c.control.toml");
    std::fs::write(&control, CONTROL).unwrap();
    let c = control.to_str().unwrap();
    let out = |name: &str| dir.join(name).display().to_string();
    let study = dir.join("study.toml");
    std::fs::write(
        &study,
        "band_hz = [50.0, 80.0]\nfrequency_step_hz = 10.0\ncurrents_a = [0.0, 1.0]\n",
    )
    .unwrap();
    let three = example("three-disk.toml");
    let runs: Vec<Vec<String>> = vec![
        vec!["init".into(), out("init.toml")],
        vec![
            "tune".into(),
            rig.clone(),
            "--target".into(),
            "54.0,112.0".into(),
        ],
        vec![
            "study".into(),
            three,
            "--study".into(),
            study.display().to_string(),
            "--out".into(),
            out("study"),
        ],
        vec!["check".into(), rig.clone()],
        vec!["check".into(), pump.clone()],
        vec!["modes".into(), rig.clone()],
        vec!["frf".into(), rig.clone(), "--out".into(), out("frf")],
        vec![
            "frf".into(),
            rig.clone(),
            "--model".into(),
            "modal".into(),
            "--out".into(),
            out("frf-modal"),
        ],
        vec![
            "optimize".into(),
            rig.clone(),
            "--out".into(),
            out("optimize"),
        ],
        vec!["damper".into(), rig.clone(), "--out".into(), out("damper")],
        vec![
            "simulate".into(),
            rig.clone(),
            "--duration".into(),
            "0.05".into(),
            "--out".into(),
            out("simulate"),
        ],
        vec![
            "simulate".into(),
            rig.clone(),
            "--start-up".into(),
            "--current".into(),
            "0.5".into(),
            "--duration".into(),
            "0.2".into(),
            "--out".into(),
            out("startup"),
        ],
        vec![
            "sweep".into(),
            rig.clone(),
            "--f".into(),
            "50:56:2".into(),
            "--currents".into(),
            "0,1".into(),
            "--out".into(),
            out("sweep"),
        ],
        vec![
            "campbell".into(),
            rig.clone(),
            "--speed".into(),
            "100:3000".into(),
            "--out".into(),
            out("campbell"),
        ],
        vec!["compare".into(), rig.clone()],
        vec![
            "export".into(),
            rig.clone(),
            "--state-space".into(),
            "--out".into(),
            out("ss.json"),
        ],
        vec![
            "control".into(),
            rig.clone(),
            "--control".into(),
            c.into(),
            "--out".into(),
            out("control"),
        ],
    ];
    // serve, simulate --controller and log: a short lock-step run against a server, its log
    // read back.
    let log = dir.join("rig.log.csv");
    let log_s = log.display().to_string();
    let (mut server, addr, first) = common::spawn_serve(&[
        &rig,
        "--control",
        c,
        "--listen",
        "127.0.0.1:0",
        "--log",
        &log_s,
    ]);
    let url = format!("tcp://{addr}");
    let remote: Vec<Vec<String>> = vec![
        vec![
            "simulate".into(),
            rig.clone(),
            "--duration".into(),
            "0.05".into(),
            "--controller".into(),
            url,
            "--control".into(),
            c.into(),
            "--out".into(),
            out("remote"),
        ],
        vec![
            "bench".into(),
            "modes".into(),
            rig.clone(),
            "--repeat".into(),
            "1".into(),
        ],
    ];
    let mut found = debug_spellings(&first, true);
    for args in &remote {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = tordyn(&a);
        assert!(o.status.success(), "{}: {}", args[0], stderr(&o));
        let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), stderr(&o));
        for f in debug_spellings(&text, args[0] != "bench") {
            found.push(format!("tordyn {}: {f}", args[0]));
        }
    }
    server.kill().unwrap();
    let _ = server.wait();
    let o = tordyn(&["log", log.to_str().unwrap(), "--out", &out("log")]);
    assert!(o.status.success(), "log: {}", stderr(&o));
    let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), stderr(&o));
    for f in debug_spellings(&text, true) {
        found.push(format!("tordyn log: {f}"));
    }
    for args in &runs {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = tordyn(&a);
        assert!(o.status.success(), "{}: {}", args[0], stderr(&o));
        let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), stderr(&o));
        for f in debug_spellings(&text, true) {
            found.push(format!("tordyn {}: {f}", args[0]));
        }
    }
    let mut files = Vec::new();
    files_with(&dir, "json", &mut files);
    assert!(files.len() >= 8, "{files:?}");
    for f in files {
        let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&f).unwrap()).unwrap();
        let mut strings = String::new();
        json_strings(&v, &mut strings);
        for s in debug_spellings(&strings, true) {
            found.push(format!("{}: {s}", f.display()));
        }
    }
    // Figures: no markdown backticks in titles, labels or legends (an SVG has no markdown).
    let mut svgs = Vec::new();
    files_with(&dir, "svg", &mut svgs);
    assert!(svgs.len() >= 8, "{svgs:?}");
    for f in svgs {
        let text = std::fs::read_to_string(&f).unwrap();
        if let Some(line) = text.lines().find(|l| l.contains('`')) {
            found.push(format!("{}: a backtick in: {line}", f.display()));
        }
    }
    assert!(found.is_empty(), "{}", found.join("\n"));
}

#[test]
fn the_finder_finds_what_it_should() {
    let bad = "i0 = [0.8196501896942633] A (LockStep) x=0.30000000000000004 Some(3)";
    let f = debug_spellings(bad, true);
    assert_eq!(f.len(), 5, "{f:?}");
    let good = "i0 = 0.8197 A (lock-step), MR-damper-1, RD-2087-01, torque-meter-I [N m], x=0.3";
    assert!(debug_spellings(good, true).is_empty());
}
