//! The command-line tests as one test binary: each file of `tests/` is a module here (its own
//! `mod common;` still resolves beside it). One binary links once instead of once per file, and
//! libtest runs the files' tests side by side instead of one binary after another. Run one file
//! with `cargo test --release -p tordyn --test suite -- FILE::`.
// Each file keeps its own `mod common;` (as when it was a binary of its own), so the shared
// helpers are compiled once per file that includes them.
#![allow(clippy::duplicate_mod)]

#[path = "bench_cmd.rs"]
mod bench_cmd;
#[path = "browser_harness.rs"]
mod browser_harness;
#[path = "campbell_help.rs"]
mod campbell_help;
#[path = "claims.rs"]
mod claims;
#[path = "cli.rs"]
mod cli;
#[path = "control_cli.rs"]
mod control_cli;
#[path = "default_band.rs"]
mod default_band;
#[path = "files.rs"]
mod files;
#[path = "fuzz_cli.rs"]
mod fuzz_cli;
#[path = "input_bounds.rs"]
mod input_bounds;
#[path = "optimize_per_frequency.rs"]
mod optimize_per_frequency;
#[path = "optimize_verdict.rs"]
mod optimize_verdict;
// libtest starts tests in name order: the `a_` prefix starts the Python suite (environment,
// wheel, pytest: the longest test by far) at once, so the other tests run beside it.
#[path = "python_package.rs"]
mod a_python_package;
#[path = "report_browser.rs"]
mod report_browser;
#[path = "serve_cli.rs"]
mod serve_cli;
#[path = "serve_monitor.rs"]
mod serve_monitor;
#[path = "vocabulary.rs"]
mod vocabulary;

/// Every `tests/*.rs` file is compiled exactly once: as a module of this suite or as a
/// `[[test]]` target of its own (`autotests = false`, so a file listed in neither would
/// silently never run).
#[test]
fn every_test_file_is_a_module_of_the_suite_or_a_test_target() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests");
    let (suite, manifest) = (include_str!("suite.rs"), include_str!("../Cargo.toml"));
    let mut files = 0;
    for entry in std::fs::read_dir(dir).expect("the tests directory") {
        let name = entry.expect("a directory entry").file_name();
        let name = name.to_string_lossy();
        if !name.ends_with(".rs") || name == "suite.rs" {
            continue;
        }
        files += 1;
        let in_suite = suite.contains(&format!("#[path = \"{name}\"]"));
        let own_target = manifest.contains(&format!("path = \"tests/{name}\""));
        assert!(
            in_suite != own_target,
            "tests/{name}: a module of tests/suite.rs {in_suite}, a [[test]] of Cargo.toml {own_target}; \
             add it to exactly one of them"
        );
    }
    assert!(files > 1, "found only {files} test files in {dir}");
}
