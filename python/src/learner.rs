//! The on-line learner on a Gymnasium environment: the library's receding-horizon loop
//! (`LearnerConfig::receding_horizon`) with a network (or LWR) model of the state change
//! shared by every step, planned by receding-horizon DDP (`DdpConfig::receding_horizon`);
//! every setting overridable by a dict. `run` writes the library's crash-safe, resumable
//! trial folder (episode log and checkpoints) when given one.

use nnddp::ddp::{DdpConfig, Planner};
use nnddp::rl::{
    EpisodeRecord, LearnerConfig, ModelKind, OnlineLearner, Trial, TrialConfig, TrialEvent,
};
use nnddp::task::Stepwise;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::env_task::{EnvRewards, EnvTask};
use crate::errors::IntoPy;
use crate::json::{settings, to_py};
use crate::rewards::Reward;

/// The library's on-line learner on a Gymnasium environment.
#[pyclass(module = "nnddp")]
pub struct Learner {
    learner: OnlineLearner,
    task: Stepwise<EnvTask>,
    planner: Box<dyn Planner + Send + Sync>,
    setup: serde_json::Value,
}

/// What model learns the dynamics: its kind, hidden layers and settings.
struct ModelChoice<'a, 'py> {
    kind: &'a str,
    hidden: Vec<usize>,
    members: usize,
    prior: f64,
    params: Option<&'a Bound<'py, PyDict>>,
}

/// The model kind `choice` names, with its settings overridden by its params.
fn model_kind(py: Python<'_>, choice: ModelChoice<'_, '_>) -> PyResult<ModelKind> {
    let params = choice.params;
    let network = || -> PyResult<Box<nnddp::nn::NnConfig>> {
        let base = nnddp::nn::NnConfig::default().with_hidden(&choice.hidden);
        Ok(Box::new(settings(py, "model params", &base, params)?))
    };
    Ok(match choice.kind {
        "nn" => ModelKind::Nn(network()?),
        "ensemble" => ModelKind::Ensemble {
            members: choice.members,
            params: network()?,
            prior: choice.prior,
        },
        "lwr" => ModelKind::Lwr(settings(
            py,
            "model params",
            &nnddp::lwr::LwrConfig::default(),
            params,
        )?),
        other => {
            return Err(PyValueError::new_err(format!(
                "model: \"nn\", \"ensemble\" or \"lwr\", got {other:?}"
            )));
        }
    })
}

#[pymethods]
impl Learner {
    /// A learner of `env` (a Gymnasium `Env` with `Box` spaces) that plans on `reward`
    /// (on `[x; u]`), `arrival_reward` (on the state a step reaches) and
    /// `terminal_reward` (on the last state) over `horizon` steps. `model` is `"nn"` or `"lwr"`; `model_params`, `learner` and `planner` are
    /// dicts over the library's settings (`NnConfig`/`LwrConfig`, `LearnerConfig`,
    /// `PlannerConfig`); `angles` lists the observation's `(cos θ, sin θ)` pairs.
    #[new]
    #[pyo3(signature = (env, reward, *, arrival_reward=None, terminal_reward=None, horizon=20, model="nn", hidden=vec![64, 64], members=5, prior=0.0, seed=0, steps=None, angles=vec![], model_params=None, learner=None, planner=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        env: Py<PyAny>,
        reward: &Reward,
        arrival_reward: Option<&Reward>,
        terminal_reward: Option<&Reward>,
        horizon: usize,
        model: &str,
        hidden: Vec<usize>,
        members: usize,
        prior: f64,
        seed: u64,
        steps: Option<usize>,
        angles: Vec<usize>,
        model_params: Option<&Bound<'_, PyDict>>,
        learner: Option<&Bound<'_, PyDict>>,
        planner: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let rewards = EnvRewards {
            step: reward.inner.clone(),
            arrival: arrival_reward.map(|r| r.inner.clone()),
            terminal: terminal_reward.map(|r| r.inner.clone()),
        };
        let env_id = env_id(env.bind(py));
        let task = EnvTask::new(py, env, rewards, steps, angles)?;
        let task = Stepwise::new(task).py_err(py)?;
        let choice = ModelChoice {
            kind: model,
            hidden,
            members,
            prior,
            params: model_params,
        };
        let kind = model_kind(py, choice)?;
        let base = LearnerConfig {
            seed,
            ..LearnerConfig::receding_horizon(horizon)
        };
        let config = settings(py, "learner", &base, learner)?;
        let planner_config =
            crate::plan::planner_config(py, DdpConfig::receding_horizon(), planner)?;
        let setup = serde_json::json!({
            "nnddp": env!("CARGO_PKG_VERSION"),
            "env": env_id,
            "reward": reward.name,
            "arrival_reward": arrival_reward.map(|r| r.name.clone()),
            "terminal_reward": terminal_reward.map(|r| r.name.clone()),
            "model": kind,
            "planner": planner_config,
            "learner": config,
        });
        Ok(Learner {
            learner: OnlineLearner::new(&task, &kind, config).py_err(py)?,
            planner: planner_config.build().py_err(py)?,
            task,
            setup,
        })
    }

    /// Runs one episode (planning with the GIL released) and returns its record as a
    /// dict: states, actions, rewards, `total_reward` (the planner-known reward's
    /// return), the model's one-step predictions, fits, timings, and in `outcome` the
    /// environment's own return (`env_return`).
    fn run_episode<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (learner, task, planner) = (&mut self.learner, &mut self.task, self.planner.as_ref());
        let record = py
            .detach(|| learner.run_episode(task, planner))
            .py_err(py)?;
        to_py(py, &record)
    }

    /// Runs until the learner has `episodes` episodes and returns every record. With
    /// `out`, the run is a resumable trial in that folder (episode log, checkpoints
    /// every `checkpoint_every` episodes): a run killed and started again with the same
    /// settings continues where it stopped, equal to one never interrupted. `callback`
    /// is called with each new episode's record; with `progress`, a line per episode
    /// goes to `sys.stderr`.
    #[pyo3(signature = (episodes, *, out=None, checkpoint_every=10, callback=None, progress=false))]
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        episodes: usize,
        out: Option<std::path::PathBuf>,
        checkpoint_every: usize,
        callback: Option<Py<PyAny>>,
        progress: bool,
    ) -> PyResult<Bound<'py, PyList>> {
        let each = OnEpisode {
            callback,
            progress,
            total: episodes,
        };
        match out {
            Some(dir) => self.run_trial(py, dir, checkpoint_every, &each)?,
            None => {
                while self.learner.history().len() < episodes {
                    self.run_episode(py)?;
                    if let Some(record) = self.learner.history().last() {
                        each.call(py, record)?;
                    }
                }
            }
        }
        self.history(py)
    }

    /// Every episode's record so far.
    fn history<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let records = self
            .learner
            .history()
            .iter()
            .map(|r| to_py(py, r))
            .collect::<PyResult<Vec<_>>>()?;
        PyList::new(py, records)
    }

    /// The settings that shape the run (the trial's setup), as a dict.
    #[getter]
    fn setup<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.setup)
    }
}

/// What `run` does after each episode: the user's callback, a progress line.
struct OnEpisode {
    callback: Option<Py<PyAny>>,
    progress: bool,
    total: usize,
}

impl OnEpisode {
    fn call(&self, py: Python<'_>, record: &EpisodeRecord) -> PyResult<()> {
        if self.progress {
            let t = &record.timings;
            let line = format!(
                "episode {}/{}: return {:.3}, planning {:.2} s, training {:.2} s\n",
                record.episode + 1,
                self.total,
                record.total_reward,
                t.plan,
                t.train
            );
            py.import("sys")?
                .getattr("stderr")?
                .call_method1("write", (line,))?;
        }
        if let Some(cb) = &self.callback {
            cb.call1(py, (to_py(py, record)?,))?;
        }
        Ok(())
    }
}

impl Learner {
    fn run_trial(
        &mut self,
        py: Python<'_>,
        dir: std::path::PathBuf,
        checkpoint_every: usize,
        each: &OnEpisode,
    ) -> PyResult<()> {
        let trial = Trial::open(dir, &self.setup).py_err(py)?;
        let options = TrialConfig {
            episodes: each.total,
            checkpoint_every,
        };
        let (learner, task, planner) = (&mut self.learner, &mut self.task, self.planner.as_ref());
        let mut failure: Option<PyErr> = None;
        let result = py.detach(|| {
            trial.run(learner, task, planner, options, &mut |event| {
                if let TrialEvent::Episode { record, .. } = event {
                    Python::attach(|py| {
                        if let Err(e) = each.call(py, record) {
                            failure.get_or_insert(e);
                        }
                    });
                }
            })
        });
        result.py_err(py)?;
        failure.map_or(Ok(()), Err)
    }
}

/// The environment's registered id, if it has one.
fn env_id(env: &Bound<'_, PyAny>) -> Option<String> {
    env.getattr("spec")
        .ok()
        .filter(|s| !s.is_none())?
        .getattr("id")
        .ok()?
        .extract()
        .ok()
}
