"""The Gymnasium environment and the Dask helper (the optional extras)."""

from __future__ import annotations

import numpy as np
import pytest

import cdpr_aan as c

gym = pytest.importorskip("gymnasium")


def test_gait_assist_env_passes_the_checker():
    from gymnasium.utils.env_checker import check_env

    from cdpr_aan.gym import GaitAssistEnv

    check_env(GaitAssistEnv(), skip_render_check=True)


def test_assistance_moves_the_limb_both_ways():
    # the cables apply -tau0: a small +x assistance moves e_x one way, -x the other
    from cdpr_aan.gym import GaitAssistEnv

    env = GaitAssistEnv()
    final = {}
    for a in (-0.02, 0.0, 0.02):
        obs, info = env.reset(seed=3)
        for _ in range(20):
            obs, reward, terminated, truncated, info = env.step(np.array([a, 0.0, 0.0]))
            assert not terminated and reward <= 0.0
        final[a] = obs[0]
    assert (final[0.02] - final[0.0]) * (final[-0.02] - final[0.0]) < 0


def test_dask_map_runs_equals_simulate_many():
    distributed = pytest.importorskip("dask.distributed")
    import cdpr_aan.dask as cd

    base = c.Scenario.load("sim1").with_values({"faults.noise_position": 1e-3})
    seeds = list(range(1, 201))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            remote = cd.map_runs(client, seeds, chunk=25, base=base, cycles=1)
    local = c.simulate_many(
        [base.with_values({"faults.seed": s, "name": f"{base.name}-seed{s}"}) for s in seeds], cycles=1
    )
    assert [r["summary"] for r in remote] == [r.summary for r in local]
