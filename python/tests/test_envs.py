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
