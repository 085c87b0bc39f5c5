"""Typed stubs of the compiled module."""

from os import PathLike
from typing import Any, Callable, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

_F64 = npt.NDArray[np.float64]
_Path = Union[str, "PathLike[str]"]

__version__: str

class _Model:
    @property
    def input_dim(self) -> int: ...
    @property
    def output_dim(self) -> int: ...
    @property
    def num_samples(self) -> int: ...
    @property
    def can_predict(self) -> bool: ...
    @property
    def params(self) -> dict[str, Any]: ...
    def add_samples(self, x: _F64, y: _F64) -> None:
        """Adds the rows of ``x`` (n × D_x) and ``y`` (n × D_y) as samples."""
    def fit(self) -> dict[str, Any]:
        """Fits on every sample (warm-started); the fit's report."""
    def predict(
        self, mean: _F64, cov: Optional[_F64] = None, jacobian: bool = False
    ) -> Tuple[_F64, _F64, Optional[_F64]]:
        """``(mean, cov, jacobian)`` for the input ``N(mean, cov)`` (a point without ``cov``)."""
    def predict_batch(
        self, means: _F64, covs: Optional[_F64] = None
    ) -> Tuple[_F64, _F64]:
        """``(means (n × D_y), covs (n × D_y × D_y))`` for the rows of ``means``."""
    def to_json(self) -> str: ...
    def save(self, path: _Path) -> None: ...

class NnModel(_Model):
    def __init__(
        self,
        input_dim: int,
        output_dim: int,
        *,
        hidden: Optional[Sequence[int]] = None,
        seed: Optional[int] = None,
        params: Optional[dict[str, Any]] = None,
    ) -> None: ...
    @staticmethod
    def from_json(text: str) -> "NnModel": ...
    @staticmethod
    def load(path: _Path) -> "NnModel": ...

class Lwr(_Model):
    def __init__(
        self, input_dim: int, output_dim: int, *, params: Optional[dict[str, Any]] = None
    ) -> None: ...
    @staticmethod
    def from_json(text: str) -> "Lwr": ...
    @staticmethod
    def load(path: _Path) -> "Lwr": ...

class Reward:
    @staticmethod
    def quadratic(target: _F64, weights: _F64) -> "Reward":
        """``−Σ w_i (x_i − target_i)²``."""
    @staticmethod
    def pendulum() -> "Reward":
        """Pendulum-v1's step reward on ``[cos θ, sin θ, θ̇, u]``."""
    @staticmethod
    def cartpole_swingup() -> Tuple["Reward", "Reward"]:
        """The swing-up's planner rewards: on ``[x; u]`` and, terminal, on ``x``."""
    @staticmethod
    def mountain_car_action() -> "Reward":
        """MountainCarContinuous-v0's ``−0.1 u²`` on ``[p, v, u]``."""
    @staticmethod
    def mountain_car_goal() -> "Reward":
        """MountainCarContinuous-v0's ``+100`` at the goal, on the state reached."""
    @staticmethod
    def from_function(
        dim: int,
        value: Callable[[_F64], float],
        gradient: Optional[Callable[[_F64], _F64]] = None,
    ) -> "Reward":
        """A Python function's reward (its gradient by central differences unless given)."""
    @property
    def dim(self) -> int: ...
    def __call__(self, x: _F64) -> float: ...
    def gradient(self, x: _F64) -> _F64: ...

class Learner:
    def __init__(
        self,
        env: Any,
        reward: Reward,
        *,
        arrival_reward: Optional[Reward] = None,
        terminal_reward: Optional[Reward] = None,
        horizon: int = 20,
        model: str = "nn",
        hidden: Sequence[int] = (64, 64),
        members: int = 5,
        prior: float = 0.0,
        seed: int = 0,
        steps: Optional[int] = None,
        angles: Sequence[int] = (),
        model_params: Optional[dict[str, Any]] = None,
        learner: Optional[dict[str, Any]] = None,
        planner: Optional[dict[str, Any]] = None,
    ) -> None: ...
    def run_episode(self) -> dict[str, Any]: ...
    def run(
        self,
        episodes: int,
        *,
        out: Optional[_Path] = None,
        checkpoint_every: int = 10,
        callback: Optional[Callable[[dict[str, Any]], None]] = None,
        progress: bool = False,
    ) -> list[dict[str, Any]]: ...
    def history(self) -> list[dict[str, Any]]: ...
    @property
    def setup(self) -> dict[str, Any]: ...

class PourTask:
    def __init__(self, config: Optional[dict[str, Any]] = None) -> None: ...
    @property
    def state_dims(self) -> list[int]: ...
    @property
    def action_bounds(self) -> list[Tuple[list[float], list[float]]]: ...
    def reset(self, seed: int) -> _F64: ...
    def execute(self, action: _F64) -> _F64: ...
    def reward(self, k: int, state: _F64) -> Optional[float]: ...
    def outcome(self) -> list[Tuple[str, float]]: ...

def plan(
    models: Sequence[Union[NnModel, Lwr]],
    bounds: Sequence[Tuple[_F64, _F64]],
    rewards: Sequence[Optional[Reward]],
    x0: _F64,
    *,
    x0_cov: Optional[_F64] = None,
    planner: Optional[dict[str, Any]] = None,
    seed: int = 0,
) -> Tuple[list[_F64], Optional[float], dict[str, Any]]:
    """``(actions, value, report)`` of the chain ``models`` from ``x0``."""

class ControlTask:
    def __init__(self, name: str, config: Optional[dict[str, Any]] = None) -> None: ...
    @property
    def state_dim(self) -> int: ...
    @property
    def action_bounds(self) -> Tuple[list[float], list[float]]: ...
    @property
    def steps(self) -> int: ...
    @property
    def angles(self) -> list[int]: ...
    def reset(self, seed: int) -> _F64: ...
    def step(self, action: _F64) -> Tuple[_F64, bool]: ...
    def outcome(self) -> list[Tuple[str, float]]: ...
