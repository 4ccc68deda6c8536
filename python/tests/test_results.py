"""Every binding against the CLI's files for the same request: the same library call, so
the numbers agree to the last digit the CLI prints (shortest round-trip decimals)."""

import csv

import numpy as np
import pytest

from conftest import RIG


def test_modes_equal_the_cli_json(rig, cli_json):
    for model, rings in [("fem", "free"), ("fem", "locked"), ("hybrid", "free")]:
        ours = rig.modes(model=model, rings=rings, count=6)
        theirs = cli_json("modes", RIG, "--model", model, "--rings", rings, "--count", 6, "--json")
        labels = [str(m["elastic_index"]) if m["elastic_index"] else f"rigid-{m['index']}"
                  for m in theirs["modes"]]
        assert ours["label"] == labels
        assert list(ours["frequency_hz"]) == [m["frequency_hz"] for m in theirs["modes"]]
        assert list(ours["modal_inertia_kg_m2"]) == [m["modal_inertia_kg_m2"] for m in theirs["modes"]]
        zeta = [np.nan if m["damping_ratio"] is None else m["damping_ratio"] for m in theirs["modes"]]
        np.testing.assert_array_equal(ours["damping_ratio"], zeta)
        np.testing.assert_array_equal(ours["shapes"], [m["shape"] for m in theirs["modes"]])
        assert list(ours["rigid"]) == [m["rigid"] for m in theirs["modes"]]


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def test_frf_surface_equals_the_cli_csv(rig, cli, tmp_path):
    for model in ["fem", "hybrid"]:
        out = tmp_path / model
        cli("frf", RIG, "--model", model, "--f", "0:60:2.5", "--d", "0:3:0.75", "--out", out)
        _, rows = read_csv(out / "frf_surface.csv")
        d = sorted({float(r[0]) for r in rows})
        f = sorted({float(r[1]) for r in rows})
        ours = rig.frf_surface(f, d, model=model)
        theirs = np.array([float(r[2]) for r in rows]).reshape(len(d), len(f))
        # The CLI writes each value as the shortest decimal that reads back as the same f64.
        np.testing.assert_array_equal(ours["amplitude"], theirs)
        # The complex FRF, point by point, has the surface's modulus (another solve order).
        for k, dk in enumerate(d):
            h = rig.frf(f, d=dk, model=model)
            np.testing.assert_allclose(np.abs(h), theirs[k], rtol=1e-9)


def test_frf_curves_equal_the_cli_csv(rig, cli, tmp_path):
    cli("frf", RIG, "--f", "0:150:5", "--d", "0:2:1", "--curves", "0.4,1.3", "--out", tmp_path)
    header, rows = read_csv(tmp_path / "frf_curves.csv")
    f = [float(r[0]) for r in rows]
    for col, name in enumerate(header[1:], start=1):
        d = float(name.removeprefix("amplitude_at_d_"))
        theirs = np.array([float(r[col]) for r in rows])
        ours = rig.frf_surface(f, [d])["amplitude"][0]
        np.testing.assert_array_equal(ours, theirs)


def test_optimize_equals_the_cli_json(rig, cli_json):
    ours = rig.optimize()
    theirs = cli_json("optimize", RIG, "--json")
    assert ours["optimal_damping_nms_per_rad"][0] == theirs["optimal_damping_nms_per_rad"]
    assert ours["min_max_frf"] == theirs["min_max_frf"]
    assert ours["peak_frequency_hz"] == theirs["peak_frequency_hz"]
    assert ours["peak_sensor"] == theirs["peak_sensor"]
    assert ours["passive_max_frf"] == theirs["passive_max_frf"]
    assert ours["reduction"] == theirs["reduction"]
    assert ours["evaluations"] == theirs["evaluations"]
    assert ours["current_a"][0] == theirs["current_a"]


def test_simulate_equals_the_cli_csv(rig, cli, tmp_path):
    cli("simulate", RIG, "--current", "0,1", "--duration", 0.1, "--drive", "ideal", "--out", tmp_path)
    header, rows = read_csv(tmp_path / "simulate.csv")
    for current in [0.0, 1.0]:
        run = [r for r in rows if float(r[0]) == current]
        ours = rig.simulate(current_a=current, duration_s=0.1, drive="ideal")
        np.testing.assert_array_equal(ours["time_s"], [float(r[1]) for r in run])
        for col, name in enumerate(header[2:], start=2):
            theirs = np.array([float(r[col]) for r in run])
            if name in ours["sensors"]:
                np.testing.assert_array_equal(ours["sensors"][name], theirs)
            elif name.startswith("slip_"):
                j = rig.dampers.index(name.removeprefix("slip_").removesuffix("_rad_s"))
                np.testing.assert_array_equal(ours["slip_rad_s"][j], theirs)
            elif name.startswith("torque_"):
                j = rig.dampers.index(name.removeprefix("torque_").removesuffix("_nm"))
                np.testing.assert_array_equal(ours["damper_torque_nm"][j], theirs)
            else:
                pytest.fail(f"column {name} has no binding")


def test_sweep_equals_the_cli_json(rig, cli_json):
    theirs = cli_json("sweep", RIG, "--json", "--f", "20:40:10", "--currents", "0,1", "--drive", "ideal")
    ours = rig.sweep([20.0, 30.0, 40.0], currents_a=[0.0, 1.0], drive="ideal")
    assert len(theirs["curves"]) == 2 * len(rig.sensors)
    for curve in theirs["curves"]:
        row = list(ours["current_a"]).index(curve["current_a"])
        unit = next(k for k in curve if k.startswith("amplitude_")).removeprefix("amplitude_")
        assert list(ours["frequency_hz"]) == curve["frequency_hz"]
        assert list(ours["amplitude"][curve["sensor"]][row]) == curve[f"amplitude_{unit}"]
        assert list(ours["half_peak_to_peak"][curve["sensor"]][row]) == curve[f"half_peak_to_peak_{unit}"]
        assert list(ours["periodic"][row]) == curve["periodic"]


@pytest.mark.parametrize("name", ["ship-propulsion.toml", "micro-torsion-rig.toml", "den-hartog.toml"])
def test_optimize_searches_the_dampers_whole_range_as_the_cli(cli_json, name):
    # The gallery's optima lie above 1e3 (ship) and below 1e-3 N m s/rad (micro rig); Den
    # Hartog's passive peak is unbounded. The binding searches the range the characteristic
    # admits, as the CLI does, not a fixed 1e-3..1e3.
    import tordyn

    path = RIG.parent / name
    ours = tordyn.Model.from_toml(path.read_text()).optimize()
    theirs = cli_json("optimize", path, "--json")
    assert ours["optimal_damping_nms_per_rad"][0] == theirs["optimal_damping_nms_per_rad"]
    assert ours["min_max_frf"] == theirs["min_max_frf"]
    assert ours["realizable"] == theirs["realizable"]
    assert ours["passive_unbounded"] == theirs["passive_unbounded"]
    if theirs["passive_unbounded"]:
        assert theirs["passive_max_frf"] is None and ours["reduction"] is None
    else:
        assert ours["passive_max_frf"] == theirs["passive_max_frf"]
