//! The library's integration tests as one test binary: each file of `tests/` is a module here
//! (its own `mod common;` and the like still resolve beside it). One binary links the library
//! once instead of once per file, and libtest runs the files' tests side by side on every core
//! instead of one binary after another. Files that need a process of their own (a global
//! allocator, wall-clock TCP timing) are `[[test]]` targets in Cargo.toml. Run one file with
//! `cargo test --release -p tordyn-core --test suite -- FILE::`.
// Each file keeps its own `mod common;` (as when it was a binary of its own), so the shared
// helpers are compiled once per file that includes them.
#![allow(clippy::duplicate_mod)]

#[path = "clipped_lyapunov.rs"]
mod clipped_lyapunov;
#[path = "closed_form_shaft.rs"]
mod closed_form_shaft;
#[path = "closed_loop.rs"]
mod closed_loop;
#[path = "closed_loop_faults.rs"]
mod closed_loop_faults;
#[path = "control_estimator_loop.rs"]
mod control_estimator_loop;
#[path = "control_kalman.rs"]
mod control_kalman;
#[path = "control_lqr.rs"]
mod control_lqr;
#[path = "control_scenarios.rs"]
mod control_scenarios;
#[path = "control_schedule.rs"]
mod control_schedule;
#[path = "control_state_space.rs"]
mod control_state_space;
#[path = "damper_laws.rs"]
mod damper_laws;
#[path = "damper_optimum.rs"]
mod damper_optimum;
#[path = "frequency_estimator.rs"]
mod frequency_estimator;
#[path = "frf_coupling_torque.rs"]
mod frf_coupling_torque;
#[path = "frf_damper_ring.rs"]
mod frf_damper_ring;
#[path = "frf_paths.rs"]
mod frf_paths;
#[path = "frf_phase.rs"]
mod frf_phase;
#[path = "frf_shaft_torque.rs"]
mod frf_shaft_torque;
#[path = "frf_surface.rs"]
mod frf_surface;
#[path = "fuzz_models.rs"]
mod fuzz_models;
#[path = "harmonic_start.rs"]
mod harmonic_start;
#[path = "hybrid_exact.rs"]
mod hybrid_exact;
#[path = "modal_properties.rs"]
mod modal_properties;
#[path = "modal_truncation.rs"]
mod modal_truncation;
#[path = "model_claims.rs"]
mod model_claims;
#[path = "motors.rs"]
mod motors;
#[path = "on_off.rs"]
mod on_off;
#[path = "open_loop_blocks.rs"]
mod open_loop_blocks;
#[path = "optimum_verdict.rs"]
mod optimum_verdict;
#[path = "paper_rig.rs"]
mod paper_rig;
#[path = "per_damper_optimum.rs"]
mod per_damper_optimum;
#[path = "scheduled.rs"]
mod scheduled;
#[path = "shaft_damping.rs"]
mod shaft_damping;
#[path = "simplex_rules.rs"]
mod simplex_rules;
#[path = "state_space_export.rs"]
mod state_space_export;
#[path = "state_space_static_correction.rs"]
mod state_space_static_correction;
#[path = "stepper_settings.rs"]
mod stepper_settings;
#[path = "stick_slip_analytic.rs"]
mod stick_slip_analytic;
#[path = "stick_slip_edges.rs"]
mod stick_slip_edges;
#[path = "time_domain.rs"]
mod time_domain;
#[path = "trust_numerics.rs"]
mod trust_numerics;
#[path = "tuning.rs"]
mod tuning;
#[path = "validation.rs"]
mod validation;
#[path = "worst_case_check.rs"]
mod worst_case_check;

#[path = "common/suite_guard.rs"]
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
#[path = "steady_settling.rs"]
mod steady_settling;
