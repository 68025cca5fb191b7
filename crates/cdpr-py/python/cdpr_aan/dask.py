"""Scale out on Dask (``pip install .[dask]``): chunks of runs shipped as TOML text to
``distributed`` workers, each running them in Rust.

    from dask.distributed import Client
    import cdpr_aan.dask as cd
    client = Client("scheduler:8786")             # or LocalCluster()
    runs = cd.map_runs(client, range(1, 201), base="sim1", cycles=1)

Scenarios travel as TOML text with absolute paths (``Scenario.to_toml``), so every file
they name must be reachable by the workers at the same absolute path. Initial weights are
resolved once per batch, here, and travel with the chunks.
"""

from __future__ import annotations

import os
from typing import Any, Iterable, Sequence

import numpy as np

from . import ConfigError, Run, Scenario, simulate_many
from . import _int


def _run_chunk(
    texts: Sequence[str], weights: Sequence[Any], cycles: int | None, on_error: str
) -> list[Any]:
    return simulate_many(
        [Scenario.from_toml(t) for t in texts],
        cycles=cycles,
        jobs=1,
        initial_weights=[np.asarray(w) for w in weights],
        on_error=on_error,
    )


def _scenarios(items: Iterable[Any], base: Scenario | str | os.PathLike[str]) -> list[Scenario]:
    base_scenario = base if isinstance(base, Scenario) else Scenario.load(base)
    out = []
    for item in items:
        if isinstance(item, Scenario):
            out.append(item)
        elif isinstance(item, (str, os.PathLike)):
            out.append(Scenario.load(item))
        else:
            seed = _int("seed", item)
            name = f"{base_scenario.name}-seed{seed}"
            out.append(base_scenario.with_values({"faults.seed": seed, "name": name}))
    return out


def map_runs(
    client: Any,
    scenarios_or_seeds: Iterable[Any],
    chunk: int = 16,
    base: Scenario | str | os.PathLike[str] = "sim1",
    cycles: int | None = None,
    on_error: str = "raise",
) -> list[Any]:
    """Runs scenarios (``Scenario`` objects, names or paths) or fault seeds (whole numbers)
    of ``base`` on the cluster of ``client``, ``chunk`` per task, and returns, in input
    order, the same ``Run`` objects as ``simulate_many`` (and raises, or with
    ``on_error="return"`` returns errors, as it does)."""
    if chunk < 1:
        raise ConfigError(f"chunk = {chunk} is invalid: expected 1 or more runs per task")
    if on_error not in ("raise", "return"):
        raise ConfigError(f'on_error = {on_error!r} is invalid: expected "raise" or "return"')
    scenarios = _scenarios(scenarios_or_seeds, base)
    # each distinct start resolved once for the batch (sim2's is a 20-cycle run of sim1)
    cache: dict[str, np.ndarray] = {}
    weights = []
    for s in scenarios:
        key = _weights_key(s)
        if key not in cache:
            cache[key] = s.initial_weights()
        weights.append(cache[key])
    texts = [s.to_toml() for s in scenarios]
    chunks = [
        (texts[i : i + chunk], weights[i : i + chunk]) for i in range(0, len(texts), chunk)
    ]
    futures = [
        client.submit(_run_chunk, t, w, cycles, "return", pure=False) for t, w in chunks
    ]
    out: list[Any] = []
    for part in client.gather(futures):
        out.extend(part)
    if on_error == "raise":
        for r in out:
            if not isinstance(r, Run):
                r.runs = out
                raise r
    return out


def _weights_key(s: Scenario) -> str:
    # the start depends on the [controller] section only (its spec and its network's shape)
    lines, inside = [], False
    for line in s.to_toml().splitlines():
        if line.startswith("["):
            inside = line.strip() == "[controller]"
        elif inside:
            lines.append(line)
    return "\n".join(lines)


__all__ = ["map_runs", "Run"]
