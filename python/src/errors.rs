//! nnddp's errors as Python exceptions: `ValueError` for bad shapes, values, settings and
//! files' contents, `RuntimeError` for failed fits and states that forbid a call,
//! `OSError` for files; a Python exception raised inside a callback (a Gymnasium
//! environment's `step`) comes back as itself.

use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

/// The Python exception for `e`.
pub fn to_py(py: Python<'_>, e: nnddp::Error) -> PyErr {
    if let Some(original) = e.task_error::<PyErr>() {
        return original.clone_ref(py);
    }
    let message = e.to_string();
    match e {
        nnddp::Error::Io(_) => PyOSError::new_err(message),
        nnddp::Error::NotEnoughSamples { .. }
        | nnddp::Error::InvalidState { .. }
        | nnddp::Error::Task { .. }
        | nnddp::Error::User { .. } => PyRuntimeError::new_err(message),
        _ => PyValueError::new_err(message),
    }
}

/// `to_py` for results.
pub trait IntoPy<T> {
    /// The result with its error as a Python exception.
    fn py_err(self, py: Python<'_>) -> PyResult<T>;
}

impl<T> IntoPy<T> for nnddp::Result<T> {
    fn py_err(self, py: Python<'_>) -> PyResult<T> {
        self.map_err(|e| to_py(py, e))
    }
}
