#!/usr/bin/env bash
# Peer benchmark: tordyn against openTorsion 0.3.2 (with its numpy/scipy) on the same models,
# results checked to agree before the times are printed. Not part of the test command.
# Usage: bench/peer/run.sh [--repeat N]   (docs/benchmarks.md)
# Needs python3 >= 3.11 with venv; the virtual environment goes to target/peer-venv (or
# $PEER_VENV) and is installed from PyPI with the pinned versions of requirements.txt.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
venv="${PEER_VENV:-$root/target/peer-venv}"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$here/requirements.txt"
(cd "$root" && cargo build --release -p tordyn --quiet)
"$venv/bin/python" -c 'from importlib.metadata import version as v; import platform; print("openTorsion", v("opentorsion"), "numpy", v("numpy"), "scipy", v("scipy"), "Python", platform.python_version())'
exec "$venv/bin/python" "$here/peer.py" --tordyn "$root/target/release/tordyn" --dir "$here" "$@"
