//! The runner of time-stepped tasks: every arm — the learned networks, LWR, the same
//! planner on the true dynamics, random actions — on the same seeds, each seed a resumable
//! [`Trial`] on the [`Stepwise`] task with the receding-horizon learner; per-episode CSV,
//! trajectories, plots and a summary.
//!
//! A study is a task (how to make it, its exact step as a model) and a serialisable
//! [`StepStudyConfig`] (models, learner, planner, episodes, seeds, arms), so a study of a
//! built-in task is a configuration file (the `step_study` binary) and a user's own task
//! needs only its `StepTask` and its true model:
//!
//! ```no_run
//! # use nnddp_lab::runner::{StepStudy, StepStudyConfig, write_outputs, Pose};
//! # fn run<T: nnddp::task::StepTask + Send + 'static>(make: fn() -> T, exact: fn(&T) -> nnddp::analytic::FnModel) -> nnddp_lab::AppResult {
//! let study = StepStudy::new("mine", make, exact, StepStudyConfig::default());
//! let runs = study.run_all("out/mine".as_ref())?;
//! let late = study.config.late.clone();
//! let summary = write_outputs("out/mine".as_ref(), "mine", &runs, late, Pose::FIRST_COMPONENT)?;
//! # Ok(()) }
//! ```

mod figures;

use std::path::{Path, PathBuf};

use nnddp::analytic::FnModel;
use nnddp::ddp::{CemConfig, Criterion, DdpConfig, IlqrConfig, PlannerConfig};
use nnddp::nn::NnConfig;
use nnddp::rl::{
    EpisodeLog, EpisodeRecord, FixedModel, LearnerConfig, ModelKind, OnlineLearner, OnlineModel,
    Trial, TrialConfig, check_episode_sequence, shared_model_health,
};
use nnddp::task::{StepTask, Stepwise};
use serde::{Deserialize, Serialize};

use crate::AppResult;

pub use figures::{Pose, write_outputs};

/// The arms, in the order of every table and plot.
pub const ARMS: [&str; 4] = ["nn", "lwr", "true", "random"];

/// One arm of a study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Arm {
    /// The learned networks (one network, or an ensemble: [`StepStudyConfig::ensemble`]).
    Nn,
    /// Locally weighted regression, the paper's baseline.
    Lwr,
    /// The same planner on the task's exact dynamics.
    True,
    /// Uniform random actions.
    Random,
}

impl Arm {
    /// Every arm, in the order of [`ARMS`].
    pub const ALL: [Arm; 4] = [Arm::Nn, Arm::Lwr, Arm::True, Arm::Random];

    /// The arm's name in folders, tables and plots.
    pub fn as_str(self) -> &'static str {
        ARMS[self as usize]
    }

    /// The arms named in `names` (of nn, lwr, true, random), in the order of [`ARMS`].
    ///
    /// # Errors
    /// A name that is not an arm's.
    pub fn parse_list(names: &[String]) -> AppResult<Vec<Arm>> {
        if let Some(bad) = names.iter().find(|n| !ARMS.contains(&n.as_str())) {
            anyhow::bail!("unknown arm {bad:?} (nn, lwr, true or random)");
        }
        Ok(Arm::ALL
            .into_iter()
            .filter(|a| names.iter().any(|n| n == a.as_str()))
            .collect())
    }
}

/// The networks' arm as an ensemble.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EnsembleArm {
    /// Its members.
    pub members: usize,
    /// The scale of each member's randomised prior (`nnddp::Prior`).
    pub prior: f64,
}

/// Everything a study of a step task sets, as one serialisable value (a configuration
/// file of the `step_study` binary).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct StepStudyConfig {
    /// The network model's settings.
    pub nn: NnConfig,
    /// The networks' arm as an ensemble (`None`: one network).
    pub ensemble: Option<EnsembleArm>,
    /// The learner of the learned arms (horizon, re-planning, random episodes).
    pub learner: LearnerConfig,
    /// The planner of every arm.
    pub planner: PlannerConfig,
    /// Episodes per seed.
    pub episodes: usize,
    /// The seeds.
    pub seeds: Vec<u64>,
    /// The episodes whose mean cost the summary reports for the learned arms.
    pub late: std::ops::Range<usize>,
    /// The arms to run.
    pub arms: Vec<Arm>,
}

impl Default for StepStudyConfig {
    /// Every arm on seeds 0-2 for 10 episodes (the last 5 reported), a network of 64 × 64,
    /// the receding-horizon learner (horizon 20), and DDP with a line search.
    fn default() -> Self {
        StepStudyConfig {
            nn: NnConfig::default().with_hidden(&[64, 64]),
            ensemble: None,
            learner: LearnerConfig::receding_horizon(20),
            planner: control_planner(&PlannerPreset::default()).expect("a known planner"),
            episodes: 10,
            seeds: vec![0, 1, 2],
            late: 5..10,
            arms: Arm::ALL.to_vec(),
        }
    }
}

/// A study of a step task: how to make the task, its exact step as a model, and its
/// settings.
pub struct StepStudy<T> {
    /// The study's name (in setups, plots and the summary).
    pub name: String,
    /// A fresh task.
    pub make_task: Box<dyn Fn() -> T + Sync>,
    /// The task's exact step as a model (the true-model arm).
    pub true_model: Box<dyn Fn(&T) -> FnModel + Sync>,
    /// Its settings.
    pub config: StepStudyConfig,
}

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

impl<T: StepTask + 'static> StepStudy<T> {
    /// A study named `name` of the tasks `make_task` makes, whose exact step is
    /// `true_model`.
    pub fn new(
        name: &str,
        make_task: impl Fn() -> T + Sync + 'static,
        true_model: impl Fn(&T) -> FnModel + Sync + 'static,
        config: StepStudyConfig,
    ) -> Self {
        StepStudy {
            name: name.to_string(),
            make_task: Box::new(make_task),
            true_model: Box::new(true_model),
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
    fn learner(&self, arm: Arm, seed: u64, task: &Stepwise<T>) -> AppResult<OnlineLearner> {
        let config = self.learner_config(arm, seed);
        Ok(match arm {
            Arm::Nn => OnlineLearner::new(task, &self.nn_kind(), config)?,
            Arm::Lwr => OnlineLearner::new(task, &ModelKind::lwr(), config)?,
            Arm::True | Arm::Random => {
                let model = FixedModel::new((self.true_model)(task.task()));
                OnlineLearner::with_models(task, vec![OnlineModel::new(model)], config)?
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
        let mut task = Stepwise::new((self.make_task)())?;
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

    /// Runs (or resumes) trial `k` of [`StepStudy::jobs`] alone, in `out/<arm>/seed_<seed>`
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
        T: Send,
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

/// An episode's named outcome (0 when the task does not report it).
pub fn outcome(r: &EpisodeRecord, name: &str) -> f64 {
    r.outcome(name).unwrap_or(0.0)
}

/// Planning seconds per control step of an episode.
pub fn plan_seconds_per_step(r: &EpisodeRecord) -> f64 {
    r.timings.plan / r.actions.len().max(1) as f64
}

/// The shared model's one-step RMS error per state dimension and ±2σ coverage over
/// `records` (`None` where it never predicted).
pub fn one_step(records: &[EpisodeRecord]) -> Option<(Vec<f64>, f64)> {
    let steps = records.iter().map(|r| r.actions.len()).max().unwrap_or(0);
    let all: Vec<usize> = (0..steps).collect();
    let h = shared_model_health(records, 0, &all);
    (h.checked > 0).then_some((h.rms, h.coverage_2sigma))
}

/// The control tasks' planner presets: the planner's kind, its iterations per plan (each
/// planner's), its starting guesses and CEM's population.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerPreset {
    /// `ilqr`, `ddp`, `ddp+ilqr`, `cem` or `cem+ilqr`.
    pub kind: String,
    /// Iterations per plan (of the gradient planners; CEM runs 4).
    pub iterations: usize,
    /// Starting guesses (the warm start and random ones).
    pub guesses: usize,
    /// CEM's samples per iteration.
    pub population: usize,
    /// iLQR returns its feedback law (for `WarmStart::Feedback`).
    pub feedback_law: bool,
    /// What CEM maximises (the gradient planners use their defaults).
    pub criterion: Criterion,
    /// The correlation of CEM's noise from step to step (`CemConfig::correlation`).
    pub correlation: f64,
}

impl Default for PlannerPreset {
    /// The paper's gradient ascent with a line search, 5 iterations from 3 guesses.
    fn default() -> Self {
        PlannerPreset {
            kind: "ddp".into(),
            iterations: 5,
            guesses: 3,
            population: 24,
            feedback_law: false,
            criterion: Criterion::Sum,
            correlation: 0.0,
        }
    }
}

/// The planner of a [`PlannerPreset`]: iLQR (`ilqr`), the paper's gradient ascent with a
/// line search (`ddp`), CEM (`cem`), or either of the last two refined by iLQR
/// (`ddp+ilqr`, `cem+ilqr`).
///
/// # Errors
/// An unknown kind.
pub fn control_planner(preset: &PlannerPreset) -> AppResult<PlannerConfig> {
    let ilqr = IlqrConfig {
        max_iterations: preset.iterations,
        initial_guesses: preset.guesses,
        feedback_law: preset.feedback_law,
        ..IlqrConfig::default()
    };
    let ddp = DdpConfig {
        max_iterations: preset.iterations,
        initial_guesses: preset.guesses,
        ..DdpConfig::receding_horizon()
    };
    let cem = CemConfig {
        criterion: preset.criterion,
        correlation: preset.correlation,
        population: preset.population,
        elites: 4,
        max_iterations: 4,
        initial_guesses: preset.guesses,
        ..CemConfig::default()
    };
    let refine = Box::new(PlannerConfig::Ilqr(IlqrConfig {
        initial_guesses: 1,
        ..ilqr
    }));
    Ok(match preset.kind.as_str() {
        "ilqr" => PlannerConfig::Ilqr(ilqr),
        "ddp" => PlannerConfig::Ddp(ddp),
        "cem" => PlannerConfig::Cem(cem),
        "ddp+ilqr" => PlannerConfig::Refined {
            first: Box::new(PlannerConfig::Ddp(ddp)),
            then: refine,
        },
        "cem+ilqr" => PlannerConfig::Refined {
            first: Box::new(PlannerConfig::Cem(cem)),
            then: refine,
        },
        other => anyhow::bail!("unknown planner {other:?} (ilqr, ddp, ddp+ilqr, cem or cem+ilqr)"),
    })
}
