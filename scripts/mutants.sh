#!/usr/bin/env bash
# Mutation testing of tordyn's physics kernels with cargo-mutants (docs/mutation-testing.md).
# Not part of the test command: it rebuilds the library once per mutant (~15-25 s each on two
# cores), so each kernel is tested against the test binaries that exercise it rather than the
# whole suite.
#
#   cargo install cargo-mutants --locked
#   scripts/mutants.sh               # every kernel below
#   scripts/mutants.sh element law   # some of them
#   MUTANTS_ARGS="--re 'z_rate'" scripts/mutants.sh law   # extra cargo-mutants arguments
#
# Results: mutants.out/<kernel>/mutants.out/{caught,missed,timeout,unviable}.txt
#
# --in-place: cargo-mutants' copy of the tree does not keep file times, so cargo would rebuild
# every dependency (faer: ~10 min on two cores) in each copy; in place, target/mutants stays
# warm. Do not edit the tree while it runs (the mutated file is restored at the end).
set -euo pipefail
cd "$(dirname "$0")/.."

# kernel name, source file, test files of tests/ ("lib" = the crate's unit tests)
kernels=(
  "element|crates/tordyn-core/src/element.rs|lib closed_form_shaft hybrid_exact frf_paths validation frf_phase trust_numerics"
  "characteristic|crates/tordyn-core/src/damper/characteristic.rs|lib damper_laws damper_optimum paper_rig optimum_verdict"
  "law|crates/tordyn-core/src/damper/law.rs|lib damper_laws stick_slip_analytic"
  "open_loop|crates/tordyn-core/src/control/open_loop.rs|lib damper_optimum optimum_verdict paper_rig trust_numerics worst_case_check per_damper_optimum open_loop_blocks"
  # numeric.rs: run with MUTANTS_ARGS="--re nelder_mead_min" (the other functions there are
  # exercised by the kernels that call them)
  "numeric|crates/tordyn-core/src/numeric.rs|lib per_damper_optimum damper_optimum simplex_rules"
  "induction|crates/tordyn-core/src/motor/induction.rs|lib motors model_claims"
  "frequency_response|crates/tordyn-core/src/frequency_response/mod.rs|lib frf_paths frf_phase frf_coupling_torque frf_damper_ring modal_truncation model_claims trust_numerics frf_surface"
  "frequency_response_exact|crates/tordyn-core/src/frequency_response/exact.rs|frf_paths frf_phase hybrid_exact trust_numerics model_claims frf_surface frf_shaft_torque frf_coupling_torque"
  "frequency_response_block|crates/tordyn-core/src/frequency_response/block.rs|lib frf_paths frf_phase frf_surface hybrid_exact modal_truncation open_loop_blocks"
  "stepper|crates/tordyn-core/src/integration/stepper.rs|lib time_domain stick_slip_analytic damper_laws harmonic_start closed_loop closed_loop_faults on_off scheduled model_claims control_schedule stepper_settings no_alloc_step"
  "events|crates/tordyn-core/src/integration/events.rs|lib time_domain stick_slip_analytic damper_laws harmonic_start closed_loop closed_loop_faults on_off scheduled model_claims control_schedule stepper_settings no_alloc_step"
  "event_root|crates/tordyn-core/src/integration/event_root.rs|lib time_domain stick_slip_analytic stick_slip_edges damper_laws closed_loop on_off"
  "trapezoid|crates/tordyn-core/src/integration/trapezoid.rs|lib time_domain stick_slip_analytic damper_laws harmonic_start closed_loop closed_loop_faults on_off scheduled model_claims control_schedule stepper_settings stick_slip_edges motors shaft_damping no_alloc_step"
  "dense|crates/tordyn-core/src/integration/dense.rs|lib time_domain modal_truncation motors damper_laws"
)

wanted=("$@")
# MUTANTS_ARGS is split like a shell command line (quotes kept together).
eval "extra=(${MUTANTS_ARGS:-})"
for entry in "${kernels[@]}"; do
  IFS='|' read -r name file targets <<<"$entry"
  if [ ${#wanted[@]} -gt 0 ] && [[ ! " ${wanted[*]} " =~ " $name " ]]; then continue; fi
  # The integration tests are modules of one binary (tests/suite.rs), and libtest's name
  # filters apply to every binary of a run: each target becomes a filter. The library's unit
  # tests all live in `mod tests` (filter `tests::`); no_alloc_step is its own binary whose
  # tests all say "allocate".
  args=() filters=() suite=no
  for t in $targets; do
    case "$t" in
      lib) args+=(--cargo-arg=--lib); filters+=("tests::") ;;
      no_alloc_step) args+=(--cargo-arg=--test=no_alloc_step); filters+=(allocate) ;;
      *) suite=yes; filters+=("$t::") ;;
    esac
  done
  if [ $suite = yes ]; then args+=(--cargo-arg=--test=suite); fi
  args+=(--cargo-test-arg=--)
  for f in "${filters[@]}"; do args+=(--cargo-test-arg="$f"); done
  echo "== $name ($file): tests $targets"
  mkdir -p mutants.out
  cargo mutants --profile mutants --in-place -f "$file" --timeout 120 --build-timeout 300 \
    -o "mutants.out/$name" "${args[@]}" "${extra[@]}" || true
done
