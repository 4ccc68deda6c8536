"""Shared fixtures: the lab rig, the CLI binary of the same build (TORDYN_BIN, set by
crates/tordyn-cli/tests/python_package.rs) and a helper that runs it."""

import json
import os
import pathlib
import subprocess

import pytest

import tordyn

ROOT = pathlib.Path(__file__).resolve().parents[2]
RIG = ROOT / "examples" / "lab-rig.toml"


@pytest.fixture(scope="session")
def rig():
    return tordyn.Model.from_file(RIG)


@pytest.fixture(scope="session")
def cli():
    """Run `tordyn ARGS...`; returns the CompletedProcess (text)."""
    binary = os.environ.get("TORDYN_BIN") or str(ROOT / "target" / "release" / "tordyn")
    if not pathlib.Path(binary).exists():
        pytest.fail(f"no tordyn binary at {binary}: run through cargo test or set TORDYN_BIN")

    def run(*args, check=True):
        done = subprocess.run(
            [binary, *map(str, args)], capture_output=True, text=True, timeout=600
        )
        if check and done.returncode != 0:
            raise AssertionError(f"tordyn {' '.join(map(str, args))}: {done.stderr}")
        return done

    return run


@pytest.fixture(scope="session")
def cli_json(cli):
    def run(*args):
        return json.loads(cli(*args).stdout)

    return run
