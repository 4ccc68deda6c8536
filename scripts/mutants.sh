#!/usr/bin/env bash
# Mutation testing of tordyn's physics kernels with cargo-mutants (docs/mutation-testing.md).
# Not part of the test command: it rebuilds the library once per mutant (~15-25 s each on two
# cores), so each kernel is tested against the test binaries that exercise it rather than the
# whole suite.
#
#   cargo install cargo-mutants --locked
#   scripts/mutants.sh               # every kernel below
#   scripts/mutants.sh element law   # some of them
#
# Results: mutants.out/<kernel>/{caught,missed,timeout,unviable}.txt
set -euo pipefail
cd "$(dirname "$0")/.."

# kernel name, source file, test targets ("lib" = the crate's unit tests)
kernels=(
  "element|crates/tordyn-core/src/element.rs|lib closed_form_shaft hybrid_exact frf_paths validation frf_phase trust_numerics"
  "characteristic|crates/tordyn-core/src/damper/characteristic.rs|lib damper_laws damper_optimum paper_rig optimum_verdict"
  "law|crates/tordyn-core/src/damper/law.rs|lib damper_laws stick_slip_analytic"
  "open_loop|crates/tordyn-core/src/control/open_loop.rs|lib damper_optimum optimum_verdict paper_rig trust_numerics"
  "induction|crates/tordyn-core/src/motor/induction.rs|lib motors"
  "frequency_response|crates/tordyn-core/src/frequency_response/mod.rs|lib frf_paths frf_phase damper_optimum validation"
  "frequency_response_exact|crates/tordyn-core/src/frequency_response/exact.rs|lib frf_paths frf_phase hybrid_exact trust_numerics"
  "stepper|crates/tordyn-core/src/integration/stepper.rs|lib time_domain stick_slip_analytic damper_laws"
  "events|crates/tordyn-core/src/integration/events.rs|lib time_domain stick_slip_analytic damper_laws"
)

wanted=("$@")
for entry in "${kernels[@]}"; do
  IFS='|' read -r name file targets <<<"$entry"
  if [ ${#wanted[@]} -gt 0 ] && [[ ! " ${wanted[*]} " =~ " $name " ]]; then continue; fi
  args=()
  for t in $targets; do
    if [ "$t" = lib ]; then args+=(--cargo-arg=--lib); else args+=(--cargo-arg=--test="$t"); fi
  done
  echo "== $name ($file): tests $targets"
  cargo mutants --profile mutants -f "$file" --timeout 120 --build-timeout 300 \
    -o "mutants.out/$name" "${args[@]}" || true
done
