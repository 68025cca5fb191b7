"""cdpr_aan: cable-driven parallel robots for rehabilitation, from Python.

The robot model, the bounded assist-as-needed controller of Jabbari Asl & Yoon, the
simulator and its studies, over the same Rust code as the ``cdpr-aan`` command. Arrays are
numpy float64 and every quantity is in SI units (m, rad, kg, N, N m, s). See docs/python.md.

>>> import cdpr_aan as c
>>> run = c.simulate(c.Scenario.load("sim1"))
>>> run.summary["cycles"][-1]["rms_position_error_m"]  # doctest: +SKIP
"""

from __future__ import annotations

import json
import os
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

from . import _core
from ._core import ControlLoop, Controller, PeriodReport, Robot, Scenario, Stepper, VecStepper
from .errors import ConfigError, Error, FileError, SimulationError

__version__: str = _core.__version__

__all__ = [
    "ControlLoop",
    "Controller",
    "ConfigError",
    "Error",
    "FileError",
    "PeriodReport",
    "Robot",
    "Run",
    "Scenario",
    "SimulationError",
    "Stepper",
    "VecStepper",
    "benchmark",
    "simulate",
    "simulate_many",
    "sweep",
    "timeseries_columns",
]

_STATES = np.array(["ready", "running", "degraded", "holding"])


class Run:
    """The result of one run.

    - ``summary``: a dict with the keys of summary.json (``cycles``, ``supervisor``, ...);
    - ``cycles``: the per-cycle metrics as a dict of arrays (one entry per cycle);
    - ``timeseries``: a dict of numpy arrays with the columns of timeseries.csv
      (``supervisor`` is an array of state names), or ``None`` if not recorded;
    - ``final_weights``: the weights W at the end, ``(L, 3)``;
    - ``complete``: whether every cycle ran (a run that did not raises ``SimulationError``
      unless asked with ``on_error="return"``).
    """

    def __init__(self, raw: Mapping[str, Any]):
        self.summary: dict[str, Any] = json.loads(raw["summary_json"])
        self.final_weights: np.ndarray = np.asarray(raw["final_weights"], dtype=np.float64)
        ts = raw.get("timeseries")
        if ts is not None:
            ts = dict(ts)
            ts["supervisor"] = _STATES[np.asarray(ts["supervisor"])]
        self.timeseries: dict[str, np.ndarray] | None = ts

    @property
    def cycles(self) -> dict[str, np.ndarray]:
        rows = self.summary["cycles"]
        keys = [k for k, v in rows[0].items() if not isinstance(v, dict)] if rows else []
        # a metric that does not apply (nn_share of a run with no effort) is NaN
        out = {k: np.asarray([np.nan if r[k] is None else r[k] for r in rows]) for k in keys}
        # the state shares as one array each: state_shares.holding, ...
        if rows and isinstance(rows[0].get("state_shares"), dict):
            for state in rows[0]["state_shares"]:
                out[f"state_shares.{state}"] = np.asarray([r["state_shares"][state] for r in rows])
        return out

    @property
    def complete(self) -> bool:
        return bool(self.summary["complete"])

    @property
    def error(self) -> str | None:
        """Why the run stopped early (``None`` when complete)."""
        return self.summary.get("error")

    def to_pandas(self):
        """The time series as a pandas DataFrame (needs pandas)."""
        import pandas as pd

        if self.timeseries is None:
            raise ConfigError("this run was simulated with timeseries=False")
        return pd.DataFrame(self.timeseries)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Run):
            return NotImplemented
        same_series = (self.timeseries is None) == (other.timeseries is None) and (
            self.timeseries is None
            or all(np.array_equal(v, other.timeseries[k]) for k, v in self.timeseries.items())
        )
        return (
            self.summary == other.summary
            and np.array_equal(self.final_weights, other.final_weights)
            and same_series
        )

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        s = self.summary
        return f"Run({s['scenario']!r}, cycles={len(s['cycles'])}, complete={s['complete']})"


def _scenario(s: Scenario | str | os.PathLike[str]) -> Scenario:
    return s if isinstance(s, Scenario) else Scenario.load(s)


def _on_error(on_error: str) -> None:
    if on_error not in ("raise", "return"):
        raise ConfigError(f"on_error = {on_error!r} is invalid: expected \"raise\" or \"return\"")


def _failure(run: Run) -> SimulationError:
    """The CLI's sentence for a run that stopped early, with the partial run attached."""
    e = SimulationError(f"scenario `{run.summary['scenario']}` stopped early: {run.error}")
    e.run = run
    return e


def _interrupted(e: KeyboardInterrupt, wrap) -> KeyboardInterrupt:
    runs = getattr(e, "runs", None)
    if runs is not None:
        e.runs = [None if r is None else wrap(r) for r in runs]
    return e


def _run_or_error(raw: Any) -> Run | SimulationError:
    if isinstance(raw, BaseException):
        return raw  # type: ignore[return-value]
    run = Run(raw)
    return run if run.complete else _failure(run)


def simulate(
    scenario: Scenario | str | os.PathLike[str],
    cycles: int | None = None,
    seed: int | None = None,
    timeseries: bool = True,
    record_every: int = 1,
    initial_weights: ArrayLike | None = None,
    on_error: str = "raise",
) -> Run:
    """Runs ``scenario`` (a ``Scenario``, a built-in name or a TOML path) and returns its ``Run``.

    ``cycles`` replaces the scenario's number of gait cycles, ``seed`` its fault seed,
    ``initial_weights`` (an ``(L, 3)`` array) its initial weights; ``record_every`` keeps
    every k-th control period in ``run.timeseries`` (the series grows with the run: one too
    large for memory raises ``MemoryError``). A run that does not complete raises
    ``SimulationError`` with the CLI's sentence and the partial run as ``e.run``; with
    ``on_error="return"`` the partial ``Run`` (``complete`` false) is returned instead.
    Ctrl-C raises ``KeyboardInterrupt`` within milliseconds.
    """
    _on_error(on_error)
    raw = _core.simulate(
        _scenario(scenario), cycles, _int("seed", seed), timeseries, record_every, initial_weights
    )
    run = Run(raw)
    if not run.complete and on_error == "raise":
        raise _failure(run)
    return run


def _int(name: str, v: Any) -> int | None:
    """A whole number from an int or a numpy integer (a float is refused, not truncated)."""
    if v is None:
        return None
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
        raise ConfigError(f"{name} = {v!r} is invalid: expected a whole number")
    return int(v)


def simulate_many(
    scenarios: Iterable[Scenario | str | os.PathLike[str]],
    cycles: int | None = None,
    jobs: int | None = None,
    initial_weights: Any = None,
    on_error: str = "raise",
) -> list[Any]:
    """Runs every scenario in parallel on ``jobs`` threads (default every core), summaries
    only, and returns their ``Run`` objects in input order.

    Every scenario is checked and each distinct ``initial_weights`` resolved once before any
    run (``initial_weights`` here: one ``(L, 3)`` array for all, or a list with an array or
    ``None`` per scenario). A run that does not complete raises ``SimulationError`` for the
    first one (``e.runs`` holds every result); with ``on_error="return"`` its place in the
    list holds the ``SimulationError`` itself (with the partial run as ``.run``), which no
    code can mistake for a ``Run``. Ctrl-C raises ``KeyboardInterrupt`` within
    milliseconds, with the finished runs as ``e.runs`` (``None`` for the others).
    """
    _on_error(on_error)
    try:
        raw = _core.simulate_many([_scenario(s) for s in scenarios], cycles, jobs, initial_weights)
    except KeyboardInterrupt as e:
        raise _interrupted(e, _run_or_error) from None
    out = [_run_or_error(r) for r in raw]
    if on_error == "raise":
        for r in out:
            if isinstance(r, SimulationError):
                r.runs = out
                raise r
    return out


def sweep(
    scenario: Scenario | str | os.PathLike[str],
    params: Sequence[str],
    compare_law: bool = False,
    cycles: int | None = None,
) -> list[dict[str, Any]]:
    """A grid like ``cdpr-aan sweep``: ``params`` as ``"key=start:stop:count"``,
    ``"key[i]=..."`` (one component of a vector key), ``"key*=..."`` (factors on a key) and
    ``log:start:stop:count`` ranges (docs/scenario.md, Sweeps).

    Returns one dict per point: ``values`` (key to value), ``law``, ``metrics`` (the last
    cycle's) or ``error`` (a point's failure is a result of the sweep, as in the CLI), and
    ``convergence`` (cycles to converge, asymptotic error). Ctrl-C raises
    ``KeyboardInterrupt`` within milliseconds, with the finished points as ``e.runs``.
    """
    if isinstance(params, str):
        params = [params]
    try:
        points = _core.sweep(_scenario(scenario), list(params), compare_law, cycles)
    except KeyboardInterrupt as e:
        raise _interrupted(e, _point) from None
    return [_point(p) for p in points]


def _point(p: dict[str, Any]) -> dict[str, Any]:
    result = p["result"]
    return {
        "values": {k: v for k, v in p["values"]},
        "law": p["law"],
        "metrics": result.get("Ok"),
        "error": result.get("Err"),
        "convergence": p["convergence"],
    }


def timeseries_columns(cables: int = 4) -> list[tuple[str, str, str]]:
    """The time-series columns ``(name, unit, description)`` for a robot of ``cables`` cables."""
    return _core.timeseries_columns(cables)


def _crossing(c: Mapping[str, Any]) -> str:
    kind = c.get("kind")
    if kind in ("below", "above"):
        return f"{kind} {c['ability']:.2f}"
    return {"always": "always more", "never": "never more", "reference": "(the reference)"}.get(
        str(kind), str(kind)
    )


def benchmark(
    laws: Sequence[str] | None = None,
    abilities: Sequence[float] | None = None,
    subjects: Sequence[str] | None = None,
    recording: str | os.PathLike[str] | None = None,
    seeds: Sequence[int] | None = None,
    cycles: int = 5,
    jobs: int | None = None,
):
    """The benchmark of assistance laws, like ``cdpr-aan benchmark --no-tune`` (docs/laws.md:
    the laws untuned), as a pandas DataFrame with the rows of ``leaderboard.csv``: a
    ``row == "run"`` row per law, subject, ability and seed, then a ``row == "summary"`` row per law (the able subject's:
    ``as_needed_index``, ``crosses_pd``, ``runs``, ``failed``, the means).

    ``laws`` default all eight (aan, pd, adaptive, error_learning, path_tunnel,
    weight_support, force_field, minimal_aan); ``abilities`` default 0, 0.1, ..., 1; ``subjects`` beside ``able``:
    ``"resisting"`` (run once, its ``ability`` is NaN) and ``"recorded"`` (with
    ``recording``, a CSV file ``t,fx,fy,mz`` of one gait cycle); ``seeds`` of camera noise;
    ``cycles`` 1 to 50. A failed run is a row with its reason in ``failed`` (the supervisor
    holding at its end, or an error); a bad argument raises ``ConfigError`` before any run.
    Ctrl-C raises ``KeyboardInterrupt``. Needs pandas.
    """
    try:
        import pandas as pd
    except ImportError as e:  # pragma: no cover - the test extra has pandas
        raise ImportError("cdpr_aan.benchmark needs pandas (pip install pandas)") from e
    raw = _core.benchmark(
        None if laws is None else list(laws),
        None if abilities is None else [float(a) for a in abilities],
        None if subjects is None else list(subjects),
        None if recording is None else os.fspath(recording),
        None if seeds is None else [int(s) for s in seeds],
        int(cycles),
        jobs,
    )
    rows: list[dict[str, Any]] = []
    for r in raw["rows"]:
        rows.append({"row": "run", **r, "ability": np.nan if r["ability"] is None else r["ability"]})
    for s in raw["summary"]:
        rows.append({"row": "summary", "subject": "able", **s, "crosses_pd": _crossing(s["crosses_pd"])})
    return pd.DataFrame(rows)
