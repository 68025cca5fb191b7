# Types of the native module cdpr_aan._core, with the units of every quantity (SI: m, rad,
# kg, N, N m, s). The Rust source (crates/cdpr-py/src) carries the same docstrings.
import os
from typing import Any, Sequence, final

from typing_extensions import Self

import numpy as np
from numpy.typing import ArrayLike, NDArray

__version__: str
__all__ = [
    "__version__",
    "ControlLoop",
    "Controller",
    "PeriodReport",
    "Robot",
    "Scenario",
    "Stepper",
    "VecStepper",
    "benchmark",
    "simulate",
    "simulate_many",
    "sweep",
    "timeseries_columns",
    "_controller_from_state",
]

@final
class Robot:
    """A planar cable-driven parallel robot (4 to 8 cables), SI units."""

    @staticmethod
    def paper() -> Robot:
        """The robot of the paper (4 cables, 6 kg body)."""
    @staticmethod
    def load(path: str | os.PathLike[str]) -> Robot:
        """A robot from its TOML file."""
    @staticmethod
    def from_toml(text: str) -> Robot:
        """A robot from TOML text (never a path: use ``load``)."""
    def to_toml(self) -> str:
        """The robot as commented TOML (reads back exactly)."""
    @property
    def cables(self) -> int:
        """Number of cables."""
    @property
    def tension_limits(self) -> tuple[float, float]:
        """``(tau_min, tau_max)`` in N."""
    @property
    def mass(self) -> float:
        """Body mass (kg)."""
    def kinematics(self, poses: ArrayLike, jacobians: bool = True) -> dict[str, Any]:
        """Kinematics at each row x, y, phi (m, m, rad) of ``poses`` (``(k, 3)``, or one
        ``(3,)`` pose for one result): ``lengths`` ``(k, N)`` (m), ``jacobians``
        ``(k, N, 3)`` (``l_dot = J q_dot``) and ``closure_margin`` ``(k,)`` (tension
        factor; <= 0 outside the wrench-closure workspace). Non-finite rows are NaN."""
    def tensions(self, poses: ArrayLike, wrenches: ArrayLike, method: str = "bounded") -> NDArray[np.float64]:
        """Tensions ``(k, N)`` (N) with which the cables apply each row of ``wrenches``
        (N, N, N m) at each row of ``poses`` (``(k, 3)``, or one ``(3,)`` of each for
        ``(N,)``), within the tension limits; NaN rows where none is admissible.
        ``method``: ``"bounded"`` or ``"paper"`` (eq. (9), 4 cables)."""
    def __reduce__(self) -> tuple[Any, ...]: ...

@final
class Controller:
    """One control law alone, for a lab's own loop: the AAN (eq. (10)) or PD-type (eq. (23))
    law, or ``adaptive``, ``error_learning``, ``path_tunnel``, ``weight_support``,
    ``force_field``, ``minimal_aan`` (docs/laws.md; each law's settings in a dict of its
    own, e.g. ``{"law": "path_tunnel", "path_tunnel": {"width": 0.05}}``)."""

    def __new__(cls, config: dict[str, Any] | None = None) -> Self:
        """A controller from the keys of a scenario's ``[controller]`` section (the paper's
        Table 1 and the 5 ms e_ddot filter for any key left out)."""
    def step(
        self,
        dt: float,
        pose: ArrayLike,
        twist: ArrayLike,
        desired: ArrayLike,
    ) -> NDArray[np.float64]:
        """One period of ``dt`` s: ``pose`` (m, m, rad) and ``twist`` (m/s, m/s, rad/s)
        measured, ``desired`` the rows q_d, q_d_dot, q_d_ddot. Returns ``tau0`` (N, N,
        N m); the cables apply ``-tau0``."""
    def set_path(self, poses: ArrayLike) -> None:
        """One cycle of the desired path, rows (x, y, phi) (m, m, rad) at evenly spaced
        times (8 to 100000), for ``adaptive``, ``error_learning`` and ``path_tunnel``."""
    def set_gravity_wrench(self, gravity: ArrayLike) -> None:
        """The body's gravity wrench ``G`` (N, N, N m) the laws beyond the paper's support."""
    @property
    def f_hat(self) -> NDArray[np.float64]:
        """The network term ``f_hat`` (N, N, N m) of the last step."""
    @property
    def weights(self) -> NDArray[np.float64]:
        """The weights ``W``, ``(L, 3)``; assigning restores them (projected onto
        ``|W|_F <= W_max``)."""
    @weights.setter
    def weights(self, value: ArrayLike) -> None: ...
    @property
    def neurons(self) -> int:
        """Number of neurons ``L``."""
    @property
    def command_bound(self) -> tuple[float, float, float] | None:
        """The Remark 5 bound on ``|tau0_i|`` (N, N, N m); ``None`` for the PD-type law."""
    def reset_history(self) -> None:
        """Forgets the previous step (the next ``e_ddot`` is 0); keeps the weights."""
    def __reduce__(self) -> tuple[Any, ...]: ...

def _controller_from_state(
    config: str, weights: list[list[float]], previous: list[float] | None, filtered: list[float]
) -> Controller: ...

@final
class Scenario:
    """A simulation description: a built-in (``sim1``, ``sim2``, ``sim3``) or a TOML file."""

    @staticmethod
    def load(name_or_path: str | os.PathLike[str]) -> Scenario:
        """A built-in name or the path of a TOML scenario file (paths inside it are
        relative to it)."""
    @staticmethod
    def from_toml(text: str, base_dir: str | os.PathLike[str] | None = None) -> Scenario:
        """A scenario from TOML text (never a path: use ``load``); relative paths in it
        are resolved against ``base_dir`` (default the current folder)."""
    def with_values(self, values: dict[str, Any]) -> Scenario:
        """A copy with dotted keys set (numbers, numpy scalars, booleans, strings, lists or
        arrays), validated as a whole; the error names the key."""
    def to_toml(self) -> str:
        """Every key as TOML, with every file it names as an absolute path."""
    @property
    def name(self) -> str:
        """Its name."""
    @property
    def cycles(self) -> int:
        """Its number of gait cycles."""
    def initial_weights(self) -> NDArray[np.float64]:
        """The weights it starts from, ``(L, 3)`` (a built-in's ``scenario:NAME`` run once
        per process)."""
    def __reduce__(self) -> tuple[Any, ...]: ...
    def __eq__(self, other: object, /) -> bool: ...

@final
class PeriodReport:
    """What one control period did."""

    @property
    def state(self) -> str:
        """The supervisor's state after the period: ready, running, degraded, holding."""
    @property
    def tripped(self) -> str | None:
        """The fault that tripped in this period."""
    @property
    def error(self) -> str | None:
        """The law's or the distribution's error in this period."""
    @property
    def controlled(self) -> bool:
        """Whether the law's command was sent."""
    @property
    def saturated(self) -> bool:
        """A tension was clamped at a limit."""
    @property
    def rate_limited(self) -> bool:
        """The tension rate limit acted."""
    @property
    def failed_cables(self) -> list[int]:
        """Cables (1-based) left out of the allocation."""
    @property
    def hold_feasible(self) -> bool:
        """Whether the hold found admissible tensions."""
    @property
    def measurement_age(self) -> float | None:
        """Age of the measurement (s)."""
    @property
    def closure_margin(self) -> float | None:
        """Tension factor of the measured pose (<= 0 outside the workspace)."""
    @property
    def tau0(self) -> list[float]:
        """The law's command (N, N, N m); the cables apply ``-tau0``."""
    @property
    def f_hat(self) -> list[float]:
        """The network's part (N, N, N m)."""

@final
class ControlLoop:
    """A scenario's whole control period (supervisor, law, distribution, rate limit or
    hold) for a lab's own loop; starts in ``ready`` until ``start``."""

    def __new__(cls, scenario: Scenario, initial_weights: ArrayLike | None = None) -> Self: ...
    def step(
        self,
        time: float,
        dt: float,
        pose: ArrayLike | None,
        twist: ArrayLike | None,
        desired: ArrayLike,
        measured_tensions: Sequence[float] | None = None,
        valid_at: float | None = None,
    ) -> tuple[NDArray[np.float64], PeriodReport]:
        """One period at ``time`` (s) of ``dt`` (s): the measured ``pose`` (m, m, rad) and
        ``twist`` (m/s, m/s, rad/s), or ``pose=None`` without a measurement; ``desired``
        the rows q_d, q_d_dot, q_d_ddot; ``measured_tensions`` (N). Returns the tensions to
        send ``(N,)`` (N) and the report."""
    def start(self, time: float) -> None:
        """Ready to running at ``time`` (s)."""
    def resume(self, time: float) -> None:
        """Degraded or holding back to running (an operator's decision)."""
    def request_hold(self, time: float) -> None:
        """Running to holding."""
    def reset(self) -> None:
        """Back to ready; the weights are kept."""
    def declare_failed(self, cable: int) -> None:
        """Leaves cable ``cable`` (1-based) out of the allocation."""
    def set_assist(self, assist: ArrayLike) -> None:
        """An assistance wrench (N, N, N m) added to ``tau0`` from the next period."""
    @property
    def state(self) -> str:
        """The supervisor's state."""
    @property
    def cables(self) -> int:
        """Number of cables."""
    @property
    def weights(self) -> NDArray[np.float64]:
        """The controller's weights ``W``, ``(L, 3)``."""

@final
class Stepper:
    """A scenario's simulation advanced a few control periods at a time."""

    def __new__(cls, scenario: Scenario, initial_weights: ArrayLike | None = None) -> Self: ...
    def advance(self, periods: int, assist: Sequence[float]) -> dict[str, Any]:
        """Advances ``periods`` periods with ``assist`` (N, N, N m) added to ``tau0``:
        ``t`` (s), ``error``, ``error_rate``, ``tau0``, ``effort`` (N s),
        ``error_integral`` (m s), ``state``, ``holding``, ``reason``."""
    @property
    def command_bound(self) -> tuple[float, float, float] | None:
        """The Remark 5 bound (N, N, N m)."""
    @property
    def period(self) -> float:
        """The gait-cycle period (s)."""
    @property
    def dt(self) -> float:
        """The control period (s)."""

@final
class VecStepper:
    """K simulations of a scenario advanced together in Rust, in parallel."""

    def __new__(cls, scenario: Scenario, num_envs: int, initial_weights: ArrayLike | None = None) -> Self: ...
    def reset(self, index: int, ability: float, seed: int) -> None:
        """Restarts simulation ``index`` with subject ability ``ability`` (0 to 1) and fault seed."""
    def advance(self, periods: int, assist: ArrayLike, active: Sequence[bool] | None = None) -> dict[str, Any]:
        """Advances every active simulation ``periods`` periods with its row of ``assist``
        (``(K, 3)``, N, N, N m): arrays ``t``, ``error``, ``error_rate``, ``tau0``,
        ``effort`` (N s), ``error_integral`` (m s), ``state`` (codes), list ``reason``."""
    def advance_one(self, index: int, periods: int, assist: Sequence[float]) -> dict[str, Any]:
        """Advances simulation ``index`` alone (the dict of ``Stepper.advance``)."""
    @property
    def num_envs(self) -> int: ...
    @property
    def command_bound(self) -> tuple[float, float, float] | None:
        """The Remark 5 bound (N, N, N m)."""
    @property
    def period(self) -> float:
        """The gait-cycle period (s)."""
    @property
    def dt(self) -> float:
        """The control period (s)."""
    @property
    def mass(self) -> float:
        """The body's mass (kg)."""

def simulate(
    scenario: Scenario,
    cycles: int | None = None,
    seed: int | None = None,
    timeseries: bool = True,
    record_every: int = 1,
    initial_weights: ArrayLike | None = None,
) -> dict[str, Any]: ...
def simulate_many(
    scenarios: list[Scenario],
    cycles: int | None = None,
    jobs: int | None = None,
    initial_weights: Any = None,
) -> list[Any]: ...
def sweep(
    scenario: Scenario, params: list[str], compare_law: bool = False, cycles: int | None = None
) -> list[dict[str, Any]]: ...
def timeseries_columns(cables: int) -> list[tuple[str, str, str]]: ...
def benchmark(
    laws: list[str] | None = None,
    abilities: list[float] | None = None,
    subjects: list[str] | None = None,
    recording: str | None = None,
    seeds: list[int] | None = None,
    cycles: int = 5,
    jobs: int | None = None,
) -> dict[str, Any]: ...
