"""tordyn: torsional vibration of drive trains with magneto-rheological rotary dampers.

The Python face of the Rust library tordyn-core (the same computations as the `tordyn`
command line). SI units throughout (rad, rad/s, N m, kg m^2, N m s/rad), frequencies in Hz.

    import tordyn
    model = tordyn.Model.from_file("examples/lab-rig.toml")
    h = model.frf([10.0, 50.0], d=1.2)        # complex, N m / N m at torque-meter-I
    modes = model.modes(count=6)              # dict of numpy arrays
"""

from ._tordyn import (
    __version__,
    InputError,
    Model,
    ModelError,
    NumericalError,
    StateSpace,
    TordynError,
)

__all__ = [
    "__version__",
    "InputError",
    "Model",
    "ModelError",
    "NumericalError",
    "StateSpace",
    "TordynError",
]
