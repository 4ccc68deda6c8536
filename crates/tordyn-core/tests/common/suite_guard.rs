//! The check both crates' `tests/suite.rs` run (each includes this file by `#[path]`): with
//! `autotests = false`, a test file listed in neither the suite nor Cargo.toml would silently
//! never run.

/// Every `*.rs` file in `dir` (a crate's `tests/`) other than `suite.rs` is compiled exactly
/// once: a `#[path = "FILE"]` module in `suite` (the text of `tests/suite.rs`) or a `[[test]]`
/// with `path = "tests/FILE"` in `manifest` (the crate's Cargo.toml).
pub fn assert_every_test_file_is_a_module_or_a_target(dir: &str, suite: &str, manifest: &str) {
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
