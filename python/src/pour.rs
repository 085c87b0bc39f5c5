//! The pouring task (`nnddp::pour::PourTask`, the paper's Section IV in rapier3d) one
//! decision stage at a time, for the Gymnasium environment `nnddp/Pour-v0`
//! (`python/nnddp/envs.py`): reset with a seed, execute a stage's action, the stages'
//! dimensions and bounds, and the authors' rewards on the states they score.

use nnddp::pour::{PourConfig, PourTask as RustPourTask};
use nnddp::task::DecomposedTask;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{to_vector, vector_of};
use crate::errors::IntoPy;

/// The pouring simulation as a decomposed task.
#[pyclass(module = "nnddp")]
pub struct PourTask {
    inner: RustPourTask,
}

#[pymethods]
impl PourTask {
    /// The scene with the paper's settings (`PourConfig::default`); `config` (a dict)
    /// overrides any of them (e.g. `{"material": {"particles": 60}}`).
    #[new]
    #[pyo3(signature = (config=None))]
    fn new(py: Python<'_>, config: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let c = crate::json::settings(py, "PourTask config", &PourConfig::default(), config)?;
        Ok(PourTask {
            inner: RustPourTask::new(c).py_err(py)?,
        })
    }

    /// The dimensions of the states `x_0 … x_4`.
    #[getter]
    fn state_dims(&self) -> Vec<usize> {
        self.inner.state_dims().to_vec()
    }

    /// `(lower, upper)` of each stage's action.
    #[getter]
    fn action_bounds(&self) -> Vec<(Vec<f64>, Vec<f64>)> {
        self.inner
            .action_bounds()
            .iter()
            .map(|b| (b.lower().as_slice().to_vec(), b.upper().as_slice().to_vec()))
            .collect()
    }

    /// Starts an episode; every random choice follows from `seed`. Returns `x_0`.
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let inner = &mut self.inner;
        let x = py.detach(|| inner.reset(seed)).py_err(py)?;
        Ok(to_vector(py, x))
    }

    /// Executes the current stage's action (within its bounds) and returns the next
    /// state. Releases the GIL while the simulation runs.
    fn execute<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'_, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let a = vector_of("action", action, None)?;
        let inner = &mut self.inner;
        let x = py.detach(|| inner.execute(&a)).py_err(py)?;
        Ok(to_vector(py, x))
    }

    /// The task's reward on state `k` (`None` where it has none).
    fn reward(&self, py: Python<'_>, k: usize, state: &Bound<'_, PyAny>) -> PyResult<Option<f64>> {
        let Some(r) = self.inner.reward(k) else {
            return Ok(None);
        };
        let x = vector_of("state", state, Some(r.dim()))?;
        r.value(&x).py_err(py).map(Some)
    }

    /// The last episode's named outcomes (poured and spilled amounts, particles).
    fn outcome(&self) -> Vec<(String, f64)> {
        self.inner.outcome()
    }
}
