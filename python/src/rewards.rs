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
        Ok(to_vector(py, &self.inner.gradient(&x).py_err(py)?))
    }

    fn __repr__(&self) -> String {
        format!("Reward.{}", self.name)
    }
}
