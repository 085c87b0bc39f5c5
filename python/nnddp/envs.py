"""The pouring task as a Gymnasium environment, ``nnddp/Pour-v0``: one step per decision
stage of the paper's task (Section IV), so that any RL library can be run on it.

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

from ._nnddp import PourTask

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


def register() -> None:
    """Registers ``nnddp/Pour-v0`` with Gymnasium (done on ``import nnddp``)."""
    from gymnasium.envs.registration import register as add, registry

    if "nnddp/Pour-v0" not in registry:
        add(id="nnddp/Pour-v0", entry_point="nnddp.envs:PourEnv")
