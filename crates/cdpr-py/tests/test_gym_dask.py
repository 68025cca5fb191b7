"""The Gymnasium environments and the Dask helper (the optional extras)."""

from __future__ import annotations

import numpy as np
import pytest

import cdpr_aan as c

gym = pytest.importorskip("gymnasium")


def test_gait_assist_env_passes_the_checker():
    from gymnasium.utils.env_checker import check_env

    from cdpr_aan.gym import GaitAssistEnv

    check_env(GaitAssistEnv(), skip_render_check=True)


def test_the_ids_are_registered_for_make_and_make_vec():
    import cdpr_aan.gym as cg

    env = gym.make(cg.ENV_ID)
    assert isinstance(env.unwrapped, cg.GaitAssistEnv)
    envs = gym.make_vec(cg.ENV_ID, num_envs=3)
    assert isinstance(envs.unwrapped, cg.GaitAssistVectorEnv) and envs.num_envs == 3
    obs, info = envs.reset(seed=1)
    assert obs.shape == (3, 8)
    obs, reward, terminated, truncated, info = envs.step(np.zeros((3, 3), dtype=np.float32))
    assert obs.shape == (3, 8) and reward.shape == (3,) and not terminated.any()


def test_actions_are_newtons_on_the_body_with_the_intuitive_sign():
    # a positive x action pushes the body towards +x: e_x grows against the zero action
    from cdpr_aan.gym import GaitAssistEnv

    env = GaitAssistEnv()
    bound = env.action_space.high
    assert 570 < bound[0] < 580, "the Remark 5 bound, in N"
    final = {}
    for a in (-10.0, 0.0, 10.0):
        obs, info = env.reset(seed=3)
        for _ in range(20):
            obs, reward, terminated, truncated, info = env.step(np.array([a, 0.0, 0.0]))
            assert not terminated and -10.0 <= reward <= 0.0
        final[a] = obs[0]
        np.testing.assert_array_equal(info["assistance"], [a, 0.0, 0.0])
    assert final[10.0] > final[0.0] > final[-10.0]


def test_a_trip_never_beats_finishing_the_cycle():
    # the policy that earned -1.37 by tripping at step 1 against -583 for the zero policy
    from cdpr_aan.gym import GaitAssistEnv

    env = GaitAssistEnv()
    returns = {}
    for name, action in (("zero", np.zeros(3)), ("push", env.action_space.high)):
        env.reset(seed=0)
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(action)
            total += reward
            done = terminated or truncated
        returns[name] = (total, terminated, info)
    zero, tripped = returns["zero"], returns["push"]
    assert not zero[1] and tripped[1], "the zero policy finishes, full push trips"
    assert tripped[0] < zero[0]
    assert tripped[2]["state"] == "holding" and tripped[2]["trip_reason"]
    assert zero[2]["trip_reason"] is None and zero[2]["state"] == "running"


def test_bad_actions_and_parameters_are_refused():
    from cdpr_aan.gym import GaitAssistEnv

    env = GaitAssistEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="periods_per_step"):
        GaitAssistEnv(periods_per_step=0)
    with pytest.raises(ValueError, match="ability_range"):
        GaitAssistEnv(ability_range=(2, 3))
    with pytest.raises(ValueError, match="tolerance"):
        GaitAssistEnv(tolerance=0)


def test_seeds_are_respected():
    from cdpr_aan.gym import GaitAssistEnv

    def episode(seed):
        env = GaitAssistEnv()
        obs, info = env.reset(seed=seed)
        out = [info["ability"]]
        for _ in range(5):
            obs, *_ = env.step(np.array([5.0, -5.0, 0.0]))
            out.append(obs.tolist())
        return out

    assert episode(7) == episode(7)
    assert episode(7)[0] != episode(8)[0]


def test_the_vector_env_matches_single_envs():
    # one Rust call for K envs gives what K single envs give, autoreset included
    from cdpr_aan.gym import GaitAssistEnv, GaitAssistVectorEnv

    vec = GaitAssistVectorEnv(num_envs=2, periods_per_step=100)
    obs, info = vec.reset(seed=11)
    abilities = info["ability"]
    singles = [GaitAssistEnv(periods_per_step=100) for _ in range(2)]
    for env, ability in zip(singles, abilities):
        env.reset(seed=0)
        env._task.sim.reset(0, float(ability), 0)  # the same subject, the same (no) faults
    vec._task.sim.reset(0, float(abilities[0]), 0)
    vec._task.sim.reset(1, float(abilities[1]), 0)
    rng = np.random.default_rng(0)
    for _ in range(30):  # one cycle: 3 s in steps of 0.1 s
        a = rng.uniform(-5, 5, size=(2, 3)).astype(np.float32)
        v = vec.step(a)
        for i, env in enumerate(singles):
            s = env.step(a[i])
            # the same simulation; the observation and reward arithmetic of the single
            # env's fast path may differ in the last bits from numpy's batch
            np.testing.assert_allclose(v[0][i], s[0], rtol=1e-6, atol=1e-7)
            assert v[1][i] == pytest.approx(s[1], rel=1e-12, abs=1e-12) and v[3][i] == s[3]
    assert v[3].all(), "both truncated after the cycle"
    # the next step resets them (autoreset on the next step): the first observation
    obs, reward, terminated, truncated, info = vec.step(np.zeros((2, 3)))
    np.testing.assert_array_equal(obs, np.tile([0, 0, 0, 0, 0, 0, 0, 1], (2, 1)))
    assert (reward == 0).all()


def test_dask_map_runs_equals_simulate_many():
    distributed = pytest.importorskip("dask.distributed")
    import cdpr_aan.dask as cd

    base = c.Scenario.load("sim1").with_values({"faults.noise_position": 1e-3})
    seeds = list(range(1, 201))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            remote = cd.map_runs(client, seeds, chunk=25, base=base, cycles=1)
            # the same Run objects as simulate_many, and a scenario naming files works on
            # the workers (its paths are absolute in the text they receive)
            six = cd.map_runs(client, [c.Scenario.load(c_examples() / "sim1-six-cable.toml")], cycles=1)
            with pytest.raises(c.ConfigError, match="whole number"):
                cd.map_runs(client, [1.5], base=base, cycles=1)
    local = c.simulate_many(
        [base.with_values({"faults.seed": s, "name": f"{base.name}-seed{s}"}) for s in seeds], cycles=1
    )
    assert all(isinstance(r, c.Run) for r in remote)
    assert remote == local
    assert isinstance(six[0], c.Run) and six[0].complete


def c_examples():
    import pathlib

    return pathlib.Path(__file__).resolve().parents[3] / "examples"
