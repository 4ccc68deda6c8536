"""Model loading, errors and argument checking of the bindings."""

import pytest

import tordyn
from conftest import RIG


def test_from_file_and_from_toml_give_the_same_model(rig):
    same = tordyn.Model.from_toml(RIG.read_text(), file=str(RIG))
    assert same.stations == rig.stations
    assert same.sensors == rig.sensors
    assert same.dampers == rig.dampers
    assert rig.name == "lab-rig"
    assert len(rig.passive_damping()) == len(rig.dampers)


@pytest.mark.parametrize(
    "text, kind",
    [
        ('[[station]]\nname = 3\n', "wrong_type"),
        ('[[station]]\nname = "a"\ncolour = "red"\n', "unknown_key"),
        ("[[station]\n", "syntax"),
    ],
)
def test_model_errors_carry_the_cli_message_line_and_column(tmp_path, cli, text, kind):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(tordyn.ModelError) as caught:
        tordyn.Model.from_file(path)
    e = caught.value
    assert e.kind == kind
    assert isinstance(e, tordyn.TordynError)
    assert str(e).startswith(f"{path}:{e.line}:{e.column}: ")
    assert e.file == str(path) and e.line >= 1 and e.column >= 1
    # The same message as the CLI prints for the same file (exit code 2).
    done = cli("check", path, check=False)
    assert done.returncode == 2
    assert str(e) in done.stderr
    with pytest.raises(tordyn.ModelError) as from_text:
        tordyn.Model.from_toml(text, file="inline.toml")
    assert str(from_text.value).startswith(f"inline.toml:{e.line}:{e.column}: ")


def test_missing_file_is_an_oserror(tmp_path):
    with pytest.raises(OSError):
        tordyn.Model.from_file(tmp_path / "none.toml")


@pytest.mark.parametrize(
    "call",
    [
        lambda m: m.frf("10 Hz"),
        lambda m: m.frf([10.0], d="high"),
        lambda m: m.modes(count="six"),
        lambda m: m.frf_surface([10.0], d=None),
        lambda m: m.optimize(band_hz=5),
        lambda m: m.state_space(inputs=3),
        lambda m: tordyn.Model.from_toml(42),
    ],
)
def test_a_bad_argument_type_raises_type_error(rig, call):
    with pytest.raises(TypeError):
        call(rig)


@pytest.mark.parametrize(
    "call, error, words",
    [
        (lambda m: m.frf([10.0], sensor="nowhere"), tordyn.InputError, "torque-meter-I"),
        (lambda m: m.frf([10.0], input="nowhere"), tordyn.InputError, "brake"),
        (lambda m: m.frf([10.0], d=[1.0, 2.0, 3.0]), ValueError, "2 dampers"),
        (lambda m: m.frf([10.0], d=-1.0), ValueError, ">= 0"),
        (lambda m: m.frf([float("nan")]), ValueError, "finite"),
        (lambda m: m.frf([10.0], model="spectral"), ValueError, "fem"),
        (lambda m: m.modes(rings="loose"), ValueError, "locked"),
        (lambda m: m.modes(count=0), ValueError, "1 to 1000"),
        (lambda m: m.state_space(model="modal", rings="locked"), tordyn.InputError, "FEM"),
        (lambda m: m.simulate(duration_s=-1.0), ValueError, "duration_s"),
    ],
)
def test_bad_values_raise_with_what_is_allowed(rig, call, error, words):
    with pytest.raises(error) as caught:
        call(rig)
    assert words in str(caught.value)


def test_the_version_is_the_command_lines(cli):
    # Issue 33 item 4: tordyn.__version__, the same as `tordyn --version`.
    import tordyn

    assert cli("--version").stdout.split() == ["tordyn", tordyn.__version__]
