"""Scale out on Dask (``pip install .[dask]``): chunks of runs shipped as TOML text to
``distributed`` workers, each running them in Rust.

    from dask.distributed import Client
    import cdpr_aan.dask as cd
    client = Client("scheduler:8786")             # or LocalCluster()
    runs = cd.map_runs(client, range(1, 201), base="sim1", cycles=1)

Scenarios travel as TOML text, so every file they name must be reachable by the workers at
the same (absolute) path.
"""

from __future__ import annotations

from typing import Any, Iterable, Sequence

from . import Run, Scenario, simulate_many


def _run_chunk(texts: Sequence[str], cycles: int | None) -> list[dict[str, Any]]:
    runs = simulate_many([Scenario.from_toml(t) for t in texts], cycles=cycles, jobs=1)
    return [{"summary": r.summary, "final_weights": r.final_weights.tolist()} for r in runs]


def _texts(items: Iterable[Any], base: Scenario | str) -> list[str]:
    base_scenario = Scenario.load(base) if isinstance(base, str) else base
    out = []
    for item in items:
        if isinstance(item, Scenario):
            out.append(item.to_toml())
        elif isinstance(item, str):
            out.append(Scenario.load(item).to_toml())
        else:
            seed = int(item)
            name = f"{base_scenario.name}-seed{seed}"
            out.append(base_scenario.with_values({"faults.seed": seed, "name": name}).to_toml())
    return out


def map_runs(
    client: Any,
    scenarios_or_seeds: Iterable[Any],
    chunk: int = 16,
    base: Scenario | str = "sim1",
    cycles: int | None = None,
) -> list[dict[str, Any]]:
    """Runs scenarios (``Scenario`` objects, names or paths) or fault seeds of ``base`` on
    the cluster of ``client``, ``chunk`` per task, and returns, in input order, one dict per
    run: ``summary`` (as summary.json) and ``final_weights`` (nested lists, ``(L, 3)``)."""
    texts = _texts(scenarios_or_seeds, base)
    if chunk < 1:
        raise ValueError(f"chunk = {chunk} is invalid: expected 1 or more runs per task")
    chunks = [texts[i : i + chunk] for i in range(0, len(texts), chunk)]
    futures = client.map(_run_chunk, chunks, cycles=cycles, pure=False)
    out: list[dict[str, Any]] = []
    for part in client.gather(futures):
        out.extend(part)
    return out


__all__ = ["map_runs", "Run"]
