//! The Python package (crates/tordyn-py) through its pytest suite (python/tests): builds the
//! environment and the wheel with scripts/setup-python.sh, then runs pytest with the CLI
//! binary of this build in `TORDYN_BIN` (the tests compare the bindings with the CLI's
//! files). Fails with pytest's output when any Python test fails, and when pytest collects
//! no test (its exit code 5).

use std::path::Path;
use std::process::Command;

/// Run `command` in the repository root; its combined output, or a panic with it.
fn run(command: &mut Command, what: &str) -> String {
    let out = command
        .output()
        .unwrap_or_else(|e| panic!("cannot start {what}: {e}"));
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.status.success(),
        "{what} failed ({}):\n{text}",
        out.status
    );
    text
}

#[test]
fn pytest_suite_passes() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let started = std::time::Instant::now();
    run(
        Command::new("bash")
            .arg("scripts/setup-python.sh")
            .current_dir(&root),
        "scripts/setup-python.sh",
    );
    let setup_s = started.elapsed().as_secs_f64();
    let text = run(
        Command::new(root.join("target/python/venv/bin/python"))
            .args([
                "-m",
                "pytest",
                "python/tests",
                "-q",
                "-p",
                "no:cacheprovider",
            ])
            .env("TORDYN_BIN", env!("CARGO_BIN_EXE_tordyn"))
            .current_dir(&root),
        "pytest python/tests",
    );
    println!("{text}");
    println!(
        "python environment and wheel: {setup_s:.1} s, pytest: {:.1} s",
        started.elapsed().as_secs_f64() - setup_s
    );
}
