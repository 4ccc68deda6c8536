//! Safe files, end to end through the binary: resume files (F06, F12), runs shorter than a
//! load period (F07), temporaries and the study's output directory (F09). The models are
//! copies of the defect reproducers' in `tests/defects/Fxx/`.

mod common;

use std::path::Path;
use std::process::Output;

use common::{defect, interrupt_when, scratch, stderr, stdout, tordyn, tree};

const BAND: &str = "20:50:0.5";
const CURRENTS: &str = "0,1";

/// A real resume file: a three-disk sweep interrupted after at least three points.
fn interrupted_sweep(model: &str, dir: &Path) -> Vec<u8> {
    let partial = dir.join("sweep.partial.jsonl");
    let lines = || std::fs::read(&partial).map_or(0, |b| b.iter().filter(|&&c| c == b'\n').count());
    let out = dir.to_str().unwrap();
    let status = interrupt_when(
        &[
            "sweep",
            model,
            "--currents",
            CURRENTS,
            "--f",
            BAND,
            "--out",
            out,
        ],
        || lines() >= 4,
    );
    assert_eq!(status.code(), Some(130), "SIGINT: exit 128 + 2");
    // The interrupt keeps the resume file and nothing else of the run.
    assert_eq!(tree(dir), vec!["sweep.partial.jsonl".to_string()]);
    std::fs::read(&partial).unwrap()
}

fn sweep(model: &str, dir: &Path, extra: &[&str]) -> Output {
    let mut a = vec!["sweep", model, "--currents", CURRENTS, "--f", BAND];
    a.extend_from_slice(extra);
    a.extend(["--out", dir.to_str().unwrap()]);
    tordyn(&a)
}

#[test]
fn f12_resumed_sweep_is_bit_identical_to_an_uninterrupted_one() {
    let model = defect("F12", "three-disk.toml");
    let (fresh, resumed) = (scratch("f12-fresh"), scratch("f12-resumed"));
    let run = sweep(&model, &fresh, &[]);
    assert!(run.status.success(), "{}", stderr(&run));
    let mut partial = interrupted_sweep(&model, &resumed);
    // Cut the last line as an interrupted write would (its newline and 20 more bytes): that
    // point is recomputed, the others are taken from the file.
    partial.truncate(partial.len() - 21);
    std::fs::write(resumed.join("sweep.partial.jsonl"), &partial).unwrap();
    let run = sweep(&model, &resumed, &[]);
    assert!(run.status.success(), "{}", stderr(&run));
    let kept = partial.iter().filter(|&&c| c == b'\n').count() - 1;
    assert!(
        stdout(&run).contains(&format!("({kept} resumed)")),
        "{kept} complete points in the file: {}",
        stdout(&run)
    );
    // Bit-identical: the floats go through the resume file exactly (shortest round-trip
    // written, read back with serde_json's float_roundtrip).
    for f in ["sweep.csv", "sweep.json", "sweep.svg"] {
        let (a, b) = (
            std::fs::read(fresh.join(f)).unwrap(),
            std::fs::read(resumed.join(f)).unwrap(),
        );
        assert!(
            a == b,
            "{f} of the resumed sweep differs from the fresh one"
        );
    }
    assert_eq!(
        tree(&resumed),
        vec!["sweep.csv", "sweep.json", "sweep.svg"],
        "the resume file is removed after the complete sweep"
    );
}

/// Replace line `n` (1-based) of `text`.
fn with_line(text: &[u8], n: usize, line: &[u8]) -> Vec<u8> {
    let mut lines: Vec<&[u8]> = text.split(|&c| c == b'\n').collect();
    lines[n - 1] = line;
    lines.join(&b'\n')
}

fn expect_refused(model: &str, dir: &Path, contents: &[u8], extra: &[&str], needles: &[&str]) {
    let path = dir.join("sweep.partial.jsonl");
    std::fs::write(&path, contents).unwrap();
    let run = sweep(model, dir, extra);
    let err = stderr(&run);
    assert_eq!(run.status.code(), Some(2), "{err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` missing from: {err}");
    }
    assert!(err.contains("delete the file"), "{err}");
    assert_eq!(
        std::fs::read(&path).unwrap(),
        contents,
        "the refused file is left alone"
    );
    assert_eq!(
        tree(dir),
        vec!["sweep.partial.jsonl".to_string()],
        "nothing written"
    );
}

#[test]
fn f06_resume_file_of_another_sweep_is_refused_and_kept() {
    let dir = scratch("f06-other");
    let model_path = dir.join("three-disk.toml");
    std::fs::copy(defect("F06", "three-disk.toml"), &model_path).unwrap();
    let model = model_path.to_str().unwrap().to_string();
    let partial = interrupted_sweep(&model, &dir.join("out"));
    let out = dir.join("out");
    // Another band and other currents (F06: a 20-80 Hz file resumed a 30-40 Hz sweep).
    let mut other = vec!["sweep", &model, "--currents", "0", "--f", "30:40:1"];
    other.extend(["--out", out.to_str().unwrap()]);
    std::fs::write(out.join("sweep.partial.jsonl"), &partial).unwrap();
    let run = tordyn(&other);
    assert_eq!(run.status.code(), Some(2), "{}", stderr(&run));
    assert!(
        stderr(&run).contains("sweep.partial.jsonl:1:"),
        "{}",
        stderr(&run)
    );
    assert!(stderr(&run).contains("band_hz"), "{}", stderr(&run));
    expect_refused(
        &model,
        &out,
        &partial,
        &["--amplitude", "0.7"],
        &[":1:", "amplitude_nm"],
    );
    // The previous format (no header tag) and an edited model.
    let old = format!(
        "{}\n",
        serde_json::json!({ "model": "x", "structural_model": "hybrid", "amplitude_nm": 0.5 })
    );
    expect_refused(&model, &out, old.as_bytes(), &[], &[":1:", "older format"]);
    let text = std::fs::read_to_string(&model_path).unwrap();
    std::fs::write(&model_path, format!("{text}\n# edited\n")).unwrap();
    expect_refused(&model, &out, &partial, &[], &[":1:", "model file changed"]);
    std::fs::write(&model_path, text).unwrap();
    // The matching file is resumed: a marker amplitude on line 2 shows the point was reused.
    let line2: &[u8] = partial.split(|&c| c == b'\n').nth(1).unwrap();
    let mut p: serde_json::Value = serde_json::from_slice(line2).unwrap();
    p["amplitudes"][0]["fft"] = 123.0.into();
    let (i, f) = (
        p["current_a"].as_f64().unwrap(),
        p["frequency_hz"].as_f64().unwrap(),
    );
    std::fs::write(
        out.join("sweep.partial.jsonl"),
        with_line(&partial, 2, p.to_string().as_bytes()),
    )
    .unwrap();
    let run = sweep(&model, &out, &["--json"]);
    assert!(run.status.success(), "{}", stderr(&run));
    let v: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let curve = v["curves"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["current_a"] == i && c["sensor"] == "torque-meter-I")
        .unwrap();
    let k = curve["frequency_hz"]
        .as_array()
        .unwrap()
        .iter()
        .position(|x| x.as_f64() == Some(f))
        .unwrap();
    assert_eq!(
        curve["amplitude_nm"][k], 123.0,
        "the finished point was reused"
    );
}

#[test]
fn f06_corrupt_resume_lines_are_reported_with_their_line_number() {
    let model = defect("F06", "three-disk.toml");
    let dir = scratch("f06-corrupt");
    let partial = interrupted_sweep(&model, &dir);
    let lines: Vec<&[u8]> = partial.split(|&c| c == b'\n').collect();
    let n = lines.len() - 1; // complete lines
                             // A duplicated point (F06: 245 points instead of 244).
    let mut dup = partial.clone();
    dup.extend_from_slice(lines[1]);
    dup.push(b'\n');
    expect_refused(
        &model,
        &dir,
        &dup,
        &[],
        &[&format!(":{}:", n + 1), "duplicate of line 2"],
    );
    // Short amplitude arrays (F06: a panic, index out of bounds).
    let mut p: serde_json::Value = serde_json::from_slice(lines[1]).unwrap();
    p["amplitudes"].as_array_mut().unwrap().truncate(1);
    let short = with_line(&partial, 2, p.to_string().as_bytes());
    expect_refused(&model, &dir, &short, &[], &[":2:", "sensors"]);
    // Invalid UTF-8 (F06: "stream did not contain valid UTF-8", no file named).
    let mut bad = lines[2].to_vec();
    bad.splice(5..5, [0xff, 0xfe]);
    expect_refused(
        &model,
        &dir,
        &with_line(&partial, 3, &bad),
        &[],
        &[":3:", "UTF-8"],
    );
    // Bad JSON in a complete line, and a point off the grid.
    expect_refused(
        &model,
        &dir,
        &with_line(&partial, 2, b"{\"current_a\":"),
        &[],
        &[":2:", "not a sweep point"],
    );
    let mut p: serde_json::Value = serde_json::from_slice(lines[1]).unwrap();
    p["frequency_hz"] = 20.25.into();
    let off = with_line(&partial, 2, p.to_string().as_bytes());
    expect_refused(
        &model,
        &dir,
        &off,
        &[],
        &[":2:", "not on this sweep's grid"],
    );
}

#[test]
fn f07_runs_shorter_than_one_load_period_are_refused() {
    let model = defect("F07", "three-disk.toml");
    let dir = scratch("f07");
    let out = dir.join("o");
    let o = out.to_str().unwrap();
    let cases: [(&[&str], &[&str]); 3] = [
        // 0.03 s < one 30 Hz period: the minimum is 1/30 s rounded up.
        (&["--duration", "0.03"], &["--duration", "0.03334"]),
        // 25 periods of 1e-9 Hz on the step that resolves the band: refused by the step count.
        (
            &["--load-frequency", "1e-9"],
            &["the time steps of one run", "1e-9 Hz"],
        ),
        (
            &["--duration", "0.01", "--load-frequency", "54.4"],
            &["--duration", "0.01839"],
        ),
    ];
    for (extra, needles) in cases {
        let mut a = vec!["simulate", &model, "--current", "0"];
        a.extend_from_slice(extra);
        a.extend(["--out", o]);
        let run = tordyn(&a);
        assert_eq!(run.status.code(), Some(2), "{extra:?}: {}", stderr(&run));
        for n in needles {
            assert!(stderr(&run).contains(n), "{n}: {}", stderr(&run));
        }
        assert!(!out.exists(), "nothing written");
    }
    // The sweep counts its work in steps, not simulated seconds: a point at 1e-9 Hz takes a
    // few hundred steps and gives the quasi-static response, the FRF's there (F08's sweep case
    // was refused under a 60 s rule of the lab rig's scale).
    let run = tordyn(&[
        "sweep",
        &model,
        "--currents",
        "0",
        "--no-friction",
        "--f",
        "1e-9:2e-9:1e-9",
        "--out",
        o,
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let sweep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).unwrap()).unwrap();
    let curve = &sweep["curves"][0];
    let frf_dir = dir.join("frf");
    let d0 = tordyn_core::damper::Characteristic::new(
        &tordyn_core::parse_model(&std::fs::read_to_string(&model).unwrap(), "m")
            .unwrap()
            .characteristics[0],
    )
    .table
    .viscous_damping_nms_per_rad[0];
    let run = tordyn(&[
        "frf",
        &model,
        "--f",
        "1e-9:2e-9:1e-9",
        "--d",
        &format!("{d0:e}:{:e}:{d0:e}", 2.0 * d0),
        "--sensor",
        curve["sensor"].as_str().unwrap(),
        "--out",
        frf_dir.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let frf: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(frf_dir.join("frf.json")).unwrap()).unwrap();
    let h = frf["curves"][0]["amplitude"][0].as_f64().unwrap()
        * sweep["load_amplitude_nm"].as_f64().unwrap();
    let a = curve["amplitude_nm"][0].as_f64().unwrap();
    assert!(
        ((a - h) / h).abs() < 2e-3,
        "sweep {a} vs FRF {h} at 1e-9 Hz"
    );
}

#[test]
fn f07_one_load_period_gives_the_steady_amplitude() {
    let model = defect("F07", "three-disk.toml");
    let dir = scratch("f07-one");
    let amplitudes = |duration: &str, name: &str| -> Vec<(u64, f64)> {
        let out = dir.join(name);
        let run = tordyn(&[
            "simulate",
            &model,
            "--current",
            "0,1",
            "--duration",
            duration,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(run.status.success(), "{}", stderr(&run));
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("simulate.json")).unwrap())
                .unwrap();
        v["runs"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|r| {
                let periods = r["last_periods"].as_u64().unwrap();
                r["amplitudes"].as_array().unwrap().iter().map(move |a| {
                    (
                        periods,
                        ["amplitude_nm", "amplitude_rad_s", "amplitude_rad"]
                            .iter()
                            .find_map(|k| a[*k].as_f64())
                            .expect("a finite amplitude"),
                    )
                })
            })
            .collect()
    };
    // The minimum the refusal names (1/30 s rounded up) is enough for one whole period.
    let one = amplitudes("0.03334", "one");
    let four = amplitudes("0.5", "four");
    for ((p1, a1), (p4, a4)) in one.iter().zip(&four) {
        assert_eq!((*p1, *p4), (1, 4));
        // The run starts from the harmonic steady state, so its first period already is the
        // steady one; only the 0 A ring's stick-slip settling differs (0.2 % seen): 1 %.
        assert!(a1.is_finite() && *a1 > 0.0);
        assert!((a1 - a4).abs() < 0.01 * a4, "one period {a1}, four {a4}");
    }
}

#[test]
fn f09_failed_writes_leave_no_temporaries() {
    let model = defect("F09", "three-disk.toml");
    let dir = scratch("f09-writes");
    // A directory where the third temporary should go: the write fails after two temporaries
    // were written (as on a full disk); both are removed, no result appears.
    let out = dir.join("o");
    std::fs::create_dir_all(out.join(".frf_surface.csv.partial")).unwrap();
    let run = tordyn(&["frf", &model, "--out", out.to_str().unwrap()]);
    assert_eq!(run.status.code(), Some(1), "{}", stderr(&run));
    assert_eq!(tree(&out), vec![".frf_surface.csv.partial".to_string()]);
    // A directory where a result should go is found before anything is written.
    std::fs::remove_dir(out.join(".frf_surface.csv.partial")).unwrap();
    std::fs::create_dir(out.join("frf_surface.csv")).unwrap();
    let run = tordyn(&["frf", &model, "--out", out.to_str().unwrap()]);
    assert_eq!(run.status.code(), Some(1), "{}", stderr(&run));
    assert!(stderr(&run).contains("in the way"), "{}", stderr(&run));
    assert_eq!(tree(&out), vec!["frf_surface.csv".to_string()]);
    // A sweep whose result cannot be written: the resume file goes too (not an interruption).
    let out = dir.join("s");
    std::fs::create_dir_all(out.join(".sweep.csv.partial")).unwrap();
    let run = tordyn(&[
        "sweep",
        &model,
        "--currents",
        "0",
        "--f",
        "20:30:10",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(run.status.code(), Some(1), "{}", stderr(&run));
    assert_eq!(tree(&out), vec![".sweep.csv.partial".to_string()]);
    // A numerical failure (F13: undamped resonance) leaves neither the resume file nor the
    // directory the run created.
    let out = dir.join("z");
    let run = tordyn(&[
        "sweep",
        &defect("F09", "zero-damping.toml"),
        "--currents",
        "0",
        "--f",
        "60.99749197492645:62:5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_ne!(run.status.code(), Some(0), "{}", stdout(&run));
    assert!(!out.exists(), "{:?}", out.exists().then(|| tree(&out)));
    // --out an existing plain file: exit 2.
    let file = dir.join("afile");
    std::fs::write(&file, "x\n").unwrap();
    let run = tordyn(&["frf", &model, "--out", file.to_str().unwrap()]);
    assert_eq!(run.status.code(), Some(2), "{}", stderr(&run));
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "x\n");
}

fn study_settings(dir: &Path) -> String {
    let path = dir.join("study.toml");
    std::fs::write(
        &path,
        "band_hz = [20.0, 40.0]\nfrequency_step_hz = 10.0\ncurrents_a = [0.0]\n",
    )
    .unwrap();
    path.to_str().unwrap().to_string()
}

fn study(model: &str, settings: &str, out: &Path) -> Output {
    tordyn(&[
        "study",
        model,
        "--study",
        settings,
        "--out",
        out.to_str().unwrap(),
    ])
}

#[test]
fn f09_study_refuses_a_plain_file_and_foreign_files_before_any_step() {
    let model = defect("F09", "three-disk.toml");
    let dir = scratch("f09-study-refuse");
    let settings = study_settings(&dir);
    let file = dir.join("afile");
    std::fs::write(&file, "x\n").unwrap();
    let run = study(&model, &settings, &file);
    assert_eq!(run.status.code(), Some(2), "{}", stderr(&run));
    assert!(
        !stdout(&run).contains("== [1/"),
        "refused before the first step"
    );
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "x\n");
    // A user's file among the study's (F09/issue 11: `sweep/mine.csv` disappeared).
    let out = dir.join("out");
    std::fs::create_dir_all(out.join("sweep")).unwrap();
    std::fs::write(out.join("sweep/mine.csv"), "mine\n").unwrap();
    let run = study(&model, &settings, &out);
    assert_eq!(run.status.code(), Some(2), "{}", stderr(&run));
    assert!(stderr(&run).contains("sweep/mine.csv"), "{}", stderr(&run));
    assert!(!stdout(&run).contains("== [1/"));
    assert_eq!(tree(&out), vec!["sweep", "sweep/mine.csv"]);
    assert_eq!(
        tree(&dir),
        vec![
            "afile",
            "out",
            "out/sweep",
            "out/sweep/mine.csv",
            "study.toml"
        ]
    );
}

#[test]
fn f09_study_replaces_only_its_own_files() {
    let model = defect("F09", "three-disk.toml");
    let dir = scratch("f09-study-own");
    let settings = study_settings(&dir);
    let out = dir.join("out");
    let run = study(&model, &settings, &out);
    assert!(run.status.success(), "{}", stderr(&run));
    // The printed paths are the final ones.
    assert!(
        !stdout(&run).contains(".tordyn-study-work"),
        "{}",
        stdout(&run)
    );
    assert!(stdout(&run).contains(&format!("to {}", out.join("sweep").display())));
    let manifest = out.join(".tordyn-study-manifest.json");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&manifest).unwrap()).unwrap();
    let listed: Vec<String> = m["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap().to_string())
        .collect();
    assert_eq!(m["version"], env!("CARGO_PKG_VERSION"));
    let files: Vec<String> = tree(&out)
        .into_iter()
        .filter(|p| out.join(p).is_file() && !p.starts_with(".tordyn-study-manifest"))
        .collect();
    assert_eq!(
        listed, files,
        "the manifest lists exactly the files the study wrote"
    );
    assert!(listed.contains(&"sweep/sweep.csv".to_string()));
    // A later study replaces its own files, removes those it no longer writes, and clears a
    // work directory a SIGKILL left.
    let mut m2 = m.clone();
    m2["files"]
        .as_array_mut()
        .unwrap()
        .push("old/stale.csv".into());
    std::fs::write(&manifest, m2.to_string()).unwrap();
    std::fs::create_dir_all(out.join("old")).unwrap();
    std::fs::write(out.join("old/stale.csv"), "stale\n").unwrap();
    std::fs::create_dir_all(out.join(".tordyn-study-work/frf")).unwrap();
    std::fs::write(out.join(".tordyn-study-work/TORDYN-STUDY-WORK"), "").unwrap();
    std::fs::write(out.join("index.html"), "edited\n").unwrap();
    let run = study(&model, &settings, &out);
    assert!(run.status.success(), "{}", stderr(&run));
    assert!(
        !out.join("old").exists(),
        "the stale listed file and its directory are gone"
    );
    assert!(!out.join(".tordyn-study-work").exists());
    let html = std::fs::read(out.join("index.html")).unwrap();
    assert!(html.starts_with(b"<!DOCTYPE html>") || html.starts_with(b"<!doctype html>"));
    // A study that fails in a later step (no damper to optimize) leaves DIR as it was.
    let text = std::fs::read_to_string(&model).unwrap();
    let (a, b) = (
        text.find("[[damper]]").unwrap(),
        text.find("[[motor]]").unwrap(),
    );
    let broken = dir.join("no-damper.toml");
    std::fs::write(&broken, format!("{}{}", &text[..a], &text[b..])).unwrap();
    let before: Vec<(String, Vec<u8>)> = tree(&out)
        .into_iter()
        .filter(|p| out.join(p).is_file())
        .map(|p| (p.clone(), std::fs::read(out.join(&p)).unwrap()))
        .collect();
    let run = study(broken.to_str().unwrap(), &settings, &out);
    assert!(!run.status.success(), "{}", stdout(&run));
    assert!(
        // Steps are numbered among those that run (their total depends on the model).
        stdout(&run).contains("== [2/"),
        "it failed after a step wrote files"
    );
    let after: Vec<(String, Vec<u8>)> = tree(&out)
        .into_iter()
        .filter(|p| out.join(p).is_file())
        .map(|p| (p.clone(), std::fs::read(out.join(&p)).unwrap()))
        .collect();
    assert!(before == after, "the failed study changed DIR");
}

#[test]
fn f09_interrupted_study_leaves_nothing() {
    // The lab rig's study takes seconds: long enough to interrupt between steps.
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/lab-rig.toml");
    let dir = scratch("f09-study-int");
    let settings = study_settings(&dir);
    let out = dir.join("out");
    let work = out.join(".tordyn-study-work");
    let status = interrupt_when(
        &[
            "study",
            model,
            "--study",
            &settings,
            "--out",
            out.to_str().unwrap(),
        ],
        || work.join("compare").exists(),
    );
    assert_eq!(status.code(), Some(130));
    assert_eq!(
        tree(&dir),
        vec!["study.toml"],
        "no work directory, no new DIR"
    );
}
