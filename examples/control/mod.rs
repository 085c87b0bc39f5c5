//! The shared harness of the control benchmarks (`pendulum`, `cartpole`): every arm —
//! the learned networks, LWR, the same planner on the true dynamics, random actions — on
//! the same seeds, each seed a resumable [`Trial`] on the [`Stepwise`] task with the
//! receding-horizon learner; per-episode CSV, trajectories, plots and a summary.

mod figures;

use std::path::{Path, PathBuf};

use nnddp::analytic::FnModel;
use nnddp::ddp::{
    CemConfig, CemPlanner, Criterion, DdpConfig, DdpPlanner, IlqrConfig, IlqrPlanner, Planner,
    Refined, StepRule,
};
use nnddp::nn::NnParams;
use nnddp::rl::{
    EpisodeRecord, FixedModel, LearnerConfig, ModelKind, OnlineLearner, OnlineModel, Trial,
    TrialOptions, shared_model_health,
};
use nnddp::task::{StepTask, Stepwise};
use serde::Serialize;

pub use figures::{Pose, write_outputs};

/// The result type of the examples.
pub type AppResult<T = ()> = anyhow::Result<T>;

/// The arms, in the order of every table and plot.
pub const ARMS: [&str; 4] = ["nn", "lwr", "true", "random"];

/// A benchmark: how to make the task and its true model, and the learner's settings.
pub struct Bench<T> {
    /// The example's name.
    pub name: &'static str,
    /// A fresh task.
    pub make_task: Box<dyn Fn() -> T + Sync>,
    /// The task's exact step as a model.
    pub true_model: fn(&T) -> FnModel,
    /// The network model's settings.
    pub nn: NnParams,
    /// The networks' arm as an ensemble: its members and their prior's scale (`None`:
    /// one network).
    pub ensemble: Option<(usize, f64)>,
    /// The learner for the learned arms (horizon, re-planning, random episodes).
    pub learner: LearnerConfig,
    /// The planner of every arm, and its settings for the trials' setup files.
    pub planner: (Box<dyn Planner + Sync>, serde_json::Value),
    /// Episodes per seed.
    pub episodes: usize,
    /// The seeds.
    pub seeds: Vec<u64>,
    /// The episodes whose mean cost the summary reports for the learned arms.
    pub late: std::ops::Range<usize>,
    /// The state's pole angle (0 upright) and its drawing, for the plots.
    pub pose: Pose,
}

/// One arm on one seed.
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
    planner: &'a serde_json::Value,
    nn: Option<&'a NnParams>,
    ensemble: Option<(usize, f64)>,
}

impl<T: StepTask + 'static> Bench<T> {
    /// The learner settings and models of `arm` on `task`.
    fn learner(&self, arm: &str, seed: u64, task: &Stepwise<T>) -> AppResult<OnlineLearner> {
        let config = LearnerConfig {
            seed,
            ..self.learner
        };
        let exact = LearnerConfig {
            random_episodes: if arm == "random" { self.episodes } else { 0 },
            predict_change: false,
            project_angles: false, // the true model's angles are on the circle already
            calibration: None,
            ..config
        };
        Ok(match arm {
            "nn" => OnlineLearner::new(task, &self.nn_kind(), config)?,
            "lwr" => OnlineLearner::new(task, &ModelKind::lwr(), config)?,
            _ => {
                let model = FixedModel::new((self.true_model)(task.task()));
                OnlineLearner::with_models(task, vec![OnlineModel::Custom(Box::new(model))], exact)?
            }
        })
    }

    /// The networks' model kind: one network or an ensemble of them.
    fn nn_kind(&self) -> ModelKind {
        match self.ensemble {
            Some((members, prior)) => ModelKind::Ensemble {
                members,
                params: Box::new(self.nn.clone()),
                prior,
            },
            None => ModelKind::Nn(Box::new(self.nn.clone())),
        }
    }

    /// Runs (or resumes) `arm` on `seed` in `dir`.
    fn run(&self, arm: &'static str, seed: u64, dir: &Path) -> AppResult<Run> {
        let mut task = Stepwise::new((self.make_task)())?;
        let mut learner = self.learner(arm, seed, &task)?;
        let setup = Setup {
            nnddp: env!("CARGO_PKG_VERSION"),
            bench: self.name,
            arm,
            learner: *learner.config(),
            planner: &self.planner.1,
            nn: (arm == "nn").then_some(&self.nn),
            ensemble: self.ensemble.filter(|_| arm == "nn"),
        };
        let trial = Trial::open(dir, &setup)?;
        let options = TrialOptions::new(self.episodes);
        let planner = self.planner.0.as_ref();
        trial.run(&mut learner, &mut task, planner, options, &mut |_| {})?;
        Ok(Run {
            arm,
            seed,
            records: learner.history().to_vec(),
        })
    }

    /// Every arm on every seed, two at a time (one per core), each in
    /// `out/<arm>/seed_<seed>`.
    pub fn run_all(&self, out: &Path, arms: &[&'static str]) -> AppResult<Vec<Run>>
    where
        T: Send,
        Self: Sync,
    {
        let jobs: Vec<(&'static str, u64)> = arms
            .iter()
            .flat_map(|&a| self.seeds.iter().map(move |&s| (a, s)))
            .collect();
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
                        let dir: PathBuf = out.join(arm).join(format!("seed_{seed}"));
                        let r = self
                            .run(arm, seed, &dir)
                            .map_err(|e| format!("{arm} seed {seed}: {e}"));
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

/// How the control benchmarks plan: the planner's kind, its iterations per plan (each
/// planner's), its starting guesses and CEM's population.
pub struct PlannerChoice<'a> {
    /// `ilqr`, `ddp`, `ddp+ilqr`, `cem` or `cem+ilqr`.
    pub kind: &'a str,
    /// Iterations per plan (of the gradient planners; CEM runs 4).
    pub iterations: usize,
    /// Starting guesses (the warm start and random ones).
    pub guesses: usize,
    /// CEM's samples per iteration.
    pub population: usize,
    /// iLQR returns its feedback law (for `LearnerConfig::feedback_warm_start`).
    pub feedback_law: bool,
    /// What CEM maximises (the gradient planners use their defaults).
    pub criterion: Criterion,
    /// The correlation of CEM's noise from step to step (`CemConfig::correlation`).
    pub correlation: f64,
}

/// The planner of the control benchmarks: iLQR (`ilqr`), the paper's gradient ascent with
/// a line search (`ddp`), or either refined by iLQR (`ddp+ilqr`, `cem+ilqr`).
pub fn planner(
    choice: PlannerChoice<'_>,
) -> AppResult<(Box<dyn Planner + Sync>, serde_json::Value)> {
    let PlannerChoice {
        kind,
        iterations,
        guesses,
        population,
        feedback_law,
        criterion,
        correlation,
    } = choice;
    let ilqr = IlqrConfig {
        max_iterations: iterations,
        initial_guesses: guesses,
        feedback_law,
        ..IlqrConfig::default()
    };
    let ddp = DdpConfig {
        step: StepRule::LINE_SEARCH,
        max_iterations: iterations,
        initial_guesses: guesses,
        tolerance: 0.0,
        ..DdpConfig::plain()
    };
    let cem = CemConfig {
        criterion,
        correlation,
        population,
        elites: 4,
        iterations: 4,
        initial_guesses: guesses,
        ..CemConfig::default()
    };
    let setup = serde_json::json!({ "kind": kind, "ilqr": ilqr, "ddp": ddp, "criterion": criterion, "correlation": correlation });
    let planner: Box<dyn Planner + Sync> = match kind {
        "ilqr" => Box::new(IlqrPlanner::new(ilqr)?),
        "ddp" => Box::new(DdpPlanner::new(ddp)?),
        "ddp+ilqr" => {
            let refine = IlqrConfig {
                initial_guesses: 1,
                ..ilqr
            };
            Box::new(Refined::new(
                DdpPlanner::new(ddp)?,
                IlqrPlanner::new(refine)?,
            ))
        }
        "cem" => Box::new(CemPlanner::new(cem)?),
        "cem+ilqr" => {
            let refine = IlqrConfig {
                initial_guesses: 1,
                ..ilqr
            };
            Box::new(Refined::new(
                CemPlanner::new(cem)?,
                IlqrPlanner::new(refine)?,
            ))
        }
        other => {
            anyhow::bail!("unknown planner {other:?} (ilqr, ddp, ddp+ilqr, cem or cem+ilqr)");
        }
    };
    Ok((planner, setup))
}
