"""`Model.control` against `tordyn control` on the same control file: the same loop, the same
histories to the last printed digit."""

import csv

import numpy as np
import pytest

import tordyn
from conftest import RIG

CONTROL = """
[loop]
sampling_hz = 1000.0
sensors = ["torque-meter-I", "torque-meter-II", "damper-1-speed", "damper-2-speed"]
seed = 1

[[loop.measurement]]
sensor = "torque-meter-II"
noise_std = 0.01

[[sensor]]
name = "damper-1-speed"
kind = "speed"
station = "damper-1"

[[sensor]]
name = "damper-2-speed"
kind = "speed"
station = "damper-2"

[[strategy]]
name = "passive"
kind = "constant"
current_a = 0.0

[[strategy]]
name = "on-off"
kind = "on-off"
speed_sensors = ["damper-1-speed", "damper-2-speed"]
high_pass_corner_hz = 5.0
low_current_a = 0.0
high_current_a = 1.5

[[scenario]]
name = "resonance"
kind = "resonant"
drive = "ideal"
duration_s = 0.1

[metrics]
record_hz = 2000.0
"""


def test_control_runs_equal_the_cli_histories(rig, cli, tmp_path):
    path = tmp_path / "loop.control.toml"
    path.write_text(CONTROL)
    cli("control", RIG, "--control", path, "--out", tmp_path / "out")
    runs = rig.control(path)
    assert [(r["strategy"], r["scenario"]) for r in runs] == [("passive", "resonance"), ("on-off", "resonance")]
    for run in runs:
        with open(tmp_path / "out" / f"run--resonance--{run['strategy']}.csv", newline="") as f:
            rows = list(csv.reader(f))
        header, rows = rows[0], rows[1:]
        column = lambda name: np.array([float(r[header.index(name)]) for r in rows])
        np.testing.assert_array_equal(run["time_s"], column("time_s"))
        for name, values in run["sensors"].items():
            np.testing.assert_array_equal(values, column(name))
        for j, damper in enumerate(rig.dampers):
            np.testing.assert_array_equal(run["setpoint_a"][j], column(f"setpoint_{damper}_a"))
            np.testing.assert_array_equal(run["current_a"][j], column(f"current_{damper}_a"))
            np.testing.assert_array_equal(run["slip_rad_s"][j], column(f"slip_{damper}_rad_s"))
    # The on-off strategy switches; the passive one holds 0 A.
    assert sum(runs[1]["switches"]) > 0 and not np.any(runs[0]["setpoint_a"])


def test_control_selection_and_errors(rig, tmp_path):
    path = tmp_path / "loop.control.toml"
    path.write_text(CONTROL)
    only = rig.control(path, strategies=["passive"])
    assert [r["strategy"] for r in only] == ["passive"]
    with pytest.raises(tordyn.InputError, match="on-off"):
        rig.control(path, strategies=["lqr"])
    bad = tmp_path / "bad.control.toml"
    bad.write_text(CONTROL.replace('kind = "on-off"', 'kind = "bang-bang"'))
    with pytest.raises(tordyn.ModelError) as caught:
        rig.control(bad)
    assert str(caught.value).startswith(f"{bad}:{caught.value.line}:{caught.value.column}: ")
