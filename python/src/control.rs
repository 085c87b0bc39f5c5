//! The library's time-stepped control tasks (`nnddp::control`), one step at a time, for
//! the Gymnasium environments `nnddp/Pendulum-v1`, `nnddp/CartPoleSwingUp-v0` and
//! `nnddp/MountainCarContinuous-v0` (`python/nnddp/envs.py`): the cart-pole swing-up is
//! not among Gymnasium's, and the other two are the Rust copies its tests check step for
//! step against Gymnasium's own, for cross-checks.

use nnddp::control::{CartPoleConfig, CartPoleSwingUp, MountainCar, Pendulum, PendulumConfig};
use nnddp::task::StepTask;
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{to_vector, vector_of};
use crate::errors::IntoPy;
use crate::json::settings;

/// One of the library's control tasks.
#[pyclass(module = "nnddp")]
pub struct ControlTask {
    inner: Box<dyn StepTask + Send + Sync>,
    name: String,
}

#[pymethods]
impl ControlTask {
    /// `name` is `"pendulum"`, `"cartpole_swingup"` or `"mountain_car"`; `config` (a dict)
    /// overrides the task's settings (`PendulumConfig`, `CartPoleConfig`).
    #[new]
    #[pyo3(signature = (name, config=None))]
    fn new(py: Python<'_>, name: &str, config: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let inner: Box<dyn StepTask + Send + Sync> = match name {
            "pendulum" => {
                let c = settings(py, "pendulum config", &PendulumConfig::default(), config)?;
                Box::new(Pendulum::new(c).py_err(py)?)
            }
            "cartpole_swingup" => {
                let c = settings(py, "cart-pole config", &CartPoleConfig::default(), config)?;
                Box::new(CartPoleSwingUp::new(c).py_err(py)?)
            }
            "mountain_car" if config.is_none() => Box::new(MountainCar::gymnasium()),
            other => {
                return Err(PyValueError::new_err(format!(
                    "name: \"pendulum\", \"cartpole_swingup\" or \"mountain_car\" (no config), got {other:?}"
                )));
            }
        };
        Ok(ControlTask {
            inner,
            name: name.into(),
        })
    }

    /// The state dimension.
    #[getter]
    fn state_dim(&self) -> usize {
        self.inner.state_dim()
    }

    /// `(lower, upper)` of the action.
    #[getter]
    fn action_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let b = self.inner.action_bounds();
        (b.lower().as_slice().to_vec(), b.upper().as_slice().to_vec())
    }

    /// The episode's length in steps.
    #[getter]
    fn steps(&self) -> usize {
        self.inner.steps()
    }

    /// The positions of the state's `(cos θ, sin θ)` pairs.
    #[getter]
    fn angles(&self) -> Vec<usize> {
        self.inner.angles().to_vec()
    }

    /// Starts an episode; every random choice follows from `seed`.
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(to_vector(py, self.inner.reset(seed).py_err(py)?))
    }

    /// One step: `(next state, done)`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'_, PyAny>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, bool)> {
        let a = vector_of("action", action, Some(self.inner.action_bounds().dim()))?;
        let step = self.inner.step(&a).py_err(py)?;
        Ok((to_vector(py, step.state), step.done))
    }

    /// The episode's named outcomes so far (its cost or return among them).
    fn outcome(&self) -> Vec<(String, f64)> {
        self.inner.outcome()
    }

    fn __repr__(&self) -> String {
        format!("ControlTask({:?})", self.name)
    }
}
