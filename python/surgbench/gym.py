"""The Gymnasium environment ``surgbench/Grinding-v0``: the handheld robot's controller slot,
stepped at the controller's rate (1 kHz in the shipped scenarios).

    import gymnasium, surgbench
    env = gymnasium.make("surgbench/Grinding-v0", scenario="paper_assisted")
    obs, info = env.reset(seed=1)
    obs, reward, terminated, truncated, info = env.step(info["reference_action"])

- **Observation** (``float64``, names in ``env.unwrapped.obs_names``): what the device's
  controller sees at the tick: its clock; the last tracker sample (whether it arrived at this
  tick, its age, the base and bone markers' poses in the tracker's frame with a visibility
  flag each, mm and unit quaternions); the slider encoders (mm); the last IMU sample (whether
  it arrived, gyro rad/s, specific force m/s²; zeros without an IMU); the registered path's
  points (bone-marker frame, mm). Never the simulation's truth.
- **Action** (3 values, mm): ``action="offset"`` (default) moves the scenario's built-in law's
  burr command by up to ``max_offset_mm`` along each axis of the robot base (0 leaves the law's
  command as it is); ``action="slider"`` gives the three slider commands (0 … stroke). Actions
  are clipped to the bounds; the drives' own speed limit still applies. The law's other
  outputs (spindle interlock of a guard, display, velocity feed-forward) stay the law's.
- **Reward**: minus the mean path error (mm, √(lateral² + depth²) in the path's frame, the
  paper's metric) over the physics steps of the tick, minus ``penalty_weight`` times how far
  into the last ``penalty_margin_mm`` above the safety boundary the burr is (0 … 1, more once
  through). Positioning-phase ticks (before the measured run) give 0.
- **terminated**: the burr crossed the safety boundary (``terminate_on_crossing``) or the
  simulation diverged (``info["diverged"]`` says why); **truncated**: the run's end.
- ``info``: ``reference_action`` (the built-in law's command as an action: zeros for
  ``offset``, its slider commands for ``slider``), ``error_mm`` and ``clearance_mm`` (truth,
  for analysis: not an observation), and at the episode's end ``metrics`` (the repetition's
  result as ``surgbench run --json`` gives it for that seed).
- ``reset(seed=s)`` runs the repetition ``surgbench run --seed s --repeats 1`` runs; without a
  seed, one drawn from the environment's generator.
- ``reuse_obs=True`` returns the same array every step (overwritten by the next step), the
  fast path the benchmark measures; by default each step returns its own copy.
"""

from __future__ import annotations

import json
from typing import Any, Mapping, Optional

import gymnasium as gym
import numpy as np

from . import _native, load


class GrindingEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(
        self,
        scenario: str = "paper_assisted",
        overrides: Optional[Mapping[str, Any]] = None,
        action: str = "offset",
        max_offset_mm: float = 1.0,
        penalty_margin_mm: float = 1.0,
        penalty_weight: float = 1.0,
        terminate_on_crossing: bool = True,
        reuse_obs: bool = False,
        render_mode: Optional[str] = None,
        _inject_nan_at_step: Optional[int] = None,
    ):
        if render_mode is not None:
            raise ValueError(
                f"render_mode = {render_mode!r}: the environment does not render; record a run "
                "with `surgbench run SCENARIO --seed S --repeats 1 --record out.rrd` and open it in rerun"
            )
        self.render_mode = None
        self.scenario = load(scenario, overrides)
        # The buffers the native environment writes into (numpy views them): the observation's
        # fixed part and the path's points.
        n = _native.Env.FIXED_OBS + 3 * self.scenario._native.path_points
        self._obs_buf = bytearray(8 * n)
        self._ref_buf = bytearray(24)
        self._native = _native.Env(self.scenario._native, self._obs_buf, self._ref_buf, action,
                                   max_offset_mm, penalty_margin_mm, penalty_weight,
                                   terminate_on_crossing, _inject_nan_at_step)
        names = list(self._native.obs_names)
        self._obs = np.frombuffer(self._obs_buf, dtype=np.float64)
        self._ref = np.frombuffer(self._ref_buf, dtype=np.float64)
        self.obs_names = names
        self.reuse_obs = reuse_obs
        self.control_hz = self._native.control_hz
        lo, hi = self._native.action_bounds
        self.action_space = gym.spaces.Box(np.array(lo), np.array(hi), dtype=np.float64)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(len(names),), dtype=np.float64)

    def _observation(self) -> np.ndarray:
        return self._obs if self.reuse_obs else self._obs.copy()

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        sim_seed = int(seed) if seed is not None else int(self.np_random.integers(0, 2**63 - 1))
        self._native.reset(sim_seed)
        self.sim_seed = sim_seed
        return self._observation(), {"reference_action": self._ref.copy(), "seed": sim_seed}

    def step(self, action):
        a = np.asarray(action, dtype=np.float64).reshape(3)
        reward, terminated, truncated, error, clearance = self._native.step(a[0], a[1], a[2])
        info = {"reference_action": self._ref.copy(), "error_mm": error, "clearance_mm": clearance}
        if terminated or truncated:
            result = self._native.result_json()
            if result is not None:
                info["metrics"] = json.loads(result)
            why = self._native.diverged()
            if why is not None:
                info["diverged"] = why
        return self._observation(), reward, terminated, truncated, info


class ReferencePolicy:
    """The scenario's built-in law as a policy: it sends ``info["reference_action"]``. Choose the
    law with the scenario's ``controller.kind`` (``overrides={"controller.kind":
    "imu_fusion"}``); an episode with it is the repetition ``surgbench run`` runs."""

    def __call__(self, obs: np.ndarray, info: dict) -> np.ndarray:
        return info["reference_action"]


class RandomPolicy:
    """Uniform random actions from the action space (seeded through ``action_space.seed``)."""

    def __init__(self, action_space: gym.spaces.Box, seed: Optional[int] = None):
        self.space = action_space
        self.space.seed(seed)

    def __call__(self, obs: np.ndarray, info: dict) -> np.ndarray:
        return self.space.sample()


def rollout(env: gym.Env, policy, seed: Optional[int] = None):
    """Runs one episode of ``policy(obs, info) -> action``: (total reward, steps, last info)."""
    obs, info = env.reset(seed=seed)
    total, steps = 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        total += reward
        steps += 1
        if terminated or truncated:
            return total, steps, info
