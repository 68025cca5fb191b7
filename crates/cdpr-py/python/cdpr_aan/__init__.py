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
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from . import _core
from ._core import Controller, Robot, Scenario, Stepper
from .errors import ConfigError, Error, FileError, SimulationError

__version__: str = _core.__version__

__all__ = [
    "Controller",
    "ConfigError",
    "Error",
    "FileError",
    "Robot",
    "Run",
    "Scenario",
    "SimulationError",
    "Stepper",
    "simulate",
    "simulate_many",
    "sweep",
    "timeseries_columns",
]


class Run:
    """The result of one run.

    - ``summary``: a dict with the keys of summary.json (``cycles``, ``supervisor``, ...);
    - ``cycles``: the per-cycle metrics as a dict of arrays (one entry per cycle);
    - ``timeseries``: a dict of numpy arrays with the columns of timeseries.csv
      (``supervisor`` is an array of state names), or ``None`` if not recorded;
    - ``final_weights``: the weights W at the end, ``(L, 3)``.
    """

    def __init__(self, raw: Mapping[str, Any]):
        self.summary: dict[str, Any] = json.loads(raw["summary_json"])
        self.final_weights: np.ndarray = raw["final_weights"]
        ts = raw.get("timeseries")
        if ts is not None:
            ts = dict(ts)
            ts["supervisor"] = np.asarray(ts["supervisor"], dtype=str)
        self.timeseries: dict[str, np.ndarray] | None = ts

    @property
    def cycles(self) -> dict[str, np.ndarray]:
        rows = self.summary["cycles"]
        keys = rows[0].keys() if rows else []
        # a metric that does not apply (nn_share of a run with no effort) is NaN
        return {
            k: np.asarray([np.nan if r[k] is None else r[k] for r in rows]) for k in keys
        }

    @property
    def complete(self) -> bool:
        return bool(self.summary["complete"])

    def to_pandas(self):
        """The time series as a pandas DataFrame (needs pandas)."""
        import pandas as pd

        if self.timeseries is None:
            raise ConfigError("this run was simulated with timeseries=False")
        return pd.DataFrame(self.timeseries)

    def __repr__(self) -> str:
        s = self.summary
        return f"Run({s['scenario']!r}, cycles={len(s['cycles'])}, complete={s['complete']})"


def _scenario(s: Scenario | str) -> Scenario:
    return Scenario.load(s) if isinstance(s, str) else s


def simulate(
    scenario: Scenario | str,
    cycles: int | None = None,
    seed: int | None = None,
    timeseries: bool = True,
    record_every: int = 1,
) -> Run:
    """Runs ``scenario`` (a ``Scenario`` or a built-in name / TOML path) and returns its ``Run``.

    ``cycles`` replaces the scenario's number of gait cycles, ``seed`` its fault seed;
    ``record_every`` keeps every k-th control period in ``run.timeseries``.
    """
    return Run(_core.simulate(_scenario(scenario), cycles, seed, timeseries, record_every))


def simulate_many(
    scenarios: Iterable[Scenario | str], cycles: int | None = None, jobs: int | None = None
) -> list[Run]:
    """Runs every scenario in parallel on ``jobs`` threads (default every core), summaries only."""
    return [Run(r) for r in _core.simulate_many([_scenario(s) for s in scenarios], cycles, jobs)]


def sweep(
    scenario: Scenario | str,
    params: Sequence[str],
    compare_law: bool = False,
    cycles: int | None = None,
) -> list[dict[str, Any]]:
    """A grid like ``cdpr-aan sweep``: ``params`` as ``"key=start:stop:count"``,
    ``"key[i]=..."`` (one component of a vector key), ``"key*=..."`` (factors on a key) and
    ``log:start:stop:count`` ranges (docs/scenario.md, Sweeps).

    Returns one dict per point: ``values`` (key to value), ``law``, ``metrics`` (the last
    cycle's) or ``error``, and ``convergence`` (cycles to converge, asymptotic error).
    """
    out = []
    for p in _core.sweep(_scenario(scenario), list(params), compare_law, cycles):
        result = p["result"]
        out.append(
            {
                "values": {k: v for k, v in p["values"]},
                "law": p["law"],
                "metrics": result.get("Ok"),
                "error": result.get("Err"),
                "convergence": p["convergence"],
            }
        )
    return out


def timeseries_columns(cables: int = 4) -> list[tuple[str, str, str]]:
    """The time-series columns ``(name, unit, description)`` for a robot of ``cables`` cables."""
    return _core.timeseries_columns(cables)
