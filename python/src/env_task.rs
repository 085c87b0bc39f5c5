//! A Gymnasium environment as an nnddp step task: `reset(seed=…)` and `step(action)`
//! called back into Python (the GIL taken for each call only), its `Box` spaces for the
//! dimensions and action bounds, its time limit for the episode's length, and the
//! environment's own reported return kept beside the planner's reward.

use std::sync::Arc;

use nnddp::nalgebra::DVector;
use nnddp::task::{ActionBounds, Reward, Step, StepTask};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::IntoPy;

/// A Gymnasium `Env` seen as a [`StepTask`].
pub struct EnvTask {
    env: Py<PyAny>,
    state_dim: usize,
    bounds: ActionBounds,
    steps: usize,
    reward: Arc<dyn Reward>,
    arrival: Option<Arc<dyn Reward>>,
    terminal: Option<Arc<dyn Reward>>,
    angles: Vec<usize>,
    env_return: f64,
}

/// The planner-known rewards of an environment: on `[x; u]`, on the state a step
/// reaches, on the last state.
pub struct EnvRewards {
    /// On `[x_t; u_t]`.
    pub step: Arc<dyn Reward>,
    /// On `x_{t+1}`.
    pub arrival: Option<Arc<dyn Reward>>,
    /// On `x_T` at the time limit.
    pub terminal: Option<Arc<dyn Reward>>,
}

/// The shape and bounds of a 1-D `gymnasium.spaces.Box`, refusing any other space.
fn box_space(what: &str, space: &Bound<'_, PyAny>) -> PyResult<(Vec<f64>, Vec<f64>)> {
    let kind: String = space.get_type().name()?.extract()?;
    if kind != "Box" {
        return Err(PyValueError::new_err(format!(
            "{what}: nnddp learns continuous spaces (gymnasium.spaces.Box), got {kind}"
        )));
    }
    let shape: Vec<usize> = space.getattr("shape")?.extract()?;
    if shape.len() != 1 || shape[0] == 0 {
        return Err(PyValueError::new_err(format!(
            "{what}: a 1-D Box is needed, got shape {shape:?}"
        )));
    }
    let as_list = |name: &str| -> PyResult<Vec<f64>> {
        space.getattr(name)?.call_method0("tolist")?.extract()
    };
    Ok((as_list("low")?, as_list("high")?))
}

impl EnvTask {
    /// Wraps `env` with its planner-known `rewards`; `steps` defaults to the
    /// environment's time limit.
    pub fn new(
        py: Python<'_>,
        env: Py<PyAny>,
        rewards: EnvRewards,
        steps: Option<usize>,
        angles: Vec<usize>,
    ) -> PyResult<Self> {
        let e = env.bind(py);
        let (low, _) = box_space("observation_space", &e.getattr("observation_space")?)?;
        let (lo, hi) = box_space("action_space", &e.getattr("action_space")?)?;
        let bounds = ActionBounds::new(DVector::from_vec(lo), DVector::from_vec(hi)).py_err(py)?;
        let limit = e
            .getattr("spec")
            .ok()
            .filter(|s| !s.is_none())
            .and_then(|s| s.getattr("max_episode_steps").ok())
            .and_then(|m| m.extract::<usize>().ok());
        let steps = steps.or(limit).ok_or_else(|| {
            PyValueError::new_err(
                "steps: the environment has no time limit (spec.max_episode_steps); give steps=",
            )
        })?;
        Ok(EnvTask {
            env,
            state_dim: low.len(),
            bounds,
            steps,
            reward: rewards.step,
            arrival: rewards.arrival,
            terminal: rewards.terminal,
            angles,
            env_return: 0.0,
        })
    }

    /// An observation as a state of the task's dimension, finite.
    fn state(&self, obs: &Bound<'_, PyAny>) -> PyResult<DVector<f64>> {
        let np = obs.py().import("numpy")?;
        let flat: Vec<f64> = np
            .call_method1("asarray", (obs, "float64"))?
            .call_method0("ravel")?
            .call_method0("tolist")?
            .extract()?;
        if flat.len() != self.state_dim || flat.iter().any(|v| !v.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "observation: expected {} finite numbers, got {flat:?}",
                self.state_dim
            )));
        }
        Ok(DVector::from_vec(flat))
    }

    fn call_reset(&mut self, seed: u64) -> PyResult<DVector<f64>> {
        Python::attach(|py| {
            let kwargs = PyDict::new(py);
            kwargs.set_item("seed", seed)?;
            let out = self.env.bind(py).call_method("reset", (), Some(&kwargs))?;
            self.state(&out.get_item(0)?)
        })
    }

    fn call_step(&mut self, action: &DVector<f64>) -> PyResult<Step> {
        Python::attach(|py| {
            let np = py.import("numpy")?;
            let a = np.call_method1("asarray", (action.as_slice().to_vec(), "float64"))?;
            let out = self.env.bind(py).call_method1("step", (a,))?;
            let reward: f64 = out.get_item(1)?.extract()?;
            let terminated: bool = out.get_item(2)?.is_truthy()?;
            self.env_return += reward;
            Ok(Step {
                state: self.state(&out.get_item(0)?)?,
                done: terminated,
            })
        })
    }
}

/// A Python exception raised by the environment, carried through nnddp's error.
fn env_error(e: PyErr) -> nnddp::Error {
    nnddp::Error::task("gymnasium environment", e)
}

impl StepTask for EnvTask {
    fn state_dim(&self) -> usize {
        self.state_dim
    }

    fn action_bounds(&self) -> &ActionBounds {
        &self.bounds
    }

    fn steps(&self) -> usize {
        self.steps
    }

    fn step_reward(&self) -> &dyn Reward {
        self.reward.as_ref()
    }

    fn arrival_reward(&self) -> Option<&dyn Reward> {
        self.arrival.as_deref()
    }

    fn terminal_reward(&self) -> Option<&dyn Reward> {
        self.terminal.as_deref()
    }

    fn reset(&mut self, seed: u64) -> nnddp::Result<DVector<f64>> {
        self.env_return = 0.0;
        self.call_reset(seed).map_err(env_error)
    }

    fn step(&mut self, action: &DVector<f64>) -> nnddp::Result<Step> {
        self.call_step(action).map_err(env_error)
    }

    fn angles(&self) -> &[usize] {
        &self.angles
    }

    /// The environment's own return over the episode, as it reported it.
    fn outcome(&self) -> Vec<(String, f64)> {
        vec![("env_return".to_string(), self.env_return)]
    }
}
