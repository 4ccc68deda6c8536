#!/usr/bin/env bash
# The Python test environment: a virtual environment under target/python/venv (a build
# artefact, like the rest of target/) with the pinned tools of python/requirements-test.txt,
# and the tordyn wheel built by maturin from crates/tordyn-py and installed into it.
#
#   scripts/setup-python.sh            # then: target/python/venv/bin/pytest python/tests
#
# Idempotent: the environment is made once per requirements file (a stamp holds its hash);
# the wheel is rebuilt every time (cargo makes that a no-op when nothing changed). The wheel
# shares target/ and the release profile with `cargo test --release`, so the dependencies
# (faer, ...) are not compiled again. Several test processes may call it at once: flock
# serializes them.
#
# PYTHON names the interpreter (default python3, CPython >= 3.9; the pins need 3.11+).
set -euo pipefail
cd "$(dirname "$0")/.."
python=${PYTHON:-python3}
dir=target/python
venv=$dir/venv
mkdir -p "$dir"
exec 9>"$dir/setup.lock"
flock 9

stamp=$(sha256sum python/requirements-test.txt | cut -d' ' -f1)
if [ ! -x "$venv/bin/python" ] || [ "$(cat "$venv/.requirements" 2>/dev/null)" != "$stamp" ]; then
    rm -rf "$venv"
    "$python" -m venv "$venv"
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
        -r python/requirements-test.txt
    echo "$stamp" >"$venv/.requirements"
fi

rm -rf "$dir/wheels"
"$venv/bin/maturin" build --release --quiet -m crates/tordyn-py/Cargo.toml \
    --interpreter "$venv/bin/python" --out "$dir/wheels"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check --force-reinstall \
    --no-deps "$dir"/wheels/tordyn-*.whl
