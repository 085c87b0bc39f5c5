//! `nnddp` for Python: the library's learned models on numpy arrays, rewards the planner
//! knows, and the on-line learner on any Gymnasium environment with `Box` spaces. The
//! Python package (`python/nnddp/`) re-exports these and adds typed stubs.

use pyo3::prelude::*;

mod arrays;
mod control;
mod env_task;
mod errors;
mod json;
mod learner;
mod models;
mod plan;
mod pour;
mod rewards;

#[pymodule]
fn _nnddp(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<models::NnModel>()?;
    m.add_class::<models::Lwr>()?;
    m.add_class::<rewards::Reward>()?;
    m.add_class::<learner::Learner>()?;
    m.add_class::<pour::PourTask>()?;
    m.add_class::<control::ControlTask>()?;
    m.add_function(wrap_pyfunction!(plan::plan, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
