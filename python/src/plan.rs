//! Planning from Python: a chain of the package's models with action bounds and rewards
//! on the states (docs/method.md §7), planned by any of the library's planners (DDP, CEM,
//! iLQR, or one refined by another; every criterion) from a point or Gaussian state.

use nnddp::ddp::{CemConfig, Chain, DdpConfig, IlqrConfig, PlanRequest, PlannerConfig, Process};
use nnddp::nalgebra::DVector;
use nnddp::task::{ActionBounds, Reward as RustReward};
use nnddp::{Gaussian, ProcessModel};
use numpy::PyArray1;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{matrix_of, to_vector, vector_of};
use crate::errors::IntoPy;
use crate::models::{Lwr, NnModel};
use crate::rewards::Reward;

/// A borrowed model of either class.
enum Held<'py> {
    Nn(PyRef<'py, NnModel>),
    Lwr(PyRef<'py, Lwr>),
}

impl Held<'_> {
    fn model(&self) -> &dyn ProcessModel {
        match self {
            Held::Nn(m) => &m.inner,
            Held::Lwr(m) => &m.inner,
        }
    }
}

fn held<'py>(k: usize, obj: &Bound<'py, PyAny>) -> PyResult<Held<'py>> {
    if let Ok(m) = obj.extract::<PyRef<'py, NnModel>>() {
        return Ok(Held::Nn(m));
    }
    if let Ok(m) = obj.extract::<PyRef<'py, Lwr>>() {
        return Ok(Held::Lwr(m));
    }
    Err(PyTypeError::new_err(format!(
        "models[{k}]: expected an NnModel or an Lwr"
    )))
}

/// A planner's settings from a dict `{"ddp" | "cem" | "ilqr": {…}}` over that planner's
/// defaults (DDP's are `ddp`), or `{"refined": {"first": {…}, "then": {…}}}`, a plan
/// refined by a second planner, each part such a dict itself.
pub fn planner_config(
    py: Python<'_>,
    ddp: DdpConfig,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<PlannerConfig> {
    let Some(o) = overrides else {
        return Ok(PlannerConfig::Ddp(ddp));
    };
    let keys: Vec<String> = o.keys().extract()?;
    let base = match keys.as_slice() {
        [k] if k == "ddp" => PlannerConfig::Ddp(ddp),
        [k] if k == "cem" => PlannerConfig::Cem(CemConfig::default()),
        [k] if k == "ilqr" => PlannerConfig::Ilqr(IlqrConfig::default()),
        [k] if k == "refined" => return refined(py, ddp, &o.get_item("refined")?),
        _ => {
            return Err(PyValueError::new_err(format!(
                "planner: one of \"ddp\", \"cem\", \"ilqr\" or \"refined\", got {keys:?}"
            )));
        }
    };
    crate::json::settings(py, "planner", &base, Some(o))
}

/// `{"first": {…}, "then": {…}}`: both parts as [`planner_config`] reads them.
fn refined(
    py: Python<'_>,
    ddp: DdpConfig,
    parts: &Option<Bound<'_, PyAny>>,
) -> PyResult<PlannerConfig> {
    let parts = dict_of("planner.refined", parts)?;
    let keys: Vec<String> = parts.keys().extract()?;
    if keys.len() != 2 || !keys.iter().all(|k| k == "first" || k == "then") {
        return Err(PyValueError::new_err(format!(
            "planner.refined: expected the keys \"first\" and \"then\", got {keys:?}"
        )));
    }
    let part = |name: &str| -> PyResult<Box<PlannerConfig>> {
        let item = parts.get_item(name)?;
        let dict = dict_of(&format!("planner.refined.{name}"), &item)?;
        Ok(Box::new(planner_config(py, ddp, Some(dict))?))
    };
    Ok(PlannerConfig::Refined {
        first: part("first")?,
        then: part("then")?,
    })
}

/// `item` as a dict, or a `ValueError` saying that `what` should be one.
fn dict_of<'a, 'py>(
    what: &str,
    item: &'a Option<Bound<'py, PyAny>>,
) -> PyResult<&'a Bound<'py, PyDict>> {
    item.as_ref()
        .and_then(|d| d.cast::<PyDict>().ok())
        .ok_or_else(|| PyValueError::new_err(format!("{what}: expected a dict")))
}

/// `(actions, value, report)`: the plan of `a_0 … a_{N−1}` for the chain of `models`
/// (model `n` maps `[x_n; a_n]` to `x_{n+1}`), `bounds[n] = (lower, upper)` of `a_n`,
/// `rewards[k]` on `x_k` (`N + 1` entries, `None` where a state has none), from `x0`
/// (with covariance `x0_cov`, a point without). `planner` is a dict over
/// `PlannerConfig` (default: the paper's DDP with a line search, `{"ddp": {…}}`), `value`
/// the plan's criterion, `report` the planner's report as a dict.
#[pyfunction]
#[pyo3(signature = (models, bounds, rewards, x0, *, x0_cov=None, planner=None, seed=0))]
#[allow(clippy::type_complexity, clippy::too_many_arguments)]
pub fn plan<'py>(
    py: Python<'py>,
    models: Vec<Bound<'py, PyAny>>,
    bounds: Vec<(Bound<'py, PyAny>, Bound<'py, PyAny>)>,
    rewards: Vec<Option<PyRef<'py, Reward>>>,
    x0: &Bound<'py, PyAny>,
    x0_cov: Option<&Bound<'py, PyAny>>,
    planner: Option<&Bound<'py, PyDict>>,
    seed: u64,
) -> PyResult<(
    Vec<Bound<'py, PyArray1<f64>>>,
    Option<f64>,
    Bound<'py, PyAny>,
)> {
    let n = models.len();
    if bounds.len() != n || rewards.len() != n + 1 {
        return Err(PyValueError::new_err(format!(
            "{n} models need {n} bounds and {} rewards, got {} and {}",
            n + 1,
            bounds.len(),
            rewards.len()
        )));
    }
    let held = models
        .iter()
        .enumerate()
        .map(|(k, m)| held(k, m))
        .collect::<PyResult<Vec<_>>>()?;
    let action_bounds = bounds
        .iter()
        .enumerate()
        .map(|(k, (lo, hi))| {
            let lo = vector_of(&format!("bounds[{k}] lower"), lo, None)?;
            let hi = vector_of(&format!("bounds[{k}] upper"), hi, Some(lo.len()))?;
            ActionBounds::new(lo, hi).py_err(py)
        })
        .collect::<PyResult<Vec<_>>>()?;
    let mean = vector_of("x0", x0, None)?;
    let state = match x0_cov {
        None => Gaussian::point(mean),
        Some(c) => Gaussian::new(
            mean.clone(),
            matrix_of("x0_cov", c, Some(mean.len()), Some(mean.len()))?,
        ),
    }
    .py_err(py)?;
    let mut dims = vec![state.dim()];
    dims.extend(held.iter().map(|h| h.model().output_dim()));
    let processes = held
        .iter()
        .zip(&action_bounds)
        .map(|(h, b)| Process {
            model: h.model(),
            bounds: b,
        })
        .collect();
    let rewards: Vec<Option<&dyn RustReward>> = rewards
        .iter()
        .map(|r| r.as_ref().map(|r| r.inner.as_ref()))
        .collect();
    let chain = Chain::new(&dims, processes, rewards).py_err(py)?;
    let config = planner_config(py, DdpConfig::default(), planner)?;
    let planner = config.build().py_err(py)?;
    let plan = planner
        .plan(&chain, &PlanRequest::new(0, state).with_seed(seed))
        .py_err(py)?;
    let actions = plan
        .actions
        .into_iter()
        .map(|a: DVector<f64>| to_vector(py, a))
        .collect();
    Ok((actions, plan.value, crate::json::to_py(py, &plan.report)?))
}
