"""The Gymnasium environment with two policies that learn nothing, to show the API: zero
assistance (the bounded AAN law alone) and random assistance (uniform within 5% of the
Remark 5 bound, in N and N m on the body; seeded). `python gym_policies.py`."""

import numpy as np

from cdpr_aan.gym import GaitAssistEnv

env = GaitAssistEnv()
env.action_space.seed(7)
for name in ["zero", "random"]:
    obs, info = env.reset(seed=7)
    total, effort, steps, done = 0.0, 0.0, 0, False
    while not done:
        action = np.zeros(3, dtype=np.float32) if name == "zero" else 0.05 * env.action_space.sample()
        obs, reward, terminated, truncated, step_info = env.step(action)
        total += reward
        effort += step_info["effort"]
        steps += 1
        done = terminated or truncated
    print(f"{name:6} policy, ability {info['ability']:.2f}: {steps} steps, return {total:.2f}, "
          f"robot effort {effort:.1f} N s, {'held by the supervisor' if terminated else 'cycle completed'}")
