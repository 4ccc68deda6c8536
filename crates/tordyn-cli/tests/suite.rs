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
#[path = "control_bounds.rs"]
mod control_bounds;
#[path = "control_cli.rs"]
mod control_cli;
#[path = "default_band.rs"]
mod default_band;
#[path = "files.rs"]
mod files;
#[path = "fuzz_cli.rs"]
mod fuzz_cli;
#[path = "gallery.rs"]
mod gallery;
#[path = "input_bounds.rs"]
mod input_bounds;
#[path = "loads.rs"]
mod loads;
#[path = "optimize_per_frequency.rs"]
mod optimize_per_frequency;
#[path = "optimize_verdict.rs"]
mod optimize_verdict;
#[path = "own_train.rs"]
mod own_train;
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
#[path = "spellings.rs"]
mod spellings;
#[path = "vocabulary.rs"]
mod vocabulary;

#[path = "../../tordyn-core/tests/common/suite_guard.rs"]
mod suite_guard;

/// Every `tests/*.rs` file is compiled exactly once: as a module of this suite or as a
/// `[[test]]` target of its own (`autotests = false`, so a file listed in neither would
/// silently never run).
#[test]
fn every_test_file_is_a_module_of_the_suite_or_a_test_target() {
    suite_guard::assert_every_test_file_is_a_module_or_a_target(
        concat!(env!("CARGO_MANIFEST_DIR"), "/tests"),
        include_str!("suite.rs"),
        include_str!("../Cargo.toml"),
    );
}
