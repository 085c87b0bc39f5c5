"""The learner on Gymnasium's own environments: it runs and reports the environment's own
return, a trial folder resumes equal to an uninterrupted run, an environment's exception
comes back as itself, and spaces nnddp cannot learn are refused by name."""

import gymnasium as gym
import numpy as np
import pytest

import nnddp

FAST = {"max_iterations": 2, "initial_guesses": 1}


def learner(seed=0, **kw):
    env = gym.make("Pendulum-v1", max_episode_steps=30)
    return nnddp.Learner(
        env,
        nnddp.Reward.pendulum(),
        horizon=5,
        angles=[0],
        seed=seed,
        hidden=[16, 16],
        model_params={"train": {"max_updates": 200}},
        planner={"ddp": FAST},
        **kw,
    )


def test_the_learner_runs_on_gymnasiums_pendulum_and_reports_its_return(capsys):
    seen = []
    records = learner().run(3, callback=seen.append, progress=True)
    assert [r["episode"] for r in seen] == [0, 1, 2]
    assert "episode 3/3: return" in capsys.readouterr().err
    assert [r["episode"] for r in records] == [0, 1, 2]
    for r in records:
        assert len(r["actions"]) == 30 and len(r["states"]) == 31
        env_return = dict(r["outcome"])["env_return"]
        # The planner's reward is Gymnasium's own (float32 observations aside).
        assert r["total_reward"] == pytest.approx(env_return, rel=1e-5)
        assert all(-2.0 <= a[0] <= 2.0 for a in r["actions"])
    assert records[0]["random"] and not records[2]["random"]
    assert records[2]["plans"][0] is not None


def without_timings(records):
    for r in records:
        r.pop("timings")
        for f in r["fits"]:
            f.pop("seconds", None)
    return records


def test_a_trial_folder_resumes_equal_to_an_uninterrupted_run(tmp_path):
    whole = without_timings(learner().run(3, out=tmp_path / "whole"))
    learner().run(2, out=tmp_path / "split")
    resumed = without_timings(learner().run(3, out=tmp_path / "split", checkpoint_every=1))
    assert resumed == whole
    with pytest.raises(RuntimeError, match="another setup"):
        learner(seed=1).run(3, out=tmp_path / "split")


class Boom(gym.Wrapper):
    def step(self, action):
        raise KeyError("the robot stopped")


def test_an_environments_exception_comes_back_as_itself():
    env = Boom(gym.make("Pendulum-v1", max_episode_steps=30))
    l = nnddp.Learner(env, nnddp.Reward.pendulum(), horizon=5, angles=[0])
    with pytest.raises(KeyError, match="the robot stopped"):
        l.run_episode()


def test_spaces_nnddp_cannot_learn_are_refused_by_name():
    with pytest.raises(ValueError, match="action_space.*Discrete"):
        nnddp.Learner(gym.make("CartPole-v1"), nnddp.Reward.pendulum())
    env = gym.make("Pendulum-v1")
    with pytest.raises(ValueError, match="step reward"):
        nnddp.Learner(env, nnddp.Reward.quadratic(np.zeros(2), np.ones(2)))
    with pytest.raises(ValueError, match="model"):
        nnddp.Learner(env, nnddp.Reward.pendulum(), model="gp")


def test_an_ensemble_learns_with_optimism_and_unknown_models_are_refused():
    env = gym.make("nnddp/MountainCarContinuous-v0", max_episode_steps=40)
    l = nnddp.Learner(
        env,
        nnddp.Reward.mountain_car_action(),
        arrival_reward=nnddp.Reward.mountain_car_goal(),
        horizon=5,
        model="ensemble",
        members=3,
        prior=1.0,
        hidden=[8, 8],
        model_params={"train": {"max_updates": 100}},
        learner={"mean_propagation": True, "optimism": {"beta": 2.0}, "project_angles": False},
        planner={"cem": {"population": 8, "max_iterations": 2}},
    )
    records = l.run(2)
    planned = records[1]
    assert not planned["random"] and planned["plans"][0]["planner"]
    # The ensemble reports what it does not know.
    assert planned["predictions"][0]["epistemic_variance"] is not None
    assert l.setup["model"]["Ensemble"]["members"] == 3
    with pytest.raises(ValueError, match="optimism.beta"):
        nnddp.Learner(env, nnddp.Reward.mountain_car_action(), model="ensemble",
                      learner={"optimism": {"beta": -1.0}, "project_angles": False})
