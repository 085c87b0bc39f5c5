"""nnddp: model-based reinforcement learning with probabilistic ReLU networks and
stochastic DDP (Yamaguchi & Atkeson, ICRA 2016), from Python.

- ``NnModel``, ``Lwr``: learned models on numpy float64 arrays (add samples, fit,
  predict a point or a Gaussian input with its covariance and Jacobian, batches, JSON).
- ``Reward``: rewards the planner knows (quadratic, Gymnasium's control tasks', a Python
  function's); ``plan``: DDP, CEM or iLQR over a chain of models.
- ``Learner``: the library's on-line receding-horizon loop on any Gymnasium environment
  with ``Box`` spaces, with resumable, crash-safe trial folders.
- ``PourTask``, ``ControlTask`` and, with Gymnasium installed, the environments
  ``nnddp/Pour-v0``, ``nnddp/CartPoleSwingUp-v0``, ``nnddp/Pendulum-v1`` and
  ``nnddp/MountainCarContinuous-v0`` (``nnddp.envs``) for any RL library.
"""

from ._nnddp import ControlTask, Learner, Lwr, NnModel, PourTask, Reward, __version__, plan

__all__ = ["ControlTask", "Learner", "Lwr", "NnModel", "PourTask", "Reward", "__version__", "plan"]

try:
    from . import envs as _envs
except ImportError:  # Gymnasium is optional
    pass
else:
    _envs.register()
