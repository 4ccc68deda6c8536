//! Mutation fuzzing of the binary (issue 11): seeded mutants of the example models through
//! `tordyn check` (exit 0 or 2 only, a refusal names file:line:column), and the accepted ones
//! through `tordyn modes` and `tordyn frf` (exit 0, 1 or 2, no hang, no NaN or infinity in any
//! file written). The mutations are the library fuzz test's (`tordyn-core/tests/common/mutate.rs`).

#[path = "../../tordyn-core/tests/common/mutate.rs"]
mod mutate;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use mutate::{mutant, value_mutant, Mutant};

/// Fixed seed, another stream than the library test's: reproducible, and new mutants.
const SEED: u64 = 0xc11_0011_f022_0002;
/// Mutants through `check`, per base model.
const CHECKED: u64 = 60;
/// Accepted mutants through `modes` and `frf`, per base model.
const RUN: usize = 15;
/// A run longer than this is a hang: the models are small, a run takes well under a second.
const TIMEOUT: Duration = Duration::from_secs(20);

/// Multiplier of the mutant counts from `TORDYN_FUZZ_SCALE` (default 1), for a longer hunt.
fn scale() -> u64 {
    std::env::var("TORDYN_FUZZ_SCALE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1)
}

fn bases() -> Vec<(&'static str, Vec<u8>)> {
    let root = env!("CARGO_MANIFEST_DIR");
    [
        "../../examples/lab-rig.toml",
        "../tordyn-core/tests/data/three-disk.toml",
    ]
    .iter()
    .map(|p| {
        (
            *p,
            std::fs::read(format!("{root}/{p}")).expect("base model"),
        )
    })
    .collect()
}

/// A fresh empty directory under the target dir.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("fuzz-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Exit code (None: killed by a signal, or killed here after [`TIMEOUT`]) and standard
/// error. Output goes to files, not pipes: a full pipe would block the child and look like a
/// hang.
fn run(args: &[&str], dir: &Path) -> (Option<i32>, String, bool) {
    let (out, err) = (dir.join("stdout.txt"), dir.join("stderr.txt"));
    let mut child = Command::new(env!("CARGO_BIN_EXE_tordyn"))
        .args(args)
        .stdout(Stdio::from(std::fs::File::create(&out).unwrap()))
        .stderr(Stdio::from(std::fs::File::create(&err).unwrap()))
        .spawn()
        .expect("run tordyn");
    let started = Instant::now();
    let (status, hung) = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break (s, false);
        }
        if started.elapsed() > TIMEOUT {
            let _ = child.kill();
            break (child.wait().unwrap(), true);
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let stderr = String::from_utf8_lossy(&std::fs::read(&err).unwrap()).into_owned();
    (status.code(), stderr, hung)
}

/// Whether `text` holds `FILE.toml:LINE:COLUMN`.
fn has_place(text: &str) -> bool {
    text.match_indices(".toml:").any(|(i, m)| {
        let rest = &text[i + m.len()..];
        let (line, rest) = rest.split_at(rest.find(|c: char| !c.is_ascii_digit()).unwrap_or(0));
        let column = rest.strip_prefix(':').unwrap_or("");
        !line.is_empty() && column.starts_with(|c: char| c.is_ascii_digit())
    })
}

/// NaN or infinity spelled in a file: any word `nan`, `inf` or `infinity` (any case).
fn non_finite_words(text: &str) -> Vec<String> {
    text.split(|c: char| !c.is_ascii_alphabetic())
        .filter(|w| ["nan", "inf", "infinity"].contains(&w.to_ascii_lowercase().as_str()))
        .map(str::to_string)
        .collect()
}

/// JSON nulls where a number belongs: serde_json writes a NaN as `null`. Allowed only where
/// the value is undefined (a rigid mode has no damping ratio, strain energy or elastic index).
fn json_nulls(v: &serde_json::Value, key: &str, out: &mut Vec<String>) {
    const MAY_BE_NULL: &[&str] = &[
        "damping_ratio",
        "damped_frequency_hz",
        "strain_energy",
        "elastic_index",
    ];
    match v {
        serde_json::Value::Null if !MAY_BE_NULL.contains(&key) => out.push(key.to_string()),
        serde_json::Value::Array(a) => a.iter().for_each(|x| json_nulls(x, key, out)),
        serde_json::Value::Object(o) => o.iter().for_each(|(k, x)| json_nulls(x, k, out)),
        _ => {}
    }
}

/// What is wrong with the files a run wrote into `out`.
fn bad_files(out: &Path) -> Vec<String> {
    let mut bad = Vec::new();
    let Ok(entries) = std::fs::read_dir(out) else {
        return bad;
    };
    for e in entries {
        let path = e.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let text = String::from_utf8_lossy(&std::fs::read(&path).unwrap()).into_owned();
        let words = non_finite_words(&text);
        if !words.is_empty() {
            bad.push(format!("{name} holds {words:?}"));
        }
        if name.ends_with(".json") {
            match serde_json::from_str::<serde_json::Value>(&text) {
                Ok(v) => {
                    let mut nulls = Vec::new();
                    json_nulls(&v, "", &mut nulls);
                    if !nulls.is_empty() {
                        bad.push(format!("{name}: null at {nulls:?}"));
                    }
                }
                Err(e) => bad.push(format!("{name} is not JSON: {e}")),
            }
        }
    }
    bad
}

/// Tally of the runs of `modes` and `frf`.
#[derive(Default)]
struct Tally {
    /// Runs by exit code 0, 1, 2.
    exits: [usize; 3],
    /// Files written and scanned.
    files: usize,
    failures: Vec<String>,
}

/// One command on an accepted mutant: exit 0, 1 or 2 in time, a message when not 0, and
/// clean files.
fn analyze(args: &[&str], dir: &Path, out: &Path, m: &Mutant, tally: &mut Tally) {
    let (code, stderr, hung) = run(args, dir);
    let what = format!("`tordyn {}`", args.join(" "));
    let bad = bad_files(out);
    if let Some(c @ 0..=2) = code {
        tally.exits[c as usize] += 1;
    }
    tally.files += std::fs::read_dir(out).map_or(0, |d| d.count());
    let failures = &mut tally.failures;
    if code == Some(0) && !out.is_dir() {
        failures.push(format!("{what}: exit 0 but no files on {}", m.describe()));
    }
    if hung {
        failures.push(format!("{what} hung (> {TIMEOUT:?}) on {}", m.describe()));
    } else if !matches!(code, Some(0..=2)) {
        failures.push(format!(
            "{what}: exit {code:?}, {stderr} on {}",
            m.describe()
        ));
    } else if code != Some(0) && stderr.trim().is_empty() {
        failures.push(format!(
            "{what}: exit {code:?} without a message on {}",
            m.describe()
        ));
    } else if !bad.is_empty() {
        failures.push(format!("{what} wrote {bad:?} on {}", m.describe()));
    }
}

#[test]
fn mutants_through_check_modes_and_frf() {
    let started = Instant::now();
    let mut tally = Tally::default();
    let (mut accepted, mut refused, mut analyzed) = (0, 0, 0);
    for (b, (name, base)) in bases().iter().enumerate() {
        let mut ran = 0;
        for i in 0..CHECKED * scale() {
            let seed = SEED ^ ((b as u64) << 32) ^ i;
            // Every other mutant changes numbers only: more of them are accepted.
            let m = if i % 2 == 0 {
                value_mutant(base, seed)
            } else {
                mutant(base, seed)
            };
            let dir = scratch(&format!("{b}-{i}"));
            let file = dir.join("mutant.toml");
            std::fs::write(&file, &m.bytes).unwrap();
            let file = file.to_str().unwrap();
            let (code, stderr, hung) = run(&["check", file], &dir);
            let failures = &mut tally.failures;
            match code {
                _ if hung => failures.push(format!("check hung on {}", m.describe())),
                Some(0) => accepted += 1,
                Some(2) if has_place(&stderr) => refused += 1,
                Some(2) => failures.push(format!(
                    "{name}: check refused without file:line:column: {stderr} on {}",
                    m.describe()
                )),
                _ => failures.push(format!(
                    "{name}: check exit {code:?}: {stderr} on {}",
                    m.describe()
                )),
            }
            if code != Some(0) || ran == RUN * scale() as usize {
                continue;
            }
            ran += 1;
            let out = dir.join("modes");
            let out_s = out.to_str().unwrap();
            let modes = ["modes", file, "--count", "4", "--out", out_s];
            analyze(&modes, &dir, &out, &m, &mut tally);
            let out = dir.join("frf");
            let out_s = out.to_str().unwrap();
            let frf = [
                "frf",
                file,
                "--f",
                "10:150:10",
                "--d",
                "0:2:1",
                "--out",
                out_s,
            ];
            analyze(&frf, &dir, &out, &m, &mut tally);
        }
        analyzed += ran;
    }
    let failures = &tally.failures;
    eprintln!(
        "fuzz cli: check accepted {accepted}, refused {refused}; {analyzed} accepted mutants \
         through modes and frf: exits 0/1/2 = {:?}, {} files scanned; {} failures; {:.1} s",
        tally.exits,
        tally.files,
        failures.len(),
        started.elapsed().as_secs_f64()
    );
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
    // Guards the fuzzer itself: it must reach both outcomes and the analyses.
    assert!(
        accepted >= 10 && refused >= 10,
        "{accepted} accepted, {refused} refused"
    );
    assert!(analyzed >= 10, "only {analyzed} mutants analyzed");
}

/// Guards the scanners: a NaN, an infinity or a null in the wrong place must be seen, a place
/// must be recognized, and ordinary words and legitimate nulls must pass.
#[test]
fn the_scanners_see_non_finite_values_and_places() {
    assert_eq!(
        non_finite_words("x,NaN,1e0\ninf,-Infinity"),
        ["NaN", "inf", "Infinity"]
    );
    assert!(non_finite_words("index,frequency_hz,info,inflow,nano\n1,2.0e0").is_empty());
    let v: serde_json::Value = serde_json::from_str(
        r#"{"modes": [{"damping_ratio": null, "frequency_hz": null, "shape": [1.0, null]}]}"#,
    )
    .unwrap();
    let mut nulls = Vec::new();
    json_nulls(&v, "", &mut nulls);
    assert_eq!(nulls, ["frequency_hz", "shape"]);
    assert!(has_place("error: /tmp/x/mutant.toml:12:5: bad"));
    assert!(!has_place("error: /tmp/x/mutant.toml: not found"));
    assert!(!has_place("error: mutant.toml:12: bad"));
}
