"""Planning from Python on a problem with a known optimum: LWR (with a negligible ridge)
learns `x1 = x0 + 0.5 a` exactly, and the reward `−(x1 − 0.3)²` peaks at `a = 0.6` from
`x0 = 0`."""

import numpy as np
import pytest

import nnddp

BOUNDS = [(np.array([-1.0]), np.array([1.0]))]


def linear_model():
    rng = np.random.default_rng(1)
    x = rng.uniform(-1.0, 1.0, (40, 2))
    model = nnddp.Lwr(2, 1, params={"ridge": 1e-12})
    model.add_samples(x, x[:, :1] + 0.5 * x[:, 1:])
    model.fit()
    return model


TARGET = nnddp.Reward.quadratic(np.array([0.3]), np.array([1.0]))


REFINED = {"refined": {"first": {"cem": {"population": 24}}, "then": {"ilqr": {"max_iterations": 5}}}}


@pytest.mark.parametrize(
    "planner",
    [None, {"cem": {}}, {"ilqr": {}}, {"ddp": {"criterion": {"Ucb": {"kappa": 1.0}}}}, REFINED],
)
def test_every_planner_finds_the_known_optimum(planner):
    actions, value, report = nnddp.plan(
        [linear_model()], BOUNDS, [None, TARGET], np.zeros(1), planner=planner
    )
    # DDP stops once a step gains less than its tolerance (1e-4 of the value's scale).
    assert abs(actions[0][0] - 0.6) < (2e-2 if planner == {"cem": {}} else 2e-3)
    assert value is not None and value > -1e-5
    assert report["planner"]


def test_a_python_function_is_a_reward_for_the_planners():
    calls = []

    def reward(x):
        calls.append(1)
        return -float((x[0] - 0.3) ** 2)

    r = nnddp.Reward.from_function(1, reward)
    for planner in ({"cem": {}}, None):
        actions, _, _ = nnddp.plan([linear_model()], BOUNDS, [None, r], np.zeros(1), planner=planner)
        assert abs(actions[0][0] - 0.6) < 2e-2
    assert calls
    boom = nnddp.Reward.from_function(1, lambda x: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        nnddp.plan([linear_model()], BOUNDS, [None, boom], np.zeros(1), planner={"cem": {}})


def test_a_chain_that_does_not_fit_is_refused():
    m = linear_model()
    with pytest.raises(ValueError, match="1 models need 1 bounds and 2 rewards"):
        nnddp.plan([m], BOUNDS, [TARGET], np.zeros(1))
    with pytest.raises(TypeError, match=r"models\[0\]"):
        nnddp.plan(["model"], BOUNDS, [None, TARGET], np.zeros(1))
    with pytest.raises(ValueError, match="dimension"):
        nnddp.plan([m], BOUNDS, [None, TARGET], np.zeros(2))
    with pytest.raises(ValueError, match="planner"):
        nnddp.plan([m], BOUNDS, [None, TARGET], np.zeros(1), planner={"pso": {}})
    with pytest.raises(ValueError, match="refined"):
        nnddp.plan([m], BOUNDS, [None, TARGET], np.zeros(1), planner={"refined": {"first": {}}})
    with pytest.raises(ValueError, match="population"):
        bad = {"refined": {"first": {"cem": {"population": "many"}}, "then": {"ilqr": {}}}}
        nnddp.plan([m], BOUNDS, [None, TARGET], np.zeros(1), planner=bad)
