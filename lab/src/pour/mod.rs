//! The pouring study's harness: trials in parallel (each resumable), merging trials into
//! learning curves and the study's key figures, and comparing studies.
//!
//! Each trial `K` (seed `seed + K`, an [`nnddp::rl::Trial`]) writes `trial_K/episodes.jsonl`
//! (appended per episode; a re-run resumes from it and from `trial_K/checkpoint.msgpack`,
//! under the settings recorded in `trial_K/episodes.setup.json` only), `trial_K/episodes.csv`
//! and `trial_K/models/`. A merged study writes `curves.csv`, `study.json`, `archive.csv`
//! and `learning_curves.png`.

mod curves;
mod health;
mod merge;
mod trials;

pub use curves::compare;
pub use merge::{merge, setups_path};
pub use trials::run_trials;

use nnddp::ddp::{CemConfig, Criterion, DdpConfig, PlannerConfig};
use nnddp::nn::{MeanGradient, NnConfig, Optimizer, Propagation};
use nnddp::pour::{PourConfig, StateLayout};
use nnddp::rl::{EpisodeRecord, ModelKind};
use serde::{Deserialize, Serialize};

use crate::AppResult;

/// What a study runs: the settings every trial shares, recorded in each trial's setup
/// (a trial resumes only under the same settings). Also the `pour_study` binary's flags.
#[derive(Debug, Clone, Serialize, Deserialize, clap::Args)]
pub struct StudyArgs {
    /// Process models: dnn (the settings that learn on-line), dnn-paper (the authors'
    /// training) or lwr.
    #[arg(long, value_enum, default_value_t = ModelChoice::Dnn)]
    pub model: ModelChoice,
    /// Planner: ddp (the paper's) or cem.
    #[arg(long, value_enum, default_value_t = PlannerChoice::Ddp)]
    pub planner: PlannerChoice,
    /// Episodes per trial.
    #[arg(long, default_value_t = 40)]
    pub episodes: usize,
    /// Base seed; trial K uses seed + K.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The redundant 47-D states (12, 13, 16, 4, 2).
    #[arg(long)]
    pub redundant: bool,
    /// Propagate the networks' moments in the correlated mode (with the paper's mean
    /// gradient, the one it has) instead of the diagonal one.
    #[arg(long)]
    pub correlated: bool,
    /// The authors' loop (`nnddp::rl::LearnerConfig::paper`): no exploration bonus, no
    /// calibration, the planner's rewards in their own units; the other flags change it
    /// as they change the default learner.
    #[arg(long)]
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub paper_loop: bool,
    /// Use the models' error bars as trained (the paper), without the on-line calibration
    /// against the run's one-step checks (`nnddp::rl::Calibration`).
    #[arg(long)]
    #[serde(default)]
    pub uncalibrated: bool,
    /// Ablation: train the error network `ΔF` on `F`'s in-sample residuals (the paper)
    /// instead of the preset's cross-fitted ones (`NnConfig::error_folds` = 0).
    #[arg(long)]
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub no_cross_fit: bool,
    /// Ablation: train both networks with the authors' optimiser (AdaDelta,
    /// `Optimizer::PAPER`) instead of the preset's Adam; the rest of the preset's training
    /// (minibatch, plateau stop, weight decay) is kept.
    #[arg(long)]
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub paper_optimizer: bool,
    /// The plain spill stop of the authors' state machine: no ballistic prediction of
    /// where the particles in the air land (`TaskConfig::landing_prediction` = false).
    #[arg(long)]
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub plain_stop: bool,
    /// Particles in the source cup.
    #[arg(long, default_value_t = 100)]
    pub particles: usize,
    /// Cap on network training updates per re-fit (default: the preset's, 3000 for dnn,
    /// the authors' 5000 for dnn-paper).
    #[arg(long)]
    pub updates: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Checkpoint each trial's models every this many episodes and at its end, so a
    /// resumed trial re-fits only the episodes after its checkpoint (0: no checkpoints;
    /// resuming then re-fits every logged episode).
    #[arg(long, default_value_t = 10)]
    #[serde(default)]
    pub checkpoint_every: usize,
    /// Episodes of random actions at the start (default: the learner's preset, the
    /// paper's 3).
    #[arg(long)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub random_episodes: Option<usize>,
    /// Plan on the optimistic criterion `Ucb { kappa }` (mean plus kappa standard
    /// deviations of the return) instead of the paper's `Sum`.
    #[arg(long)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ucb: Option<f64>,
    /// The exploration bonus' κ (`nnddp::rl::Exploration`; 0: none; default: the learner's
    /// preset).
    #[arg(long)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub explore: Option<f64>,
    /// The exploration kernel's length scale, in units of the action's range (default: the
    /// preset's).
    #[arg(long)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub explore_length: Option<f64>,
    /// The exploration's caution ρ: below a recent regret of ρ/κ the bonus becomes a
    /// penalty on untried actions (default: the preset's; 0: none).
    #[arg(long)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub caution: Option<f64>,
    /// The statistic of the last returns behind the exploration's regret: mean, median or
    /// best (default: the preset's, best).
    #[arg(long)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub regret: Option<nnddp::rl::Regret>,
    /// The exploration's promise weight π: the Gaussian process' mean of the past returns
    /// at a stage's action, beside its novelty (default: the preset's; 0: none).
    #[arg(long)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub promise: Option<f64>,
    /// The networks as an ensemble of this many members (`nnddp::Ensemble`; default: one
    /// network).
    #[arg(long)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub members: Option<usize>,
    /// The scale of each ensemble member's randomised prior (`nnddp::Prior`), in standard
    /// deviations of the targets (default 0: none).
    #[arg(long)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prior: Option<f64>,
    /// Hallucinated optimism's β (`nnddp::rl::Optimism`; replaces the exploration bonus).
    #[arg(long)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub optimism: Option<f64>,
    /// Plan on the models' means only (`LearnerConfig::mean_propagation`), without
    /// propagating the predicted covariances.
    #[arg(long)]
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub mean_propagation: bool,
    /// Clip the models' predictions of the poured and spilled amounts at 0 before the
    /// planner rates them (`LearnerConfig::clip_to_ranges`).
    #[arg(long)]
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub clip: bool,
}

impl Default for StudyArgs {
    /// The main job: DNN-Sum/Grad with the learner's defaults, 40 episodes from seed 0.
    fn default() -> Self {
        StudyArgs {
            model: ModelChoice::Dnn,
            planner: PlannerChoice::Ddp,
            episodes: 40,
            seed: 0,
            redundant: false,
            correlated: false,
            paper_loop: false,
            uncalibrated: false,
            no_cross_fit: false,
            paper_optimizer: false,
            plain_stop: false,
            particles: 100,
            updates: None,
            quiet: false,
            checkpoint_every: 10,
            random_episodes: None,
            ucb: None,
            explore: None,
            explore_length: None,
            caution: None,
            promise: None,
            regret: None,
            members: None,
            prior: None,
            optimism: None,
            mean_propagation: false,
            clip: false,
        }
    }
}

/// Where a merge also writes the study's archive ([`crate::archive`]), e.g. for the lab's
/// `results/archive/`, and beside it the trials' setups ([`setups_path`]).
pub struct ArchiveTarget {
    /// The archive file.
    pub path: std::path::PathBuf,
    /// The arm's label in tables (default: the method's, e.g. `DNN-Sum/Grad`).
    pub label: Option<String>,
}

/// A merged study's key figures.
pub struct Study {
    pub summary: serde_json::Value,
}

/// The moving-average window of the paper's Figs. 7 and 8.
const WINDOW: usize = 15;
/// Episodes whose mean is compared between methods.
pub(crate) const LAST: usize = 20;

fn pour_config(args: &StudyArgs) -> PourConfig {
    let mut c = PourConfig::default();
    c.material.particles = args.particles;
    if args.redundant {
        c.states = StateLayout::Redundant;
    }
    c.task.landing_prediction = !args.plain_stop;
    c
}

/// The process models of a study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelChoice {
    /// The networks' on-line settings (`NnConfig::default`).
    Dnn,
    /// The authors' network training (`NnConfig::paper_training`).
    DnnPaper,
    /// Locally weighted regression.
    Lwr,
}

/// The planner of a study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlannerChoice {
    /// The paper's multi-criteria gradient ascent.
    Ddp,
    /// The cross-entropy method.
    Cem,
}

fn model_kind(args: &StudyArgs) -> AppResult<ModelKind> {
    Ok(match args.model {
        ModelChoice::Dnn | ModelChoice::DnnPaper => {
            let mut p = if args.model == ModelChoice::Dnn {
                NnConfig::default()
            } else {
                NnConfig::paper_training()
            };
            if let Some(cap) = args.updates {
                p.train.max_updates = cap;
            }
            if args.no_cross_fit {
                p.error_folds = 0;
            }
            if args.paper_optimizer {
                p.train.optimizer = Optimizer::PAPER;
                if let Some(e) = p.error_train.as_mut() {
                    e.optimizer = Optimizer::PAPER;
                }
            }
            if args.correlated {
                p.propagation = Propagation::Correlated;
                p.gradient = MeanGradient::Paper;
            }
            match args.members {
                Some(members) => ModelKind::Ensemble {
                    members,
                    params: Box::new(p),
                    prior: args.prior.unwrap_or(0.0),
                },
                None => ModelKind::Nn(Box::new(p)),
            }
        }
        ModelChoice::Lwr
            if args.correlated
                || args.no_cross_fit
                || args.paper_optimizer
                || args.members.is_some() =>
        {
            anyhow::bail!(
                "--correlated, --no-cross-fit, --paper-optimizer and --members apply to the network models only"
            );
        }
        ModelChoice::Lwr => ModelKind::lwr(),
    })
}

/// The study's planner: the paper's DDP or CEM at their presets, on `Ucb { kappa }` with
/// `--ucb` (its JSON form, `{"ddp": …}` or `{"cem": …}`, goes into each trial's setup).
fn planner(args: &StudyArgs) -> PlannerConfig {
    match args.planner {
        PlannerChoice::Ddp => {
            let mut c = DdpConfig::paper();
            if let Some(kappa) = args.ucb {
                c.criterion = Criterion::Ucb { kappa };
            }
            PlannerConfig::Ddp(c)
        }
        PlannerChoice::Cem => {
            let mut c = CemConfig::default();
            if let Some(kappa) = args.ucb {
                c.criterion = Criterion::Ucb { kappa };
            }
            PlannerConfig::Cem(c)
        }
    }
}

const COLUMNS: [&str; 10] = [
    "episode",
    "random",
    "return",
    "spill_penalty",
    "poured",
    "spilled",
    "receiver_movement",
    "task_s",
    "train_s",
    "plan_s",
];

/// The spill term of the outcome reward, as the task reported it.
pub(crate) fn spill_penalty(r: &EpisodeRecord) -> f64 {
    r.outcome("spill_penalty").unwrap_or(f64::NAN)
}

fn episode_row(r: &EpisodeRecord) -> Vec<f64> {
    vec![
        r.episode as f64,
        if r.random { 1.0 } else { 0.0 },
        r.total_reward,
        spill_penalty(r),
        r.outcome("poured").unwrap_or(f64::NAN),
        r.outcome("spilled").unwrap_or(f64::NAN),
        r.outcome("receiver_movement").unwrap_or(f64::NAN),
        r.timings.task,
        r.timings.train,
        r.timings.plan,
    ]
}
