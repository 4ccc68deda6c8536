"""Type stubs of the native module (crates/tordyn-py/src). Units: SI, frequencies in Hz."""

from os import PathLike
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

DamperValues = Union[float, Sequence[float]]

__version__: str
"""The version of the Rust crates this wheel was built from (`tordyn --version`)."""

class TordynError(Exception): ...

class ModelError(TordynError):
    """A refused model file; str(e) is `file:line:column: message` as the CLI prints it."""

    kind: str
    file: str
    line: int
    column: int
    message: str
    allowed: Optional[str]

class InputError(TordynError): ...
class NumericalError(TordynError): ...

class StateSpace:
    """x' = A x + B u, y = C x + D u; inputs N m, outputs in `output_units`."""

    @property
    def A(self) -> npt.NDArray[np.float64]: ...
    @property
    def B(self) -> npt.NDArray[np.float64]: ...
    @property
    def C(self) -> npt.NDArray[np.float64]: ...
    @property
    def D(self) -> npt.NDArray[np.float64]: ...
    @property
    def states(self) -> List[str]: ...
    @property
    def inputs(self) -> List[str]: ...
    @property
    def outputs(self) -> List[str]: ...
    @property
    def output_units(self) -> List[str]: ...

class Model:
    @staticmethod
    def from_file(path: Union[str, "PathLike[str]"]) -> "Model": ...
    @staticmethod
    def from_toml(text: str, file: str = "<string>") -> "Model": ...
    @property
    def name(self) -> str: ...
    @property
    def stations(self) -> List[str]: ...
    @property
    def sensors(self) -> List[str]: ...
    @property
    def dampers(self) -> List[str]: ...
    def passive_damping(self) -> npt.NDArray[np.float64]:
        """d of every damper at 0 A, N m s/rad."""
    def modes(
        self, model: str = "hybrid", rings: str = "free", count: int = 10
    ) -> Dict[str, Any]:
        """Keys: structural_model, rings, label, frequency_hz, damping_ratio,
        damped_frequency_hz, rigid, modal_inertia_kg_m2, shapes (count x nodes),
        node_positions_m."""
    def frf(
        self,
        frequencies_hz: Sequence[float],
        d: Optional[DamperValues] = None,
        sensor: Optional[str] = None,
        input: Optional[str] = None,
        model: str = "hybrid",
        motors: bool = False,
    ) -> npt.NDArray[np.complex128]:
        """Complex response per N m at `input`: N m (torque), rad (angle), rad/s (speed);
        motors: the asynchronous motors' linearized impedance at their operating point."""
    def frf_surface(
        self,
        frequencies_hz: Sequence[float],
        d: Sequence[float],
        sensor: Optional[str] = None,
        input: Optional[str] = None,
        model: str = "hybrid",
        motors: bool = False,
    ) -> Dict[str, npt.NDArray[np.float64]]:
        """Keys: frequency_hz, d_nms_per_rad, amplitude (len(d) x len(f))."""
    def optimize(
        self,
        band_hz: Optional[Tuple[float, float]] = None,
        sensors: Optional[Sequence[str]] = None,
        input: Optional[str] = None,
        per_damper: bool = False,
        model: str = "hybrid",
        motors: bool = False,
    ) -> Dict[str, Any]:
        """Keys: optimal_damping_nms_per_rad, min_max_frf, peak_frequency_hz, peak_sensor,
        current_a, passive_damping_nms_per_rad, passive_max_frf,
        passive_peak_frequency_hz, reduction (None: no improvement), evaluations."""
    def simulate(
        self,
        current_a: float = 0.0,
        load_frequency_hz: Optional[float] = None,
        amplitude_nm: Optional[float] = None,
        duration_s: float = 0.5,
        model: str = "modal",
        from_rest: bool = False,
        drive: Optional[str] = None,
        coupling: str = "monolithic",
    ) -> Dict[str, Any]:
        """drive "ideal" or "machines" (default: machines when the model has an
        asynchronous motor); coupling "monolithic" or "extrapolated". Keys: time_s, sensors
        (name -> array), slip_rad_s, damper_torque_nm (dampers x samples), drive_torque_nm
        (drive -> array, N m), drive, operating_speed_rpm (None: ideal), events,
        energy_relative_residual."""
    def sweep(
        self,
        frequencies_hz: Sequence[float],
        currents_a: Sequence[float] = ...,
        amplitude_nm: Optional[float] = None,
        friction: bool = True,
        model: str = "modal",
        drive: Optional[str] = None,
        coupling: str = "monolithic",
    ) -> Dict[str, Any]:
        """drive, coupling as in simulate. Keys: frequency_hz, current_a, amplitude and
        half_peak_to_peak (sensor -> currents x frequencies), drive_amplitude (drive ->
        currents x frequencies, N m), periodic (currents x frequencies), drive,
        operating_speed_rpm (None: ideal)."""
    def state_space(
        self,
        model: str = "fem",
        rings: str = "free",
        d: Optional[DamperValues] = None,
        inputs: Optional[Sequence[str]] = None,
        modes: int = 12,
        static_correction: bool = False,
    ) -> StateSpace:
        """model "fem" or "modal" (modes: lowest modes kept, rigid included);
        static_correction (modal only): the truncated modes' residual flexibility on the
        torque and angle outputs (D and C terms, no new states); d in N m s/rad."""
    def control(
        self,
        control: Union[str, "PathLike[str]"],
        strategies: Optional[Sequence[str]] = None,
        scenarios: Optional[Sequence[str]] = None,
        model: Optional[str] = None,
    ) -> List[Dict[str, Any]]:
        """One dict per run: strategy, kind, scenario, metrics_from_s, time_s, sensors,
        operating_value, setpoint_a, current_a, slip_rad_s (dampers x samples),
        sample_time_s, switches, coil_energy_j."""
