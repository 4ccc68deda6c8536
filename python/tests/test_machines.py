"""The machines in the loop from Python (`drive=`, `coupling=`, `motors=`) against the CLI's
files for the same request: the same library calls, so the numbers agree to the last digit
the CLI prints (shortest round-trip decimals)."""

import numpy as np
import pytest

import tordyn
from conftest import RIG
from test_results import read_csv


def test_simulate_with_the_machines_equals_the_cli_csv(rig, cli, tmp_path):
    cli("simulate", RIG, "--current", "0.5", "--duration", 0.05, "--drive", "machines",
        "--out", tmp_path)
    header, rows = read_csv(tmp_path / "simulate.csv")
    # The CLI's default drive is the machines for a model with an asynchronous motor: so is
    # Python's.
    ours = rig.simulate(current_a=0.5, duration_s=0.05)
    assert ours["drive"] == "machines"
    assert 1400.0 < ours["operating_speed_rpm"] < 1500.0
    np.testing.assert_array_equal(ours["time_s"], [float(r[1]) for r in rows])
    assert sorted(ours["drive_torque_nm"]) == ["brake", "drive"]
    for col, name in enumerate(header[2:], start=2):
        theirs = np.array([float(r[col]) for r in rows])
        if name in ours["sensors"]:
            got = ours["sensors"][name]
        elif name.startswith("drive_torque_"):
            got = ours["drive_torque_nm"][name.removeprefix("drive_torque_").removesuffix("_nm")]
        elif name.startswith("slip_"):
            got = ours["slip_rad_s"][rig.dampers.index(name[5:].removesuffix("_rad_s"))]
        elif name.startswith("torque_"):
            got = ours["damper_torque_nm"][rig.dampers.index(name[7:].removesuffix("_nm"))]
        else:
            pytest.fail(f"column {name} has no binding")
        np.testing.assert_array_equal(got, theirs, err_msg=name)
    # The machines carry the mean load: the motor's torque sits near the brake's 10 N m.
    assert abs(np.mean(ours["drive_torque_nm"]["drive"]) - 10.0) < 2.0


def test_sweep_with_the_machines_equals_the_cli_json(rig, cli_json):
    theirs = cli_json("sweep", RIG, "--json", "--f", "20:30:10", "--currents", "0",
                      "--drive", "machines", "--coupling", "extrapolated")
    ours = rig.sweep([20.0, 30.0], currents_a=[0.0], drive="machines", coupling="extrapolated")
    assert ours["drive"] == theirs["drive"] == "machines"
    assert ours["operating_speed_rpm"] == theirs["operating_point"]["speed_rpm"]
    for curve in theirs["curves"]:
        unit = next(k for k in curve if k.startswith("amplitude_")).removeprefix("amplitude_")
        assert list(ours["amplitude"][curve["sensor"]][0]) == curve[f"amplitude_{unit}"]
        assert list(ours["half_peak_to_peak"][curve["sensor"]][0]) == curve[f"half_peak_to_peak_{unit}"]
        assert list(ours["periodic"][0]) == curve["periodic"]
    assert sorted(ours["drive_amplitude"]) == ["brake", "drive"]
    assert np.all(np.isfinite(ours["drive_amplitude"]["drive"]))


def test_frf_surface_with_the_motors_equals_the_cli_csv(rig, cli, tmp_path):
    cli("frf", RIG, "--model", "fem", "--motors", "--f", "0:60:5", "--d", "0:3:1.5",
        "--out", tmp_path)
    _, rows = read_csv(tmp_path / "frf_surface.csv")
    d = sorted({float(r[0]) for r in rows})
    f = sorted({float(r[1]) for r in rows})
    theirs = np.array([float(r[2]) for r in rows]).reshape(len(d), len(f))
    ours = rig.frf_surface(f, d, model="fem", motors=True)
    np.testing.assert_array_equal(ours["amplitude"], theirs)
    for k, dk in enumerate(d):
        np.testing.assert_allclose(np.abs(rig.frf(f, d=dk, model="fem", motors=True)), theirs[k], rtol=1e-9)
    # Below 3 Hz the motor holds the train: the response differs from the ideal drive's.
    ideal = np.abs(rig.frf([1.0], d=1.5))[0]
    held = np.abs(rig.frf([1.0], d=1.5, motors=True))[0]
    assert abs(held - ideal) > 0.1 * ideal


def test_optimize_with_the_motors_equals_the_cli_json(rig, cli_json):
    theirs = cli_json("optimize", RIG, "--motors", "--json")
    ours = rig.optimize(motors=True)
    assert theirs["motors"] is True
    assert ours["optimal_damping_nms_per_rad"][0] == theirs["optimal_damping_nms_per_rad"]
    for key in ["min_max_frf", "peak_frequency_hz", "peak_sensor", "passive_max_frf",
                "reduction", "evaluations"]:
        assert ours[key] == theirs[key], key
    assert ours["current_a"][0] == theirs["current_a"]


def test_machines_on_a_train_without_a_motor_and_bad_names_are_refused():
    text = (RIG.parent / "three-disk.toml").read_text()
    three = tordyn.Model.from_toml(text)
    with pytest.raises(tordyn.InputError, match="asynchronous"):
        three.simulate(drive="machines", duration_s=0.05)
    with pytest.raises(tordyn.InputError, match="asynchronous"):
        three.frf([10.0], motors=True)
    with pytest.raises(ValueError, match="ideal"):
        three.sweep([10.0], drive="motor")
    with pytest.raises(ValueError, match="monolithic"):
        three.simulate(coupling="split")
    # Without a motor the default drive is the ideal one.
    assert three.simulate(duration_s=0.05)["drive"] == "ideal"
