"""The exported state space: the CLI's .npz, .mat and .json files against `model.frf` and
`model.state_space`, and the refusals of `tordyn export`."""

import json

import numpy as np
import pytest
import scipy.io
import scipy.signal

from conftest import RIG

# Off the poles, from far below the first mode (the free train's FEM export is in twist
# coordinates, so its rigid rotation does not round the twist: crates/tordyn-core/tests/
# state_space_export.rs) to above the second.
FREQUENCIES_HZ = [0.7, 5.0, 23.3, 41.9, 63.1, 97.7, 148.0]
D = [1.2, 0.8]


def load(path):
    if path.suffix == ".npz":
        z = np.load(path)
        return {k: z[k] for k in z.files}
    if path.suffix == ".mat":
        m = scipy.io.loadmat(path)
        out = {k: v for k, v in m.items() if not k.startswith("__")}
        for k in ["states", "inputs", "outputs", "output_units", "written_by", "rings"]:
            out[k] = np.array([s.rstrip() for s in out[k]])
        return out
    j = json.loads(path.read_text())
    return {k: np.array(v) for k, v in j.items()}


def direct_response(sys, w):
    """C (jw I - A)^-1 B + D, every output and input."""
    a = np.asarray(sys["A"], dtype=float)
    return sys["C"] @ np.linalg.solve(1j * w * np.eye(len(a)) - a, sys["B"]) + sys["D"]


@pytest.fixture(scope="module")
def exported(cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("export")
    files = {}
    for fmt in ["npz", "mat", "json"]:
        files[fmt] = out / f"rig.{fmt}"
        cli("export", RIG, "--state-space", "--format", fmt, "--out", files[fmt],
            "--d", ",".join(map(str, D)), "--input", "brake", "--input", "motor")
    return files


@pytest.mark.parametrize("fmt", ["npz", "mat", "json"])
def test_cli_file_response_equals_model_frf(rig, exported, fmt):
    sys = load(exported[fmt])
    assert str(np.atleast_1d(sys["written_by"])[0]) == "tordyn export"
    inputs = [str(s) for s in sys["inputs"]]
    outputs = [str(s) for s in sys["outputs"]]
    assert inputs == ["torque:brake", "torque:motor", "damper:MR-damper-1", "damper:MR-damper-2"]
    assert outputs[: len(rig.sensors)] == rig.sensors
    worst = 0.0
    for station in ["brake", "motor"]:
        col = inputs.index(f"torque:{station}")
        for sensor in rig.sensors:
            h = rig.frf(FREQUENCIES_HZ, d=D, sensor=sensor, input=station, model="fem")
            g = np.array([direct_response(sys, 2 * np.pi * f)[outputs.index(sensor), col]
                          for f in FREQUENCIES_HZ])
            worst = max(worst, np.max(np.abs(g - h) / np.abs(h)))
    print(f"{fmt}: worst relative difference to model.frf {worst:.2e}")
    # Reason: the same FEM equations solved two ways (dense LU here, series form in frf).
    assert worst <= 1e-9


def test_the_three_files_and_model_state_space_hold_the_same_system(rig, exported):
    ss = rig.state_space(d=D, inputs=["brake", "motor"])
    for fmt, path in exported.items():
        sys = load(path)
        for name in "ABCD":
            np.testing.assert_array_equal(np.asarray(sys[name], dtype=float), getattr(ss, name),
                                          err_msg=f"{fmt} {name}")
        assert [str(s) for s in sys["states"]] == ss.states
        assert [str(s) for s in sys["output_units"]] == ss.output_units


# scipy converts the system to a transfer function on the way and warns about its
# coefficients; the response it returns is what is checked.
@pytest.mark.filterwarnings("ignore::scipy.signal.BadCoefficients")
def test_scipy_freqresp_of_the_modal_export(rig, cli, tmp_path):
    path = tmp_path / "modal.npz"
    cli("export", RIG, "--state-space", "--model", "modal", "--modes", 6, "--out", path,
        "--d", "1.2", "--input", "brake")
    sys = load(path)
    ss = rig.state_space(model="modal", modes=6, d=1.2, inputs=["brake"])
    for name in "ABCD":
        np.testing.assert_array_equal(sys[name], getattr(ss, name))
    row = [str(s) for s in sys["outputs"]].index("torque-meter-I")
    w = 2 * np.pi * np.array(FREQUENCIES_HZ)
    siso = scipy.signal.StateSpace(sys["A"], sys["B"][:, :1], sys["C"][row:row + 1], sys["D"][row:row + 1, :1])
    _, h = scipy.signal.freqresp(siso, w)
    direct = np.array([direct_response(sys, wk)[row, 0] for wk in w])
    err = np.max(np.abs(h - direct) / np.abs(direct))
    print(f"scipy.signal.freqresp against C (jwI - A)^-1 B: {err:.2e}")
    # Reason: scipy goes through zeros, poles and gain of a 14-state system; 1e-9 is what
    # that conversion keeps on this well-separated spectrum.
    assert err <= 1e-9
    # Its eigenvalues: the damped modes of the modal model (one double zero for the rigid
    # mode, the rings' real poles, and conjugate pairs).
    eig = np.linalg.eigvals(sys["A"])
    assert np.all(eig.real <= 1e-9 * np.abs(eig).max())


def test_export_refuses_a_user_file_and_an_unknown_format(cli, tmp_path):
    user = tmp_path / "notes.json"
    user.write_text('{"my": "notes"}')
    done = cli("export", RIG, "--state-space", "--out", user, check=False)
    assert done.returncode == 2 and "not written by tordyn export" in done.stderr
    assert user.read_text() == '{"my": "notes"}'
    done = cli("export", RIG, "--state-space", "--format", "xlsx", "--out", tmp_path / "a", check=False)
    assert done.returncode == 2 and "xlsx" in done.stderr
    done = cli("export", RIG, "--state-space", "--out", tmp_path / "a.txt", check=False)
    assert done.returncode == 2 and "--format" in done.stderr
    # A file tordyn wrote is replaced by the next export.
    ours = tmp_path / "ss.mat"
    cli("export", RIG, "--state-space", "--out", ours)
    cli("export", RIG, "--state-space", "--out", ours, "--rings", "locked")
    assert "locked" in [s.rstrip() for s in scipy.io.loadmat(ours)["rings"]]


def test_static_correction_from_the_cli_and_python_brings_the_low_band_to_the_exact_frf(
        rig, cli, tmp_path):
    path = tmp_path / "corrected.npz"
    cli("export", RIG, "--state-space", "--model", "modal", "--modes", 4, "--static-correction",
        "--out", path, "--d", "1.2", "--input", "brake")
    sys = load(path)
    assert str(np.atleast_1d(sys["structural_model"])[0]) == "modal+static-correction"
    corrected = rig.state_space(model="modal", modes=4, d=1.2, inputs=["brake"],
                                static_correction=True)
    plain = rig.state_space(model="modal", modes=4, d=1.2, inputs=["brake"])
    for name in "ABCD":
        np.testing.assert_array_equal(sys[name], getattr(corrected, name))
    np.testing.assert_array_equal(corrected.A, plain.A)
    outputs = corrected.outputs
    low_hz = [0.5, 2.0, 10.0]
    errors = {}
    for label, ss in [("plain", plain), ("corrected", corrected)]:
        m = {n: getattr(ss, n) for n in "ABCD"}
        worst = 0.0
        for sensor in ["torque-meter-I", "torque-meter-II", "mid-train"]:
            exact = rig.frf(low_hz, d=1.2, sensor=sensor, input="brake", model="hybrid")
            got = np.array([direct_response(m, 2 * np.pi * f)[outputs.index(sensor), 0]
                            for f in low_hz])
            worst = max(worst, np.max(np.abs(got - exact) / np.abs(exact)))
        errors[label] = worst
    print(f"4 modes, 0.5-10 Hz against the exact hybrid frf: {errors}")
    # Reason: crates/tordyn-core/tests/state_space_static_correction.rs measures 0.63 and
    # 5.6e-4 on 0.5-20 Hz with both station inputs; the brake alone is no worse.
    assert errors["plain"] > 0.1 and errors["corrected"] < 1e-3
    done = cli("export", RIG, "--state-space", "--static-correction", "--out",
               tmp_path / "fem.npz", check=False)
    assert done.returncode == 2 and "--model modal" in done.stderr
    with pytest.raises(ValueError, match="modal"):
        rig.state_space(static_correction=True)
