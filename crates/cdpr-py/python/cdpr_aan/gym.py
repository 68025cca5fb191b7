"""Gymnasium environments around the simulator (``pip install .[gym]``).

Importing this module registers ``cdpr_aan/GaitAssist-v0``::

    import gymnasium as gym
    import cdpr_aan.gym  # noqa: F401  (registers the id)
    env = gym.make("cdpr_aan/GaitAssist-v0")
    envs = gym.make_vec("cdpr_aan/GaitAssist-v0", num_envs=64)   # stepped in Rust

One episode is one gait cycle of an able subject whose ability ``beta`` is drawn per
episode. The agent acts every ``periods_per_step`` control periods (10 at 1 kHz: 100 Hz)
with an assistance wrench on top of the bounded AAN law.

- action (float32, 3): the wrench the robot adds on the body, in N, N and N m, world axes:
  a positive x pushes the body towards +x (so an error ``e_x > 0``, the body right of where
  it should be, is corrected by a negative x). It is bounded by the law's Remark 5 bound
  per axis (about 576 N, 576 N, 378 N m for the paper's gains), and the law's command plus
  the assistance is clipped to that bound inside the control loop, so no policy commands
  more than the law could. A non-finite action raises ``ValueError``.
- observation (float32, 8): the tracking error e (m, m, rad), its rate e_dot (m/s, m/s,
  rad/s), and the gait phase as (sin 2 pi s, cos 2 pi s);
- reward per step: ``-min(STEP_COST_BOUND, (max(0, |e_xy| - tolerance) / tolerance)**2 +
  effort_weight * effort / effort_scale)``, in ``[-STEP_COST_BOUND, 0]``: an error inside
  the ``tolerance`` (2 cm by default) costs nothing, robot effort (sum |tau0| dt, the
  cables' work whatever the supervisor's state) always costs: assist as needed;
- termination: when the supervisor stops the law (a trip), with the penalty
  ``-STEP_COST_BOUND * (n - t + 2)`` at step ``t`` of ``n``: a trip's return is below
  that of any way of finishing the cycle (each remaining step costs at most
  ``STEP_COST_BOUND``), so tripping never pays. Truncated after one cycle.
- ``info``: ``ability``, ``effort`` (N s), ``error`` (|e_xy|, m), ``state`` (the
  supervisor's), ``trip_reason`` (``None`` or e.g. ``"tracking_error"``), ``assistance``
  (the action applied, N, N, N m) and ``robot_wrench`` (the cables' wrench on the body at
  the last period, ``-tau0``, N, N, N m).
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector.utils import batch_space

from . import ConfigError, Scenario, VecStepper

#: The most a step costs (the bound of the per-step reward, ``[-STEP_COST_BOUND, 0]``).
STEP_COST_BOUND = 10.0

ENV_ID = "cdpr_aan/GaitAssist-v0"

_HIGH = np.array([1.0, 1.0, 1.0, 10.0, 10.0, 10.0, 1.0, 1.0], dtype=np.float32)


class _Task:
    """The task shared by the single and the vector environment: K simulations in Rust."""

    def __init__(
        self,
        num_envs: int,
        scenario: Scenario | str,
        periods_per_step: int,
        ability_range: tuple[float, float],
        tolerance: float,
        effort_weight: float,
    ):
        if isinstance(periods_per_step, bool) or not isinstance(periods_per_step, (int, np.integer)):
            raise ConfigError(f"periods_per_step = {periods_per_step!r} is invalid: expected a whole number >= 1")
        if periods_per_step < 1:
            raise ConfigError(f"periods_per_step = {periods_per_step} is invalid: expected 1 or more")
        try:
            lo, hi = (float(v) for v in ability_range)
        except (TypeError, ValueError):
            raise ConfigError(f"ability_range = {ability_range!r} is invalid: expected (low, high)") from None
        if not (0.0 <= lo <= hi <= 1.0):
            raise ConfigError(
                f"ability_range = ({lo}, {hi}) is invalid: expected 0 <= low <= high <= 1 (0 passive, 1 walks alone)"
            )
        tolerance, effort_weight = float(tolerance), float(effort_weight)
        if not (math.isfinite(tolerance) and tolerance > 0):
            raise ConfigError(f"tolerance = {tolerance} is invalid: expected a distance > 0 m")
        if not (math.isfinite(effort_weight) and effort_weight >= 0):
            raise ConfigError(f"effort_weight = {effort_weight} is invalid: expected a weight >= 0")
        base = scenario if isinstance(scenario, Scenario) else Scenario.load(scenario)
        self.base = base.with_values({"subject.kind": "able", "cycles": 1})
        # resolved once: sim2 starts from sim1's final weights, a 20-cycle run
        self.weights = self.base.initial_weights()
        self.sim = VecStepper(self.base, int(num_envs), self.weights)
        bound = self.sim.command_bound
        if bound is None:
            raise ConfigError('GaitAssistEnv needs the bounded AAN law (controller.law = "aan")')
        self.bound = np.asarray(bound, dtype=np.float64)
        self.k = int(periods_per_step)
        self.abilities = (lo, hi)
        self.tolerance = tolerance
        self.effort_weight = effort_weight
        self.period = self.sim.period
        self.dt = self.sim.dt
        self.steps = int(round(self.period / (self.dt * self.k)))
        if self.steps < 1:
            raise ConfigError(
                f"periods_per_step = {periods_per_step} is invalid: more than the {int(round(self.period / self.dt))} periods of a cycle"
            )
        # effort of holding the body's weight for one agent step, the effort term's scale
        weight = 9.81 * self.sim.mass
        self.effort_scale = weight * self.dt * self.k
        self.observation_space = gym.spaces.Box(-_HIGH, _HIGH, dtype=np.float32)
        self.action_space = gym.spaces.Box(
            -self.bound.astype(np.float32), self.bound.astype(np.float32), dtype=np.float32
        )
        self.t = np.zeros(num_envs, dtype=np.int64)
        self.ability = np.full(num_envs, np.nan)

    def reset(self, i: int, rng: np.random.Generator) -> None:
        lo, hi = self.abilities
        self.ability[i] = float(rng.uniform(lo, hi))
        self.sim.reset(i, self.ability[i], int(rng.integers(0, 2**63 - 1)))
        self.t[i] = 0

    @staticmethod
    def first_observation() -> np.ndarray:
        # the robot starts on the trajectory: e = 0, e_dot = 0, phase 0
        return np.array([0, 0, 0, 0, 0, 0, 0, 1], dtype=np.float32)

    def actions(self, action: Any, k: int) -> np.ndarray:
        a = np.asarray(action, dtype=np.float64).reshape(k, 3)
        if not np.isfinite(a).all():
            raise ValueError(f"the action must be finite (N, N, N m), got {action!r}")
        return np.clip(a, -self.bound, self.bound)

    def step(self, a: np.ndarray, active: list[bool] | None = None):
        # the cables apply -(tau0 + assist): the robot adds `a` on the body with assist = -a
        seen = self.sim.advance(self.k, -a, active)
        self.t += 1 if active is None else np.asarray(active, dtype=np.int64)
        e = seen["error"]
        phase = (seen["t"] % self.period) / self.period
        obs = np.concatenate(
            [e, seen["error_rate"], np.sin(2 * np.pi * phase)[:, None], np.cos(2 * np.pi * phase)[:, None]],
            axis=1,
        ).astype(np.float32)
        obs = np.clip(obs, -_HIGH, _HIGH)
        err = np.hypot(e[:, 0], e[:, 1])
        outside = np.maximum(0.0, err - self.tolerance) / self.tolerance
        cost = outside * outside + self.effort_weight * seen["effort"] / self.effort_scale
        reward = -np.minimum(cost, STEP_COST_BOUND)
        terminated = seen["state"] != 1
        # a trip costs more than any way of finishing: each of the n - t + 1 steps left
        # (this one included) costs at most STEP_COST_BOUND
        penalty = STEP_COST_BOUND * (self.steps - self.t + 2)
        reward = np.where(terminated, reward - penalty, reward)
        truncated = (self.t >= self.steps) & ~terminated
        states = np.array(["ready", "running", "degraded", "holding"])[seen["state"]]
        info = {
            "ability": self.ability.copy(),
            "effort": seen["effort"],
            "error": err,
            "state": states,
            "trip_reason": np.array(seen["reason"], dtype=object),
            "assistance": a,
            "robot_wrench": -seen["tau0"],
        }
        return obs, reward, terminated, truncated, info


class GaitAssistEnv(gym.Env):
    """One gait cycle with an assistance policy on top of the bounded AAN law (see the
    module's documentation for the spaces, the reward and its bound)."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        scenario: Scenario | str = "sim2",
        periods_per_step: int = 10,
        ability_range: tuple[float, float] = (0.3, 1.0),
        tolerance: float = 0.02,
        effort_weight: float = 0.1,
        render_mode: str | None = None,
    ):
        self._task = _Task(1, scenario, periods_per_step, ability_range, tolerance, effort_weight)
        self.observation_space = self._task.observation_space
        self.action_space = self._task.action_space
        self.render_mode = render_mode
        self._started = False

    @property
    def ability(self) -> float:
        return float(self._task.ability[0])

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._task.reset(0, self.np_random)
        self._started = True
        return self._task.first_observation(), {"ability": self.ability}

    def step(self, action):
        # the vector path's arithmetic on plain floats: a step costs microseconds, not the
        # tens of numpy calls of a batch of one
        if not self._started:
            raise gym.error.ResetNeeded("call reset() first")
        task = self._task
        a = np.asarray(action, dtype=np.float64).reshape(3)
        if not np.isfinite(a).all():
            raise ValueError(f"the action must be finite (N, N, N m), got {action!r}")
        b = task.bound
        a = [min(max(float(a[i]), -b[i]), b[i]) for i in range(3)]
        seen = task.sim.advance_one(0, task.k, [-a[0], -a[1], -a[2]])
        task.t[0] += 1
        t = int(task.t[0])
        e, rate = seen["error"], seen["error_rate"]
        phase = (seen["t"] % task.period) / task.period
        obs = np.clip(
            np.array([*e, *rate, np.sin(2 * np.pi * phase), np.cos(2 * np.pi * phase)], dtype=np.float32),
            -_HIGH,
            _HIGH,
        )
        err = float(np.hypot(e[0], e[1]))
        outside = max(0.0, err - task.tolerance) / task.tolerance
        cost = outside * outside + task.effort_weight * seen["effort"] / task.effort_scale
        reward = -min(cost, STEP_COST_BOUND)
        terminated = bool(seen["holding"])
        if terminated:
            reward -= STEP_COST_BOUND * (task.steps - t + 2)
        truncated = t >= task.steps and not terminated
        if terminated or truncated:
            self._started = False
        info = {
            "ability": self.ability,
            "effort": seen["effort"],
            "error": err,
            "state": seen["state"],
            "trip_reason": seen["reason"],
            "assistance": np.array(a),
            "robot_wrench": -np.array(seen["tau0"]),
        }
        return obs, float(reward), terminated, truncated, info


class GaitAssistVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` gait-assist environments stepped together in Rust (one call per step,
    the GIL released, rayon over the cores); autoreset on the next step."""

    metadata = {"render_modes": [], "autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 16,
        scenario: Scenario | str = "sim2",
        periods_per_step: int = 10,
        ability_range: tuple[float, float] = (0.3, 1.0),
        tolerance: float = 0.02,
        effort_weight: float = 0.1,
        render_mode: str | None = None,
    ):
        self.num_envs = int(num_envs)
        self._task = _Task(self.num_envs, scenario, periods_per_step, ability_range, tolerance, effort_weight)
        self.single_observation_space = self._task.observation_space
        self.single_action_space = self._task.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = render_mode
        self._autoreset = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        for i in range(self.num_envs):
            self._task.reset(i, self.np_random)
        self._autoreset[:] = False
        obs = np.tile(self._task.first_observation(), (self.num_envs, 1))
        return obs, {"ability": self._task.ability.copy()}

    def step(self, actions):
        a = self._task.actions(actions, self.num_envs)
        restart = np.flatnonzero(self._autoreset)
        for i in restart:
            self._task.reset(int(i), self.np_random)
        active = None if restart.size == 0 else list(~self._autoreset)
        obs, reward, terminated, truncated, info = self._task.step(a, active)
        if restart.size:
            obs[restart] = self._task.first_observation()
            reward[restart] = 0.0
            terminated[restart] = False
            truncated[restart] = False
            self._task.t[restart] = 0
        self._autoreset = terminated | truncated
        return obs, reward, terminated, truncated, info


def _register() -> None:
    if ENV_ID not in gym.registry:
        gym.register(
            id=ENV_ID,
            entry_point="cdpr_aan.gym:GaitAssistEnv",
            vector_entry_point="cdpr_aan.gym:GaitAssistVectorEnv",
        )


_register()

__all__ = ["ENV_ID", "STEP_COST_BOUND", "GaitAssistEnv", "GaitAssistVectorEnv"]
