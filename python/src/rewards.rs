//! Rewards the planner knows, built from Python: a quadratic one, and the library's
//! rewards of Gymnasium's control tasks.

use std::sync::Arc;

use nnddp::nalgebra::{DMatrix, DVector};
use nnddp::task::{QuadraticReward, Reward as RustReward};
use numpy::PyArray1;
use pyo3::prelude::*;

use crate::arrays::{to_vector, vector_of};
use crate::errors::IntoPy;

/// A reward on a state (or on `[x; u]` for a step's reward), with its gradient.
#[pyclass(module = "nnddp", frozen)]
#[derive(Clone)]
pub struct Reward {
    pub(crate) inner: Arc<dyn RustReward>,
    pub(crate) name: String,
}

impl Reward {
    fn new(inner: impl RustReward + 'static, name: String) -> Self {
        Reward {
            inner: Arc::new(inner),
            name,
        }
    }
}

#[pymethods]
impl Reward {
    /// A reward on `dim`-dimensional states from a Python function `value(x) -> float` and
    /// optionally its gradient `gradient(x) -> array` (else central differences).
    /// Planning calls back into Python for every evaluation: for prototyping, and for
    /// the gradient-free planner (`{"cem": {}}`) where a gradient is not needed.
    #[staticmethod]
    #[pyo3(signature = (dim, value, gradient=None))]
    fn from_function(dim: usize, value: Py<PyAny>, gradient: Option<Py<PyAny>>) -> Self {
        Reward::new(
            FunctionReward {
                dim,
                value,
                gradient,
            },
            "from_function".into(),
        )
    }

    /// `−Σ_i w_i (x_i − target_i)²`, `w_i ≥ 0`.
    #[staticmethod]
    fn quadratic(
        py: Python<'_>,
        target: &Bound<'_, PyAny>,
        weights: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let t = vector_of("target", target, None)?;
        let w = vector_of("weights", weights, Some(t.len()))?;
        let name = format!("quadratic({t:?}, {w:?})").replace('\n', "");
        let r = QuadraticReward::target(t, &w).py_err(py)?;
        Ok(Reward::new(r, name))
    }

    /// `−(θ² + 0.1 θ̇² + 0.001 u²)` on `[cos θ, sin θ, θ̇, u]`: Gymnasium's Pendulum-v1
    /// step reward.
    #[staticmethod]
    fn pendulum() -> Self {
        Reward::new(nnddp::control::PendulumReward, "pendulum".into())
    }

    /// The cart-pole swing-up's planner rewards (`nnddp/CartPoleSwingUp-v0`, default
    /// settings): `(step reward on [x; u], terminal reward on x)`, PILCO's saturating
    /// cost with the track's penalty folded in.
    #[staticmethod]
    fn cartpole_swingup(py: Python<'_>) -> PyResult<(Self, Self)> {
        let task = nnddp::control::CartPoleSwingUp::new(Default::default()).py_err(py)?;
        let (step, terminal) = task.planning_rewards();
        Ok((
            Reward::new(step, "cartpole_swingup".into()),
            Reward::new(terminal, "cartpole_swingup_terminal".into()),
        ))
    }

    /// `−0.1 u²` on `[p, v, u]`: MountainCarContinuous-v0's step reward.
    #[staticmethod]
    fn mountain_car_action(py: Python<'_>) -> PyResult<Self> {
        let q = DMatrix::from_diagonal(&DVector::from_vec(vec![0.0, 0.0, 0.1]));
        let r = QuadraticReward::quadratic(DVector::zeros(3), q).py_err(py)?;
        Ok(Reward::new(r, "mountain_car_action".into()))
    }

    /// `100 [p ≥ 0.45, v ≥ 0]` on the state a step reaches: MountainCarContinuous-v0's
    /// goal reward (an arrival reward).
    #[staticmethod]
    fn mountain_car_goal() -> Self {
        Reward::new(
            nnddp::control::mountain_car::GoalReward,
            "mountain_car_goal".into(),
        )
    }

    /// The dimension of the state the reward takes.
    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim()
    }

    /// `R(x)`.
    fn __call__(&self, py: Python<'_>, x: &Bound<'_, PyAny>) -> PyResult<f64> {
        let x = vector_of("x", x, Some(self.inner.dim()))?;
        self.inner.value(&x).py_err(py)
    }

    /// `∇R(x)`.
    fn gradient<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'_, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = vector_of("x", x, Some(self.inner.dim()))?;
        Ok(to_vector(py, self.inner.gradient(&x).py_err(py)?))
    }

    fn __repr__(&self) -> String {
        format!("Reward.{}", self.name)
    }
}

/// A reward given as a Python function `f(x) -> float`, with its gradient `g(x)` or, by
/// default, central differences of `f` (step `1e-6 · max(1, |x_i|)`); the Hessian is the
/// library's difference of the gradient.
struct FunctionReward {
    dim: usize,
    value: Py<PyAny>,
    gradient: Option<Py<PyAny>>,
}

/// A Python exception raised by a reward function, carried through nnddp's error.
fn reward_error(e: PyErr) -> nnddp::Error {
    nnddp::Error::user("python reward", e)
}

impl FunctionReward {
    /// `f(x)`, with the GIL the caller holds.
    fn call<'py>(py: Python<'py>, f: &Py<PyAny>, x: &DVector<f64>) -> PyResult<Bound<'py, PyAny>> {
        f.bind(py).call1((to_vector(py, x.clone()),))
    }

    fn check(&self, x: &DVector<f64>) -> nnddp::Result<()> {
        if x.len() != self.dim {
            return Err(nnddp::Error::DimensionMismatch {
                what: "python reward state".into(),
                expected: self.dim,
                got: x.len(),
            });
        }
        if x.iter().any(|v| !v.is_finite()) {
            return Err(nnddp::Error::NonFinite {
                what: "python reward state".into(),
            });
        }
        Ok(())
    }
}

impl RustReward for FunctionReward {
    fn dim(&self) -> usize {
        self.dim
    }

    fn value(&self, x: &DVector<f64>) -> nnddp::Result<f64> {
        self.check(x)?;
        let v: f64 =
            Python::attach(|py| Self::call(py, &self.value, x)?.extract()).map_err(reward_error)?;
        if !v.is_finite() {
            return Err(nnddp::Error::NonFinite {
                what: "python reward value".into(),
            });
        }
        Ok(v)
    }

    fn gradient(&self, x: &DVector<f64>) -> nnddp::Result<DVector<f64>> {
        self.check(x)?;
        let Some(g) = &self.gradient else {
            let mut grad = DVector::zeros(self.dim);
            let mut p = x.clone();
            for i in 0..self.dim {
                let h = 1e-6 * x[i].abs().max(1.0);
                p[i] = x[i] + h;
                let up = self.value(&p)?;
                p[i] = x[i] - h;
                let down = self.value(&p)?;
                p[i] = x[i];
                grad[i] = (up - down) / (2.0 * h);
            }
            return Ok(grad);
        };
        let v: Vec<f64> =
            Python::attach(|py| Self::call(py, g, x)?.call_method0("tolist")?.extract())
                .map_err(reward_error)?;
        if v.len() != self.dim {
            return Err(nnddp::Error::DimensionMismatch {
                what: "python reward gradient".into(),
                expected: self.dim,
                got: v.len(),
            });
        }
        Ok(DVector::from_vec(v))
    }
}
