"""Trains PPO (stable-baselines3) on `cdpr_aan/GaitAssist-v0` and compares it with the zero
policy (the bounded AAN law alone) on the same seeded episodes.

    pip install "./crates/cdpr-py[ppo]"      # stable-baselines3 and torch (CPU is enough)
    python crates/cdpr-py/examples/train_ppo.py [timesteps]

Not part of the tests (torch is a large download). Prints, per policy, the mean return over
20 evaluation episodes and how many of them the supervisor ended (a trip): the
environment's termination penalty makes a trip cost more than any finished cycle, so a
policy that learned to trip would score below the zero policy.
"""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

import cdpr_aan.gym as cg

STEPS = int(sys.argv[1]) if len(sys.argv) > 1 else 50_000
SEEDS = range(1000, 1020)


class Scaled(gym.ActionWrapper):
    """The policy acts in [-1, 1] per axis, mapped to [-scale, scale] N (N m): useful
    assistance is a few percent of the Remark 5 bound."""

    def __init__(self, env, scale=(40.0, 40.0, 5.0)):
        super().__init__(env)
        self.scale = np.asarray(scale, dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)

    def action(self, a):
        return np.clip(a, -1, 1) * self.scale


def evaluate(policy) -> tuple[float, int]:
    env = Scaled(gym.make(cg.ENV_ID))
    returns, trips = [], 0
    for seed in SEEDS:
        obs, _ = env.reset(seed=seed)
        total, done = 0.0, False
        while not done:
            obs, r, terminated, truncated, _ = env.step(policy(obs))
            total += r
            done = terminated or truncated
        returns.append(total)
        trips += int(terminated)
    return float(np.mean(returns)), trips


if __name__ == "__main__":
    venv = make_vec_env(lambda: Scaled(gym.make(cg.ENV_ID)), n_envs=4, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=512, batch_size=128, learning_rate=3e-4, seed=0, verbose=0)
    model.learn(total_timesteps=STEPS)
    zero = evaluate(lambda obs: np.zeros(3, dtype=np.float32))
    ppo = evaluate(lambda obs: model.predict(obs, deterministic=True)[0])
    print(f"zero policy: mean return {zero[0]:.1f}, {zero[1]} of {len(SEEDS)} episodes tripped")
    print(f"PPO ({STEPS} steps): mean return {ppo[0]:.1f}, {ppo[1]} of {len(SEEDS)} episodes tripped")
