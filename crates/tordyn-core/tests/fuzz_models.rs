//! Mutation fuzzing of the model parser and the cheap analyses (issue 11): seeded mutants of
//! the example models (extreme numbers, deleted or swapped lines, swapped names, renamed keys
//! and tables, truncation, invalid UTF-8) must never panic; a refusal must say where; an
//! accepted model's modes (FEM and hybrid) and frequency response must be finite numbers or an error.
//!
//! Bounded: a fixed number of mutants from fixed seeds, a few seconds in the test profile. A
//! failure prints the seed and the mutant; `mutate::mutant(base, seed)` rebuilds it.

#[path = "common/mutate.rs"]
mod mutate;

use std::panic::{catch_unwind, AssertUnwindSafe};

use mutate::{mutant, value_mutant, Mutant};
use tordyn_core::frequency_response::{evaluator, Path};
use tordyn_core::modal::{analyze_modes, ModalAnalysis, ModeOptions, StructuralModel};
use tordyn_core::model::{parse_model_bytes, ElementId};
use tordyn_core::units::hz_to_rad_s;
use tordyn_core::Model;

/// Fixed base seed: the same mutants on every run (a fuzz test that changes between runs
/// cannot be bisected); a new seed is a new test.
const SEED: u64 = 0x7012_0011_f022_0001;

/// Mutants of each base model for the parse-only test.
const PARSE_MUTANTS: u64 = 2000;
/// Accepted mutants of each base model for the analysis test.
const ANALYZED_MUTANTS: usize = 100;
/// Longest analysis of one mutant, s: the slowest at the default scale takes under 0.5 s in the
/// test profile, so 20 s is a hang (unbounded work), not a slow machine.
const MAX_ANALYSIS_S: f64 = 20.0;
/// Largest FEM mesh analyzed, elements: mutants that refine the mesh within the limits are
/// legitimate but slow, and the mesh's own bound is tested elsewhere (F02).
const MAX_ANALYZED_ELEMENTS: usize = 5_000;

/// Multiplier of the mutant counts from `TORDYN_FUZZ_SCALE` (default 1): a longer hunt is
/// `TORDYN_FUZZ_SCALE=50 cargo test --release -p tordyn-core --test suite -- fuzz_models::`.
fn scale() -> u64 {
    std::env::var("TORDYN_FUZZ_SCALE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1)
}

fn bases() -> Vec<(&'static str, Vec<u8>)> {
    let root = env!("CARGO_MANIFEST_DIR");
    ["../../examples/lab-rig.toml", "tests/data/three-disk.toml"]
        .iter()
        .map(|p| {
            let bytes = std::fs::read(format!("{root}/{p}")).expect("base model");
            (*p, bytes)
        })
        .collect()
}

/// Every third mutant changes numbers only (more of those are accepted and reach the
/// analyses); the others mix all mutations.
fn generate(base: &[u8], seed: u64) -> Mutant {
    if seed % 3 == 0 {
        value_mutant(base, seed)
    } else {
        mutant(base, seed)
    }
}

/// Parse without unwinding out of the test; a panic is reported with its mutant.
fn parse(m: &Mutant) -> Result<Result<Model, tordyn_core::ModelError>, String> {
    catch_unwind(|| parse_model_bytes(&m.bytes, "mutant.toml"))
        .map_err(|_| format!("parse_model_bytes panicked on {}", m.describe()))
}

#[test]
fn mutated_models_parse_or_are_refused_with_a_place() {
    let mut failures = Vec::new();
    let (mut accepted, mut refused) = (0, 0);
    for (b, (name, base)) in bases().iter().enumerate() {
        for i in 0..PARSE_MUTANTS * scale() {
            let m = generate(base, SEED ^ ((b as u64) << 32) ^ i);
            match parse(&m) {
                Err(panic) => failures.push(panic),
                Ok(Ok(_)) => accepted += 1,
                Ok(Err(e)) => {
                    refused += 1;
                    let lines = m.bytes.split(|&c| c == b'\n').count();
                    let placed = e.line >= 1 && e.line <= lines && e.column >= 1;
                    if !placed || e.message.trim().is_empty() || e.file != "mutant.toml" {
                        failures.push(format!(
                            "{name}: refusal without a place or message: `{e}` ({} lines) for {}",
                            lines,
                            m.describe()
                        ));
                    }
                }
            }
        }
    }
    eprintln!(
        "fuzz parse: {accepted} accepted, {refused} refused, {} failures",
        failures.len()
    );
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
    // Guards the fuzzer itself: mutants all refused would test nothing past the parser.
    assert!(
        accepted > 50 && refused > 50,
        "{accepted} accepted, {refused} refused"
    );
}

/// Every number of a modal analysis that is written to a file.
fn modal_numbers(a: &ModalAnalysis) -> Vec<(String, f64)> {
    let mut out: Vec<(String, f64)> = a
        .node_positions_m
        .iter()
        .map(|&x| ("node position".to_string(), x))
        .collect();
    out.extend(a.stations.iter().map(|(s, x)| (format!("station {s}"), *x)));
    for m in &a.modes {
        let k = m.index;
        out.push((format!("mode {k} frequency"), m.frequency_hz));
        out.push((format!("mode {k} modal inertia"), m.modal_inertia_kg_m2));
        out.extend(
            m.damping_ratio
                .map(|v| (format!("mode {k} damping ratio"), v)),
        );
        out.extend(
            m.damped_frequency_hz
                .map(|v| (format!("mode {k} damped frequency"), v)),
        );
        out.extend(m.shape.iter().map(|&v| (format!("mode {k} shape"), v)));
        let shares = m
            .kinetic_energy
            .iter()
            .chain(m.strain_energy.iter().flatten());
        out.extend(shares.map(|e| (format!("mode {k} energy of {}", e.name), e.fraction)));
        out.extend(
            m.sensors
                .iter()
                .map(|s| (format!("mode {k} sensor {}", s.name), s.value)),
        );
    }
    out
}

/// FEM elements of the model's mesh.
fn mesh_elements(model: &Model) -> usize {
    model
        .links
        .iter()
        .filter(|l| matches!(l.element, ElementId::Shaft(_)))
        .map(|l| model.mesh.elements_for(model.element_length_m(l.element)))
        .sum()
}

/// The modal FRF path on every this many analyzed mutants only: building it checks its
/// truncation against the exact path on a 401 x 13 (f, d) grid, ~0.3 s a model in the test
/// profile, the rest of the analyses ~5 ms.
const MODAL_EVERY: usize = 8;

/// Modes and FRF of an accepted model (the modal FRF path if `modal`): every number finite, or
/// an error; never a panic.
fn analyze(model: &Model, modal: bool) -> Vec<String> {
    let mut bad = Vec::new();
    for structure in [StructuralModel::Fem, StructuralModel::Hybrid] {
        let opts = ModeOptions {
            structure,
            count: 4,
            ..ModeOptions::default()
        };
        if let Ok(a) = analyze_modes(model, &opts) {
            for (what, v) in modal_numbers(&a) {
                if !v.is_finite() {
                    bad.push(format!("{} modes: {what} = {v}", structure.as_str()));
                }
            }
        }
    }
    let input = model
        .loads
        .first()
        .map_or(model.stations.len() - 1, |l| l.station);
    let d = vec![0.5; model.dampers.len()];
    let paths = [Path::Fem, Path::Exact, Path::Modal];
    for &path in &paths[..if modal { 3 } else { 2 }] {
        let Ok(response) = evaluator(model, path, 150.0) else {
            continue;
        };
        for sensor in &model.sensors {
            for f_hz in [1e-3, 10.0, 54.4, 150.0] {
                if let Ok(z) = response.response(input, &sensor.kind, &d, hz_to_rad_s(f_hz)) {
                    if !(z.re.is_finite() && z.im.is_finite()) {
                        let s = &sensor.name;
                        bad.push(format!("frf {}: {s} at {f_hz} Hz = {z}", path.as_str()));
                    }
                }
            }
        }
    }
    bad
}

#[test]
fn accepted_mutants_give_finite_modes_and_responses_or_errors() {
    let mut failures = Vec::new();
    let (mut analyzed, mut skipped, mut tried) = (0, 0, 0);
    // The slowest mutant's analysis time, s, and seed: a hang shows here before it times out.
    let mut slowest = (0.0, 0);
    for (b, (name, base)) in bases().iter().enumerate() {
        let (mut done, wanted) = (0, ANALYZED_MUTANTS * scale() as usize);
        // Another stream than the parse test's (bit 63), so the two tests cover different mutants.
        for i in 0..20 * wanted as u64 {
            if done == wanted {
                break;
            }
            tried += 1;
            let m = generate(base, SEED ^ (1 << 63) ^ ((b as u64) << 32) ^ i);
            let model = match parse(&m) {
                Err(panic) => {
                    failures.push(panic);
                    continue;
                }
                Ok(Err(_)) => continue,
                Ok(Ok(model)) => model,
            };
            if mesh_elements(&model) > MAX_ANALYZED_ELEMENTS {
                skipped += 1;
                continue;
            }
            done += 1;
            let started = std::time::Instant::now();
            let modal = done % MODAL_EVERY == 1;
            let result = catch_unwind(AssertUnwindSafe(|| analyze(&model, modal)));
            let took = started.elapsed().as_secs_f64();
            if took > slowest.0 {
                slowest = (took, m.seed);
            }
            match result {
                Err(_) => {
                    failures.push(format!("{name}: an analysis panicked on {}", m.describe()))
                }
                Ok(bad) if !bad.is_empty() => failures.push(format!(
                    "{name}: non-finite results {bad:?} for {}",
                    m.describe()
                )),
                Ok(_) if took > MAX_ANALYSIS_S => failures.push(format!(
                    "{name}: the analyses took {took:.1} s (> {MAX_ANALYSIS_S} s) on {}",
                    m.describe()
                )),
                Ok(_) => {}
            }
        }
        analyzed += done;
    }
    eprintln!(
        "fuzz analyses: {analyzed} accepted mutants analyzed, {skipped} skipped (mesh > \
         {MAX_ANALYZED_ELEMENTS} elements), {tried} tried, {} failures; slowest {:.3} s (seed \
         {:#x})",
        failures.len(),
        slowest.0,
        slowest.1
    );
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
    assert_eq!(
        analyzed,
        2 * ANALYZED_MUTANTS * scale() as usize,
        "too few accepted mutants"
    );
}

/// Guards the mutator: number mutations must hit every number of the file, and only numbers
/// (not the digits of names, keys or comments), or whole kinds of values would go untested.
#[test]
fn the_mutator_finds_the_numbers_and_strings() {
    let text = "# rig 2 of 3\n[[shaft]]\nname = \"shaft-1\"\nlength_m = 0.06\n\
                k = -1.5e-3\nc = [0.0, 0.5,1.0]\nn = 4 # four\nG = 80.0e9\n";
    let found: Vec<&str> = mutate::numbers(text)
        .into_iter()
        .map(|r| &text[r])
        .collect();
    assert_eq!(
        found,
        ["0.06", "-1.5e-3", "0.0", "0.5", "1.0", "4", "80.0e9"]
    );
    let names: Vec<&str> = mutate::strings(text)
        .into_iter()
        .map(|r| &text[r])
        .collect();
    assert_eq!(names, ["shaft-1"]);
}
