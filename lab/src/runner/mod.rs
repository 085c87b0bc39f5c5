//! The runner of any task, decomposed or time-stepped: every arm — the learned networks,
//! LWR, the same planner on the true dynamics, random actions — on the same seeds, each
//! seed a resumable [`Trial`]; per-episode CSV, trajectories, plots and a summary; one
//! trial at a time and a merge of their logs for a cluster.
//!
//! A study is a task (how to make it, its exact models) and a serialisable
//! [`StudyConfig`] (models, learner, planner, episodes, seeds, arms), so a study of a
//! built-in task is a configuration file (the `step_study` binary) and a user's own task
//! needs only the task and its true model: a step task ([`StepStudy::new`], run as the
//! [`Stepwise`] task under a receding horizon) or a decomposed one ([`Study::decomposed`],
//! with [`StudyConfig::decomposed`]). The cost the summary reports is the task's `cost`
//! outcome where it has one, else minus the return.
//!
//! ```no_run
//! # use nnddp_lab::runner::{StepStudy, StudyConfig, write_outputs, Pose};
//! # fn run<T: nnddp::task::StepTask + Send + 'static>(make: fn() -> T, exact: fn(&T) -> nnddp::analytic::FnModel) -> nnddp_lab::AppResult {
//! let study = StepStudy::new("mine", make, exact, StudyConfig::default());
//! let runs = study.run_all("out/mine".as_ref())?;
//! let late = study.config.late.clone();
//! let summary = write_outputs("out/mine".as_ref(), "mine", &runs, late, Pose::FIRST_COMPONENT)?;
//! # Ok(()) }
//! ```

mod config;
mod figures;

use std::path::{Path, PathBuf};

use nnddp::analytic::FnModel;
use nnddp::ddp::PlannerConfig;
use nnddp::nn::NnConfig;
use nnddp::rl::{
    EpisodeLog, EpisodeRecord, FixedModel, LearnerConfig, ModelKind, OnlineLearner, OnlineModel,
    Trial, TrialConfig, check_episode_sequence, shared_model_health,
};
use nnddp::task::{DecomposedTask, StepTask, Stepwise};
use serde::Serialize;

use crate::AppResult;

pub use config::{ARMS, Arm, EnsembleArm, PlannerPreset, StudyConfig, control_planner};
pub use figures::{Pose, write_outputs};

/// Makes a fresh task.
pub type MakeTask<D> = dyn Fn() -> AppResult<D> + Sync;

/// A task's exact models, one per distinct model index.
pub type TrueModels<D> = dyn Fn(&D) -> Vec<OnlineModel> + Sync;

/// A study of a task: how to make it, its exact models (the true-model arm), and its
/// settings.
pub struct Study<D> {
    /// The study's name (in setups, plots and the summary).
    pub name: String,
    /// A fresh task.
    pub make_task: Box<MakeTask<D>>,
    /// The task's exact models, one per distinct [`DecomposedTask::model_index`] (the
    /// true-model arm).
    pub true_models: Box<TrueModels<D>>,
    /// Its settings.
    pub config: StudyConfig,
}

/// A study of a time-stepped task, run as the [`Stepwise`] decomposed task.
pub type StepStudy<T> = Study<Stepwise<T>>;

/// One arm on one seed.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// The arm.
    pub arm: &'static str,
    /// The seed.
    pub seed: u64,
    /// Its episodes.
    pub records: Vec<EpisodeRecord>,
}

#[derive(Serialize)]
struct Setup<'a> {
    nnddp: &'a str,
    bench: &'a str,
    arm: &'a str,
    learner: LearnerConfig,
    planner: &'a PlannerConfig,
    nn: Option<&'a NnConfig>,
    ensemble: Option<EnsembleArm>,
}

impl<T: StepTask + 'static> Study<Stepwise<T>> {
    /// A study named `name` of the step tasks `make_task` makes, whose exact step is
    /// `true_model`.
    pub fn new(
        name: &str,
        make_task: impl Fn() -> T + Sync + 'static,
        true_model: impl Fn(&T) -> FnModel + Sync + 'static,
        config: StudyConfig,
    ) -> Self {
        Study {
            name: name.to_string(),
            make_task: Box::new(move || Ok(Stepwise::new(make_task())?)),
            true_models: Box::new(move |task: &Stepwise<T>| {
                vec![OnlineModel::new(FixedModel::new(true_model(task.task())))]
            }),
            config,
        }
    }
}

impl<D: DecomposedTask + 'static> Study<D> {
    /// A study named `name` of the decomposed tasks `make_task` makes, whose exact models
    /// `true_models` gives (e.g. [`FixedModel`]s of known dynamics).
    pub fn decomposed(
        name: &str,
        make_task: impl Fn() -> AppResult<D> + Sync + 'static,
        true_models: impl Fn(&D) -> Vec<OnlineModel> + Sync + 'static,
        config: StudyConfig,
    ) -> Self {
        Study {
            name: name.to_string(),
            make_task: Box::new(make_task),
            true_models: Box::new(true_models),
            config,
        }
    }

    /// The learner settings of `arm` on `seed`: the study's, or for the true-model and
    /// random arms the same without calibration, change prediction or angle projection
    /// (and random actions throughout for the random arm).
    fn learner_config(&self, arm: Arm, seed: u64) -> LearnerConfig {
        let c = &self.config;
        let config = LearnerConfig { seed, ..c.learner };
        match arm {
            Arm::Nn | Arm::Lwr => config,
            Arm::True | Arm::Random => LearnerConfig {
                random_episodes: if arm == Arm::Random { c.episodes } else { 0 },
                predict_change: false,
                project_angles: false, // the true model's angles are on the circle already
                calibration: None,
                ..config
            },
        }
    }

    /// The learner and models of `arm` on `task`.
    fn learner(&self, arm: Arm, seed: u64, task: &D) -> AppResult<OnlineLearner> {
        let config = self.learner_config(arm, seed);
        Ok(match arm {
            Arm::Nn => OnlineLearner::new(task, &self.nn_kind(), config)?,
            Arm::Lwr => OnlineLearner::new(task, &ModelKind::lwr(), config)?,
            Arm::True | Arm::Random => {
                OnlineLearner::with_models(task, (self.true_models)(task), config)?
            }
        })
    }

    /// What a trial of `arm` records as its setup (a resumed or merged trial must match).
    fn setup(&self, arm: Arm, seed: u64) -> Setup<'_> {
        let c = &self.config;
        Setup {
            nnddp: env!("CARGO_PKG_VERSION"),
            bench: &self.name,
            arm: arm.as_str(),
            learner: self.learner_config(arm, seed),
            planner: &c.planner,
            nn: (arm == Arm::Nn).then_some(&c.nn),
            ensemble: c.ensemble.filter(|_| arm == Arm::Nn),
        }
    }

    /// The networks' model kind: one network or an ensemble of them.
    fn nn_kind(&self) -> ModelKind {
        let nn = Box::new(self.config.nn.clone());
        match self.config.ensemble {
            Some(e) => ModelKind::Ensemble {
                members: e.members,
                params: nn,
                prior: e.prior,
            },
            None => ModelKind::Nn(nn),
        }
    }

    /// Runs (or resumes) `arm` on `seed` in `dir`.
    pub fn run(&self, arm: Arm, seed: u64, dir: &Path) -> AppResult<Run> {
        let c = &self.config;
        let mut task = (self.make_task)()?;
        let mut learner = self.learner(arm, seed, &task)?;
        let trial = Trial::open(dir, &self.setup(arm, seed))?;
        let planner = c.planner.build()?;
        let options = TrialConfig::new(c.episodes);
        trial.run(
            &mut learner,
            &mut task,
            planner.as_ref(),
            options,
            &mut |_| {},
        )?;
        Ok(Run {
            arm: arm.as_str(),
            seed,
            records: learner.history().to_vec(),
        })
    }

    /// Every trial of the study, arm by arm and seed by seed: trial `K` of `--trial K`.
    pub fn jobs(&self) -> Vec<(Arm, u64)> {
        let c = &self.config;
        c.arms
            .iter()
            .flat_map(|&a| c.seeds.iter().map(move |&s| (a, s)))
            .collect()
    }

    /// Runs (or resumes) trial `k` of [`Study::jobs`] alone, in `out/<arm>/seed_<seed>`
    /// (one task of a cluster's array).
    ///
    /// # Errors
    /// A `k` beyond the last trial; the trial's own errors.
    pub fn run_trial(&self, k: usize, out: &Path) -> AppResult<Run> {
        let jobs = self.jobs();
        let Some(&(arm, seed)) = jobs.get(k) else {
            anyhow::bail!(
                "trial {k} does not exist: the study has {} (0-{})",
                jobs.len(),
                jobs.len().saturating_sub(1)
            );
        };
        self.run(arm, seed, &trial_dir(out, arm, seed))
    }

    /// The runs of every trial, read from their logs without running anything (the merge
    /// after a cluster's array): each log must hold the study's setup and all its episodes.
    ///
    /// # Errors
    /// A trial missing or unfinished (naming its `--trial K`), a log of another setup, log
    /// and I/O errors.
    pub fn collect(&self, out: &Path) -> AppResult<Vec<Run>> {
        let episodes = self.config.episodes;
        let mut runs = Vec::new();
        for (k, (arm, seed)) in self.jobs().into_iter().enumerate() {
            let dir = trial_dir(out, arm, seed);
            let name = format!("{} seed {seed} (trial {k})", arm.as_str());
            if !dir.join(Trial::LOG).is_file() {
                anyhow::bail!("{name}: no log in {}", dir.display());
            }
            let log = EpisodeLog::with_setup(dir.join(Trial::LOG), &self.setup(arm, seed))
                .map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
            let mut records = log.load()?;
            check_episode_sequence(&records).map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
            if records.len() < episodes {
                anyhow::bail!("{name}: {} of {episodes} episodes logged", records.len());
            }
            records.truncate(episodes);
            runs.push(Run {
                arm: arm.as_str(),
                seed,
                records,
            });
        }
        Ok(runs)
    }

    /// Every configured arm on every seed, two at a time (one per core), each in
    /// `out/<arm>/seed_<seed>`.
    pub fn run_all(&self, out: &Path) -> AppResult<Vec<Run>>
    where
        D: Send,
        Self: Sync,
    {
        let jobs = self.jobs();
        let next = std::sync::atomic::AtomicUsize::new(0);
        let results = std::sync::Mutex::new(Vec::new());
        std::thread::scope(|scope| {
            for _ in 0..2 {
                scope.spawn(|| {
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                        let Some(&(arm, seed)) = jobs.get(i) else {
                            break;
                        };
                        let r = self
                            .run(arm, seed, &trial_dir(out, arm, seed))
                            .map_err(|e| format!("{} seed {seed}: {e:#}", arm.as_str()));
                        results.lock().expect("no panic holding it").push((i, r));
                    }
                });
            }
        });
        let mut results = results.into_inner().expect("threads joined");
        results.sort_by_key(|(i, _)| *i);
        results
            .into_iter()
            .map(|(_, r)| r.map_err(anyhow::Error::msg))
            .collect()
    }
}

/// The folder of `arm`'s trial on `seed` in a study's `out`.
pub fn trial_dir(out: &Path, arm: Arm, seed: u64) -> PathBuf {
    out.join(arm.as_str()).join(format!("seed_{seed}"))
}

/// An episode's cost: the task's `cost` outcome where it reports one (the control tasks,
/// on Gymnasium's scale), else minus its return.
pub fn cost(r: &EpisodeRecord) -> f64 {
    r.outcome("cost").unwrap_or(-r.total_reward)
}

/// An episode's named outcome (0 when the task does not report it).
pub fn outcome(r: &EpisodeRecord, name: &str) -> f64 {
    r.outcome(name).unwrap_or(0.0)
}

/// Planning seconds per control step of an episode.
pub fn plan_seconds_per_step(r: &EpisodeRecord) -> f64 {
    r.timings.plan / r.actions.len().max(1) as f64
}

/// The models' one-step RMS error per state dimension and ±2σ coverage over `records`,
/// every process's checks pooled (`None` where they never predicted): a step task's one
/// shared model, or a decomposed task's models together.
pub fn one_step(records: &[EpisodeRecord]) -> Option<(Vec<f64>, f64)> {
    let steps = records.iter().map(|r| r.actions.len()).max().unwrap_or(0);
    let all: Vec<usize> = (0..steps).collect();
    let h = shared_model_health(records, 0, &all);
    (h.checked > 0).then_some((h.rms, h.coverage_2sigma))
}
