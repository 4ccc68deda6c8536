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
# PYTHON names the interpreter (default python3; CPython 3.9 to 3.13, each with its own pins in
# python/requirements-test.txt). A cold run (venv, pinned tools, the wheel's first build) takes
# about 7 minutes, most of it compiling the extension: pip and maturin say what they do.
set -euo pipefail
cd "$(dirname "$0")/.."
python=${PYTHON:-python3}
dir=target/python
venv=$dir/venv
mkdir -p "$dir"
exec 9>"$dir/setup.lock"
flock 9

# The pins and the interpreter they were chosen for: another of either makes a new venv.
version=$("$python" -c 'import sys; print("%d.%d" % sys.version_info[:2])') || {
    echo "no Python interpreter \`$python\` (set PYTHON=python3.X, CPython 3.9 to 3.13)" >&2
    exit 1
}
stamp="$(sha256sum python/requirements-test.txt | cut -d' ' -f1) python$version"
if [ ! -x "$venv/bin/python" ] || [ "$(cat "$venv/.requirements" 2>/dev/null)" != "$stamp" ]; then
    echo "setting up the Python test environment (python$version, pinned tools; about a minute) ..." >&2
    rm -rf "$venv"
    "$python" -m venv "$venv"
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
        -r python/requirements-test.txt
    echo "$stamp" >"$venv/.requirements"
fi

rm -rf "$dir/wheels"
echo "building the tordyn wheel (a no-op when unchanged; the first build compiles the Rust library, several minutes) ..." >&2
"$venv/bin/maturin" build --release --quiet -m crates/tordyn-py/Cargo.toml \
    --interpreter "$venv/bin/python" --out "$dir/wheels"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check --force-reinstall \
    --no-deps "$dir"/wheels/tordyn-*.whl
