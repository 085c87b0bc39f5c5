"""The models on numpy arrays: shapes, batches equal single predictions, a saved model
predicts the same, settings as dicts, and bad input raises with a message naming it."""

import numpy as np
import pytest

import nnddp


def data(n=60, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1.0, 1.0, (n, 2))
    y = np.column_stack([np.sin(2.0 * x[:, 0]) + x[:, 1], x[:, 0] * x[:, 1]])
    return x, y


def fitted(kind):
    x, y = data()
    model = nnddp.NnModel(2, 2, hidden=[16, 16], seed=1) if kind == "nn" else nnddp.Lwr(2, 2)
    model.add_samples(x, y)
    report = model.fit()
    assert report["samples"] == 60
    return model


@pytest.mark.parametrize("kind", ["nn", "lwr"])
def test_predictions_have_the_documented_shapes_and_learn(kind):
    model = fitted(kind)
    assert model.can_predict and model.num_samples == 60
    mean, cov, jac = model.predict(np.array([0.1, 0.2]), np.eye(2) * 0.01, jacobian=True)
    assert mean.shape == (2,) and cov.shape == (2, 2) and jac.shape == (2, 2)
    assert np.allclose(cov, cov.T) and np.linalg.eigvalsh(cov).min() >= 0.0
    # The fitted model is close to the function it learned.
    x, y = data(20, seed=5)
    means, covs = model.predict_batch(x)
    assert means.shape == (20, 2) and covs.shape == (20, 2, 2)
    assert np.sqrt(np.mean((means - y) ** 2)) < 0.15
    # A point prediction carries no Jacobian unless asked for.
    assert model.predict(np.array([0.1, 0.2]))[2] is None


def test_the_jacobian_is_laid_out_rows_by_outputs_and_handed_over_without_a_copy():
    rng = np.random.default_rng(3)
    x = rng.uniform(-1.0, 1.0, (40, 2))
    model = nnddp.Lwr(2, 2, params={"ridge": 1e-12})
    model.add_samples(x, np.column_stack([x[:, 0] + 2.0 * x[:, 1], 3.0 * x[:, 0]]))
    model.fit()
    mean, cov, jac = model.predict(np.zeros(2), jacobian=True)
    assert np.allclose(jac, [[1.0, 2.0], [3.0, 0.0]], atol=1e-6)
    # The results are numpy arrays over the library's own buffers (a matrix in its
    # column-major order), not copies.
    for a in (mean, cov, jac):
        assert not a.flags["OWNDATA"] and a.base is not None
    assert jac.flags["F_CONTIGUOUS"]


@pytest.mark.parametrize("kind", ["nn", "lwr"])
def test_batches_equal_single_predictions_and_saved_models_predict_the_same(kind, tmp_path):
    model = fitted(kind)
    x, _ = data(5, seed=7)
    covs = np.stack([np.eye(2) * 0.02] * 5)
    means, batch_covs = model.predict_batch(x, covs)
    for i in range(5):
        m, c, _ = model.predict(x[i], covs[i])
        # The networks' batch kernels agree with single predictions to rounding.
        assert np.allclose(m, means[i], rtol=1e-12, atol=1e-14)
        assert np.allclose(c, batch_covs[i], rtol=1e-12, atol=1e-14)
    path = tmp_path / "model.json"
    model.save(path)
    loaded = type(model).load(path)
    again = type(model).from_json(model.to_json())
    for other in (loaded, again):
        m2, c2 = other.predict_batch(x, covs)
        assert np.array_equal(m2, means) and np.array_equal(c2, batch_covs)


def test_the_same_data_and_seed_give_the_same_model():
    a, b = fitted("nn"), fitted("nn")
    x, _ = data(5, seed=3)
    assert np.array_equal(a.predict_batch(x)[0], b.predict_batch(x)[0])


def test_settings_are_dicts_over_the_defaults():
    model = nnddp.NnModel(2, 1, params={"train": {"max_updates": 50}})
    assert model.params["train"]["max_updates"] == 50
    assert nnddp.Lwr(2, 1, params={"ridge": 0.01}).params["ridge"] == 0.01
    with pytest.raises(ValueError, match="max_updatez"):
        nnddp.NnModel(2, 1, params={"train": {"max_updatez": 50}})
    with pytest.raises(ValueError, match="ridge"):
        nnddp.Lwr(2, 1, params={"ridge": "much"})


def test_bad_input_raises_and_names_it():
    model = fitted("nn")
    with pytest.raises(ValueError, match=r"mean: expected shape \(2,\)"):
        model.predict(np.zeros(3))
    with pytest.raises(ValueError, match="non-finite"):
        model.predict(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="positive semi-definite|symmetric"):
        model.predict(np.zeros(2), np.array([[1.0, 0.0], [0.0, -1.0]]))
    with pytest.raises(TypeError, match="mean: expected a 1-D numpy array of float64, got a int64"):
        model.predict(np.array([1, 2]))
    with pytest.raises(TypeError, match="x: expected a 2-D"):
        model.add_samples([[0.0, 1.0]], np.zeros((1, 2)))
    with pytest.raises(ValueError, match="y: expected shape"):
        model.add_samples(np.zeros((3, 2)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="covs: expected shape"):
        model.predict_batch(np.zeros((2, 2)), np.zeros((2, 3, 3)))
    with pytest.raises(RuntimeError, match="samples"):
        nnddp.NnModel(2, 1).fit()
    with pytest.raises(OSError):
        nnddp.NnModel.load("/nonexistent/model.json")
    with pytest.raises(ValueError):
        nnddp.NnModel.from_json("{not json")
    with pytest.raises(ValueError, match="weights: expected shape"):
        nnddp.Reward.quadratic(np.zeros(2), np.ones(3))


def test_rewards_evaluate_with_their_gradients():
    r = nnddp.Reward.quadratic(np.array([1.0, 0.0]), np.array([2.0, 0.5]))
    x = np.array([0.0, 2.0])
    assert r(x) == pytest.approx(-(2.0 * 1.0 + 0.5 * 4.0))
    assert np.allclose(r.gradient(x), [4.0, -2.0])
    p = nnddp.Reward.pendulum()
    assert p.dim == 4 and p(np.array([1.0, 0.0, 0.0, 0.0])) == 0.0
