"""Type stubs of hapbrake (docs/python.md). Units: SI (m, s, N, N·m, rad, J, Hz)."""

import os
from typing import (
    Any,
    Callable,
    Dict,
    Final,
    Iterable,
    List,
    Mapping,
    Optional,
    Sequence,
    Union,
    overload,
)

import numpy as np
import numpy.typing as npt

__version__: Final[str]

#: The log's columns, in order (docs/log.md): the keys of ``Simulation.log``.
COLUMNS: Final[List[str]]

_Path = Union[str, "os.PathLike[str]"]
_SetValue = Union[str, int, float, bool, Sequence[Union[str, int, float, bool]]]
_Floats = Union[Sequence[float], npt.NDArray[np.floating[Any]]]

class ConfigError(ValueError):
    """A configuration that cannot be used: the CLI's one-line message (the key, where it
    was set, what is allowed)."""

    #: The dotted key of a value out of range (``"kinematics.l1"``), else None.
    key: Optional[str]

class RunError(RuntimeError):
    """A run that did not complete: the CLI's message."""

    #: The exit code ``hapbrake run`` would end with (docs/cli.md).
    exit_code: int
    #: The run's result (None when it did not start).
    result: Optional["RunResult"]

class EvaluationError(RuntimeError):
    """Runs of a population evaluation that could not be made."""

    #: The result; the failed runs' verdicts carry the error.
    evaluation: "Evaluation"

class Config:
    """A configuration: a TOML device description and ``--set`` overrides
    (docs/config.md lists every key with its unit)."""

    @staticmethod
    def load(
        path: Optional[_Path] = None,
        set: Union[Mapping[str, _SetValue], Sequence[str], None] = None,
    ) -> "Config":
        """Load ``path`` (None: the built-in configs/paper-2007.toml) with ``set``
        overrides, ``{"environment.rate_hz": 20}`` or ``["environment.rate_hz=20"]``.
        Raises ConfigError with the CLI's message."""
    def to_toml(self, backend: str = "sim") -> str:
        """The effective configuration, as ``hapbrake run --backend BACKEND
        --print-config`` prints it."""
    @property
    def path(self) -> Optional["os.PathLike[str]"]:
        """The file, a pathlib.Path (None: the built-in default)."""
    @property
    def sets(self) -> List[str]:
        """The overrides as ``KEY=VALUE`` arguments."""

class Simulation:
    """The result of :func:`simulate`."""

    @property
    def summary(self) -> Dict[str, Any]:
        """The metrics, equal to ``hapbrake sim --json``'s object (docs/cli.md)."""
    @property
    def log(self) -> Dict[str, np.ndarray]:
        """One array per log column (COLUMNS), one value per control tick: float32 for
        the controller's quantities, float64 for the physics and time, bool, uint64
        (``tick``), ``<U11`` (``region``); NaN where the simulator does not know a value."""
    @property
    def wall(self) -> npt.NDArray[np.float64]:
        """The wall's surface along the hand's path, (n, 2) x, y in m."""

def simulate(
    config: Optional[Config] = None,
    scenario: str = "wall-following",
    controller: Optional[str] = None,
    ve_rate: Optional[float] = None,
    duration: Optional[float] = None,
) -> Simulation:
    """Run a scenario in the simulator (``hapbrake sim``).

    scenario: "sdof-spring", "wall-following", "tilted-wall" or "curved-wall".
    controller: "basic", "indirect", "direct" or "bounded". ve_rate: Hz, dividing the
    control rate. duration: simulated s (0 < duration ≤ 3600; default the scenario's)."""

class Evaluation:
    """The result of :func:`evaluate`."""

    @property
    def summary(self) -> Dict[str, Any]:
        """Equal to ``hapbrake evaluate --json``'s object."""
    @property
    def runs(self) -> Dict[str, np.ndarray]:
        """The population table: one row per run (member × controller × VE rate), one
        array per verdict field (``gamma_bins.I.tangential_n`` …)."""
    @property
    def members(self) -> Dict[str, np.ndarray]:
        """One row per member: ``index`` and the drawn device, hand and wall values."""
    @property
    def table(self) -> str:
        """The table ``hapbrake evaluate`` prints."""

class DeviceEvaluation:
    """The result of :func:`evaluate_devices`."""

    @property
    def summary(self) -> Dict[str, Any]:
        """Equal to ``hapbrake evaluate --device … --json``'s object (``rows``: one per
        class × controller × VE rate with ``passive_pct``, ``smooth_pct``, the
        penetration's ``max_penetration_median`` / ``_p95`` in task units; ``skipped``)."""
    @property
    def runs(self) -> Dict[str, np.ndarray]:
        """One row per run (class × member × controller × VE rate): ``class``,
        ``member`` and the verdict (``min_energy_n`` J, ``passive``, ``smooth``,
        ``max_penetration`` m or rad, …)."""
    @property
    def table(self) -> str:
        """The table ``hapbrake evaluate --device`` prints."""

def evaluate_devices(
    device: str = "all",
    members: int = 200,
    seed: int = 1,
    ve_rates: Sequence[float] = (100.0, 20.0),
    controllers: Optional[Sequence[str]] = None,
    duration: float = 10.0,
) -> DeviceEvaluation:
    """Every controller on a seeded population of each device class (``hapbrake
    evaluate --device``): ``device`` a description file, a model's name
    (``rotary-1dof``, ``linear-1dof``, ``redundant-planar``, ``spatial-rrp``) or
    ``all``; ``members`` per class. ve_rates: Hz (10–100, dividing 1000). duration:
    simulated s per run (≤ 600). Runs that faulted raise EvaluationError."""

def evaluate(
    members: int = 200,
    seed: int = 1,
    ve_rates: Sequence[float] = (100.0, 20.0),
    controllers: Optional[Sequence[str]] = None,
    duration: float = 10.0,
    jobs: Optional[int] = None,
    progress: Union[None, bool, Callable[[int, int], Any]] = None,
) -> Evaluation:
    """Every controller on a seeded population of devices, hands and walls
    (``hapbrake evaluate``), on all cores with the GIL released.

    ve_rates: Hz (10–100, dividing 1000). duration: simulated s per run (≤ 600).
    progress: True for a line on stderr, or ``f(done, total)``."""

class Tick:
    """What one :meth:`Controller.step` computed (per-brake and per-axis values are
    float32 arrays)."""

    @property
    def tick(self) -> int: ...
    @property
    def torque(self) -> npt.NDArray[np.float32]:
        """The command: signed torque per brake, N·m (0 when released)."""
    @property
    def enable(self) -> bool:
        """False: the brakes are released."""
    @property
    def position(self) -> npt.NDArray[np.float32]:
        """Handle position x(k), m."""
    @property
    def velocity(self) -> npt.NDArray[np.float32]:
        """Handle velocity v(k), m/s."""
    @property
    def f_ve(self) -> npt.NDArray[np.float32]:
        """The held environment force F_ve, N."""
    @property
    def contact(self) -> bool: ...
    @property
    def ve_updated(self) -> bool: ...
    @property
    def f_vec_raw(self) -> npt.NDArray[np.float32]:
        """F_vec before α, N."""
    @property
    def f_vec(self) -> npt.NDArray[np.float32]:
        """F'_vec = α F_vec, N."""
    @property
    def tau_vec(self) -> npt.NDArray[np.float32]:
        """τ_vec per brake, N·m."""
    @property
    def tau_alpha(self) -> npt.NDArray[np.float32]:
        """α τ_vec before the limit, N·m."""
    @property
    def tau_cmd(self) -> npt.NDArray[np.float32]:
        """The commanded torque after the limit, N·m."""
    @property
    def alpha(self) -> float: ...
    @property
    def max_outward_m(self) -> float:
        """Bounded: the outward normal step its guarantee assumes, m."""
    @property
    def energy(self) -> float:
        """E(k), J."""
    @property
    def energy_n(self) -> float:
        """E_n(k), J."""
    @property
    def delta_e_n(self) -> float:
        """The predicted normal-energy change before α, J."""
    @property
    def region(self) -> str:
        """none, full, approximate or active."""
    @property
    def gamma(self) -> Optional[float]:
        """The approximation angle γ, rad."""
    @property
    def fault(self) -> Optional[str]:
        """Why the tick released the brakes."""
    def to_dict(self) -> Dict[str, Any]: ...

class Controller:
    """Core's brake controller for your own loop, built as ``hapbrake run --backend
    BACKEND`` builds it."""

    def __init__(
        self,
        config: Optional[Config] = None,
        controller: Optional[str] = None,
        backend: str = "sim",
    ) -> None: ...
    def step(self, sensors: Mapping[str, Union[_Floats, int, None]]) -> Tick:
        """One tick: sensors["q"] (rad) and ["qdot"] (rad/s) per brake, optional
        ["hand_torque"] (N·m per brake), ["hand_force"] (N per axis),
        ["timestamp_us"]."""
    def reset(self) -> None: ...
    def resync(self) -> None: ...
    @property
    def kind(self) -> str: ...
    @property
    def brakes(self) -> int: ...
    @property
    def period_s(self) -> float:
        """Control period T, s."""
    @property
    def delta_e_nd(self) -> float:
        """ΔE_nd, J."""
    @property
    def ve_divider(self) -> int: ...

@overload
def analyze(
    inputs: Mapping[str, Optional[_Floats]], config: Optional[Config] = None
) -> Dict[str, Any]: ...
@overload
def analyze(
    inputs: Iterable[Union[Mapping[str, Optional[_Floats]], str]],
    config: Optional[Config] = None,
) -> List[Dict[str, Any]]: ...

class RunResult:
    """What :func:`run` did."""

    @property
    def summary(self) -> Dict[str, Any]:
        """Equal to ``hapbrake run --json``'s object (docs/cli.md)."""
    @property
    def exit_code(self) -> int: ...
    @property
    def error(self) -> Optional[str]: ...
    @property
    def line(self) -> str: ...

def run(
    config: Optional[Config] = None,
    backend: str = "sim",
    duration: Optional[float] = None,
    controller: Optional[str] = None,
    log: Optional[_Path] = None,
    force: bool = False,
    no_rt: bool = False,
    no_spin: bool = False,
    naive_sleep: bool = False,
    lockstep: bool = False,
    device: Optional[_Path] = None,
) -> RunResult:
    """The real-time control loop (``hapbrake run``). duration: s. device: a device
    description (``--device FILE``). Ctrl-C raises KeyboardInterrupt (its ``result`` the
    RunResult) after the brakes are released."""

def read_log(path: _Path) -> Dict[str, np.ndarray]:
    """A CSV log (``run --log``, ``sim --log``) as one array per column."""
