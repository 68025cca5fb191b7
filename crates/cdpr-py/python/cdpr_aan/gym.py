"""``GaitAssistEnv``: a Gymnasium environment around the simulator (``pip install .[gym]``).

One episode is one gait cycle of an able subject whose ability ``beta`` is drawn per episode.
The agent acts every ``periods_per_step`` control periods (10 at 1 kHz: 100 Hz) with an
assistance wrench added to the bounded AAN law's command; the sum is clipped to the law's
Remark 5 bound inside the control loop, so no policy can command more than the law could.

- observation (float32, 8): the tracking error e (m, m, rad), its rate e_dot (m/s, m/s,
  rad/s), and the gait phase as (sin 2 pi s, cos 2 pi s);
- action (float32, 3) in [-1, 1]: the assistance wrench as a fraction of the Remark 5 bound
  per axis (about 576 N, 576 N, 378 N m for the paper's gains);
- reward per step: ``-(max(0, |e_xy| - tolerance) / tolerance)**2 - effort_weight *
  (effort / effort_scale)``: an error inside the ``tolerance`` (the dead zone the law leaves
  to the subject, 2 cm by default) costs nothing, robot effort (sum |tau0| dt) always
  costs: assist as needed;
- the episode ends after one cycle (truncated) or when the supervisor stops the law
  (terminated).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from . import Scenario, Stepper


class GaitAssistEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(
        self,
        scenario: Scenario | str = "sim2",
        periods_per_step: int = 10,
        ability_range: tuple[float, float] = (0.3, 1.0),
        tolerance: float = 0.02,
        effort_weight: float = 0.1,
    ):
        base = Scenario.load(scenario) if isinstance(scenario, str) else scenario
        self._base = base.with_values({"subject.kind": "able", "cycles": 1})
        # resolved once: sim2 starts from sim1's final weights, a 20-cycle run
        self._weights = self._base.initial_weights()
        self._k = int(periods_per_step)
        self._abilities = ability_range
        self._tolerance = float(tolerance)
        self._effort_weight = float(effort_weight)
        probe = Stepper(self._base, self._weights)
        bound = probe.command_bound
        if bound is None:
            raise ValueError("GaitAssistEnv needs the bounded AAN law (controller.law = \"aan\")")
        self._bound = np.asarray(bound, dtype=np.float64)
        self._period = probe.period
        self._dt = probe.dt
        self._steps = int(round(self._period / (self._dt * self._k)))
        # effort of holding the 6 kg body for one agent step, the scale of the effort term
        self._effort_scale = 58.86 * self._dt * self._k
        # e within 1 m / 1 rad, e_dot within 10 m/s / 10 rad/s (the supervisor holds long
        # before); observations are clipped to these
        high = np.array([1.0, 1.0, 1.0, 10.0, 10.0, 10.0, 1.0, 1.0], dtype=np.float32)
        self.observation_space = gym.spaces.Box(-high, high, dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        self._sim: Stepper | None = None
        self._t = 0
        self.ability = float("nan")

    def _observe(self, seen: dict[str, Any]) -> np.ndarray:
        phase = (seen["t"] % self._period) / self._period
        obs = np.array(
            [*seen["error"], *seen["error_rate"], np.sin(2 * np.pi * phase), np.cos(2 * np.pi * phase)],
            dtype=np.float32,
        )
        return np.clip(obs, self.observation_space.low, self.observation_space.high)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        lo, hi = self._abilities
        self.ability = float(self.np_random.uniform(lo, hi))
        scenario = self._base.with_values({"subject.ability": self.ability})
        self._sim = Stepper(scenario, self._weights)
        self._t = 0
        seen = self._sim.advance(1, [0.0, 0.0, 0.0])
        return self._observe(seen), {"ability": self.ability}

    def step(self, action):
        assert self._sim is not None, "call reset() first"
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        seen = self._sim.advance(self._k, list(a * self._bound))
        self._t += 1
        e = float(np.hypot(seen["error"][0], seen["error"][1]))
        outside = max(0.0, e - self._tolerance) / self._tolerance
        reward = -(outside**2) - self._effort_weight * seen["effort"] / self._effort_scale
        terminated = bool(seen["holding"])
        truncated = self._t >= self._steps
        info = {"effort": seen["effort"], "error": e, "ability": self.ability}
        return self._observe(seen), float(reward), terminated, truncated, info
