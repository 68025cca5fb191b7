"""Speeds of the Python package, for docs/python.md: `python bench.py` (after installing it).

Prints the median of repeated timings; nothing here is asserted (timings are not tests)."""

from __future__ import annotations

import os
import pathlib
import statistics
import subprocess
import time

import numpy as np

import cdpr_aan as c
from cdpr_aan.gym import GaitAssistEnv

ROOT = pathlib.Path(__file__).resolve().parents[2]
BIN = os.environ.get("CDPR_AAN_BIN", str(ROOT / "target" / "release" / "cdpr-aan"))


def median(f, repeat=7):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main():
    sim1 = c.Scenario.load("sim1")
    py = median(lambda: c.simulate(sim1, timeseries=False))
    py_ts = median(lambda: c.simulate(sim1))
    cli = median(
        lambda: subprocess.run(
            [BIN, "simulate", "sim1", "--summary-only", "--out", "/tmp/cdpr-bench-sim1"], check=True, capture_output=True
        )
    )
    print(f"simulate sim1 (20 cycles, 60000 periods): Python {py * 1e3:.1f} ms, with time series {py_ts * 1e3:.1f} ms; CLI whole process --summary-only {cli * 1e3:.1f} ms")
    robot = c.Robot.paper()
    rng = np.random.default_rng(1)
    poses = np.column_stack([rng.uniform(-0.3, 0.3, 10**6), rng.uniform(0.2, 0.6, 10**6), rng.uniform(-0.5, 0.5, 10**6)])
    kin = median(lambda: robot.kinematics(poses), repeat=5)
    lean = median(lambda: robot.kinematics(poses, jacobians=False), repeat=5)
    empty = median(lambda: robot.kinematics(np.full((10**6, 3), np.nan)), repeat=5)
    print(f"robot.kinematics on 1e6 poses: {kin * 1e3:.0f} ms ({lean * 1e3:.0f} ms with jacobians=False; "
          f"{empty * 1e3:.0f} ms for 1e6 NaN rows, which compute nothing: the cost of the output memory)")
    env = GaitAssistEnv(periods_per_step=1)
    env.reset(seed=1)
    zero = np.zeros(3, dtype=np.float32)
    n = 3000 - 2

    def episode():
        env.reset(seed=1)
        for _ in range(n):
            env.step(zero)

    per = median(episode, repeat=5) / n
    print(f"GaitAssistEnv.step, one control period per step: {per * 1e6:.1f} us")
    env10 = GaitAssistEnv(periods_per_step=10)

    def episode10():
        env10.reset(seed=1)
        for _ in range(299):
            env10.step(zero)

    per10 = median(episode10, repeat=5) / (299 * 10)
    print(f"GaitAssistEnv.step, 10 periods per step: {per10 * 1e6:.1f} us per control period")
    vector_env()


def vector_env():
    """Control periods per second of gymnasium.make_vec over K envs (10 periods a step, 299
    steps: one cycle each, no resets), every core."""
    import gymnasium as gym

    import cdpr_aan.gym as cg

    for k in (16, 64, 256):
        envs = gym.make_vec(cg.ENV_ID, num_envs=k)
        zero = np.zeros((k, 3), dtype=np.float32)

        def episode():
            envs.reset(seed=1)
            for _ in range(299):
                envs.step(zero)

        t = median(episode, repeat=3)
        print(f"make_vec, {k} envs: {k * 299 * 10 / t:.3g} control periods per second ({t / 299 * 1e3:.2f} ms per step)")


if __name__ == "__main__":
    main()
