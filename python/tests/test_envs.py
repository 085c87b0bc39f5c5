"""``nnddp/Pour-v0``: Gymnasium's checker passes, its wrappers run on it, seeds fix the
episode, and the reward is the authors' on the outcome the task reports."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import nnddp  # noqa: F401  (registers nnddp/Pour-v0)

SMALL = {"material": {"particles": 60}}


def test_gymnasiums_checker_passes():
    env = gym.make("nnddp/Pour-v0", config=SMALL)
    with warnings.catch_warnings():
        # The only warnings: the observation space is unbounded (states in metres and
        # amounts), which Gymnasium flags as "probably too low/high".
        warnings.filterwarnings("ignore", message=".*infinity.*")
        check_env(env.unwrapped, skip_render_check=True)


def test_an_episode_is_two_decisions_and_scores_the_authors_reward():
    env = gym.make("nnddp/Pour-v0", config=SMALL)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs) and obs[0] == 1.0
    assert env.action_space.shape == (2,)
    obs, reward, terminated, truncated, info = env.step(np.zeros(2))
    assert (reward, terminated, truncated) == (0.0, False, False) and obs[1] == 1.0
    obs, reward, terminated, truncated, info = env.step(np.zeros(2))
    assert terminated and not truncated and obs[2] == 1.0
    out = info["outcome"]
    target, poured, spilled = 0.3, out["poured"], out["spilled"]
    outcome_reward = (
        -100 * max(0.0, target - poured) ** 2 - max(0.0, poured - target) ** 2 - spilled**2
    )
    # R_2, the push's cost, is small and never positive.
    assert outcome_reward - 0.05 <= reward <= outcome_reward
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2))


def test_seeds_fix_the_episode_and_wrappers_run():
    def episode(seed):
        env = gym.wrappers.RecordEpisodeStatistics(
            gym.wrappers.ClipAction(gym.make("nnddp/Pour-v0", config=SMALL))
        )
        obs, _ = env.reset(seed=seed)
        rewards = []
        for a in ([0.3, 0.0], [5.0, -0.2]):  # the second is clipped to the space
            obs, r, term, trunc, info = env.step(np.array(a))
            rewards.append(r)
        assert term and info["episode"]["l"] == 2
        return obs, rewards

    a, b, c = episode(7), episode(7), episode(8)
    assert np.array_equal(a[0], b[0]) and a[1] == b[1]
    assert not np.array_equal(a[0][:5], c[0][:5])


CONTROL = ["nnddp/Pendulum-v1", "nnddp/CartPoleSwingUp-v0", "nnddp/MountainCarContinuous-v0"]


@pytest.mark.parametrize("env_id", CONTROL)
def test_the_control_tasks_pass_the_checker_and_sum_to_their_own_return(env_id):
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*infinity.*")
        check_env(env.unwrapped, skip_render_check=True)
    env.reset(seed=2)
    env.action_space.seed(2)
    total, done = 0.0, False
    while not done:
        _, r, term, trunc, _ = env.step(env.action_space.sample())
        total, done = total + r, term or trunc
    out = dict(env.unwrapped.task.outcome())
    assert total == pytest.approx(out.get("return", -out.get("cost", 0.0)), rel=1e-12, abs=1e-9)


def test_the_pendulum_copy_steps_as_gymnasiums_own():
    ours, theirs = gym.make("nnddp/Pendulum-v1"), gym.make("Pendulum-v1")
    x, _ = ours.reset(seed=4)
    theirs.reset(seed=0)
    theirs.unwrapped.state = np.array([np.arctan2(x[1], x[0]), x[2]])
    rng = np.random.default_rng(4)
    for _ in range(50):
        u = rng.uniform(-2.0, 2.0, 1)
        x, r, *_ = ours.step(u)
        y, s, *_ = theirs.step(u.astype(np.float32))
        # Gymnasium observes in single precision; the dynamics are the same.
        assert np.allclose(x, y, atol=1e-5) and r == pytest.approx(s, rel=1e-4, abs=1e-5)
