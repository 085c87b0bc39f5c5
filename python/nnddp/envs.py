"""The library's tasks as Gymnasium environments, so that any RL library can be run on
them:

- ``nnddp/Pour-v0``, the pouring task (``PourEnv``, below);
- ``nnddp/CartPoleSwingUp-v0``, the cart-pole swing-up on CartPole-v1's equations
  (docs/control.md), which Gymnasium does not have;
- ``nnddp/Pendulum-v1`` and ``nnddp/MountainCarContinuous-v0``, the library's copies of
  Gymnasium's, for cross-checks (``ControlEnv``).

``nnddp/Pour-v0`` is one step per decision stage of the paper's task (Section IV):

- Step 1 chooses the grasp height ``a_0``; step 2 the pouring position ``a_1 = (dx, dy)``,
  after which the flow runs under the task's state machine and the episode ends.
- Actions are in ``[-1, 1]²``, mapped linearly onto each stage's bounds (step 1 uses the
  first component only).
- The observation (19 numbers) is the stage as one-hot ``(3)``, then every state observed
  so far, zeros for the rest: ``x_0 (2), x_1 (3), x_2 (5), x_3 (4), x_4 (2)``.
- The reward is the authors': ``R_2`` on the move (the receiver's push) and ``R_4`` on the
  outcome, both given at step 2.
- ``reset(seed=…)`` fixes every random choice of the episode.
"""

from __future__ import annotations

from typing import Any, Optional

import gymnasium as gym
import numpy as np

from ._nnddp import ControlTask, PourTask

STAGES = 2


class PourEnv(gym.Env):
    """``nnddp/Pour-v0`` (module docs). ``config`` is a dict over ``PourConfig``."""

    metadata = {"render_modes": []}

    def __init__(self, config: Optional[dict[str, Any]] = None):
        self.task = PourTask(config)
        self.dims = self.task.state_dims
        self.bounds = [(np.array(lo), np.array(hi)) for lo, hi in self.task.action_bounds[:STAGES]]
        size = STAGES + 1 + sum(self.dims)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (size,), np.float64)
        width = max(len(lo) for lo, _ in self.bounds)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (width,), np.float64)
        self.offsets = np.cumsum([STAGES + 1] + list(self.dims))[:-1]
        self.stage = 0
        self.obs = np.zeros(size)

    def _observe(self, k: int, state: np.ndarray) -> None:
        self.obs[self.offsets[k] : self.offsets[k] + len(state)] = state

    def _stage_one_hot(self, stage: int) -> None:
        self.obs[: STAGES + 1] = 0.0
        self.obs[stage] = 1.0

    def _action(self, action: np.ndarray) -> np.ndarray:
        lo, hi = self.bounds[self.stage]
        a = np.clip(np.asarray(action, dtype=np.float64).ravel()[: len(lo)], -1.0, 1.0)
        return np.clip(lo + (a + 1.0) * 0.5 * (hi - lo), lo, hi)

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        self.stage = 0
        self.obs = np.zeros(self.observation_space.shape)
        x0 = self.task.reset(int(self.np_random.integers(0, 2**63 - 1)))
        self._observe(0, x0)
        self._stage_one_hot(0)
        return self.obs.copy(), {"stage": 0}

    def step(self, action):
        if self.stage >= STAGES:
            raise RuntimeError("the episode is over; call reset")
        x = self.task.execute(self._action(action))
        self._observe(self.stage + 1, x)
        self.stage += 1
        reward, info = 0.0, {"stage": self.stage}
        if self.stage == STAGES:
            for k in range(STAGES + 1, len(self.dims)):
                x = self.task.execute(np.zeros(0))
                self._observe(k, x)
            states = [self.obs[o : o + d] for o, d in zip(self.offsets, self.dims)]
            reward = sum(
                r for r in (self.task.reward(k, s) for k, s in enumerate(states)) if r is not None
            )
            info["outcome"] = dict(self.task.outcome())
        self._stage_one_hot(self.stage)
        return self.obs.copy(), float(reward), self.stage == STAGES, False, info


class ControlEnv(gym.Env):
    """One of the library's control tasks (``ControlTask``): its state as the
    observation, its action bounds, and per step the change of the task's own return (the
    cost charged for the steps a cart-pole that left its track does not run included)."""

    metadata = {"render_modes": []}

    def __init__(self, name: str, config: Optional[dict[str, Any]] = None):
        self.task = ControlTask(name, config)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (self.task.state_dim,), np.float64)
        lo, hi = self.task.action_bounds
        self.action_space = gym.spaces.Box(np.array(lo), np.array(hi), dtype=np.float64)
        self.score = 0.0

    def _score(self) -> float:
        out = dict(self.task.outcome())
        return out["return"] if "return" in out else -out["cost"]

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        x = self.task.reset(int(self.np_random.integers(0, 2**63 - 1)))
        self.score = self._score()
        return x, {}

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=np.float64).ravel(), self.action_space.low, self.action_space.high)
        x, done = self.task.step(a)
        score = self._score()
        reward, self.score = score - self.score, score
        return x, float(reward), bool(done), False, {}


def register() -> None:
    """Registers the environments with Gymnasium (done on ``import nnddp``)."""
    from gymnasium.envs.registration import register as add, registry

    envs = {
        "nnddp/Pour-v0": ("nnddp.envs:PourEnv", {}, None),
        "nnddp/Pendulum-v1": ("nnddp.envs:ControlEnv", {"name": "pendulum"}, 200),
        "nnddp/CartPoleSwingUp-v0": ("nnddp.envs:ControlEnv", {"name": "cartpole_swingup"}, 40),
        "nnddp/MountainCarContinuous-v0": ("nnddp.envs:ControlEnv", {"name": "mountain_car"}, 999),
    }
    for env_id, (entry, kwargs, steps) in envs.items():
        if env_id not in registry:
            add(id=env_id, entry_point=entry, kwargs=kwargs, max_episode_steps=steps)
