//! The study machinery of `pour_online`: trials (in parallel, resumable), merging trials
//! into learning curves, and comparing studies.

mod curves;
mod health;
mod merge;
mod trials;

pub use curves::compare;
pub use merge::merge;
pub use trials::run_trials;

use nnddp::ddp::{CemConfig, CemPlanner, Criterion, DdpConfig, DdpPlanner, Planner};
use nnddp::nn::{MeanGradient, NnParams, Optimizer, Propagation};
use nnddp::pour::{PourConfig, StateLayout};
use nnddp::rl::{EpisodeRecord, ModelKind};
use serde::{Deserialize, Serialize};

use crate::AppResult;

/// What a study runs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StudyArgs {
    pub model: ModelChoice,
    pub planner: PlannerChoice,
    pub episodes: usize,
    pub seed: u64,
    pub redundant: bool,
    pub correlated: bool,
    /// No calibration of the models' error bars.
    #[serde(default)]
    pub uncalibrated: bool,
    /// Ablation: `ΔF` on in-sample residuals (no cross-fitting).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub no_cross_fit: bool,
    /// Ablation: the authors' optimiser (AdaDelta) in the preset's training.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub paper_optimizer: bool,
    /// The plain spill stop (no landing prediction).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub plain_stop: bool,
    pub particles: usize,
    pub updates: Option<usize>,
    pub quiet: bool,
    /// Checkpoint the models every this many episodes (0: never).
    #[serde(default)]
    pub checkpoint_every: usize,
    /// Episodes of random actions at the start (`None`: the learner's preset, 3).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub random_episodes: Option<usize>,
    /// Plan on the optimistic `Ucb { kappa }` criterion instead of `Sum` (`None`: `Sum`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ucb: Option<f64>,
    /// The exploration bonus' κ (`None`: the preset's; 0: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub explore: Option<f64>,
    /// The exploration kernel's length scale (`None`: the preset's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub explore_length: Option<f64>,
    /// The exploration's caution ρ (`None`: the preset's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub caution: Option<f64>,
    /// The statistic of the recent returns behind the regret (`None`: the preset's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub regret: Option<nnddp::rl::Regret>,
    /// The networks as an ensemble of this many members (`None`: one network).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub members: Option<usize>,
    /// The scale of each member's randomised prior (standard deviations of the targets).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prior: Option<f64>,
    /// Hallucinated optimism's `β` (`None`: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub optimism: Option<f64>,
    /// Plan on the models' means only.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub mean_propagation: bool,
}

/// Where `--merge` also writes the study's archive (`nnddp::rl::archive`), for the
/// repository's `results/archive/`.
pub struct ArchiveTarget {
    /// The archive file.
    pub path: std::path::PathBuf,
    /// The arm's label in tables (default: the method's, e.g. `DNN-Sum/Grad`).
    pub label: Option<String>,
    /// The commit of the binary that ran the study.
    pub commit: String,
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
    /// The networks' on-line settings (`NnParams::default`).
    Dnn,
    /// The authors' network training (`NnParams::paper_training`).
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
                NnParams::default()
            } else {
                NnParams::paper_training()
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
            return Err(
                "--correlated, --no-cross-fit, --paper-optimizer and --members apply to the network models only"
                    .into(),
            );
        }
        ModelChoice::Lwr => ModelKind::lwr(),
    })
}

/// The planner and its settings (for the episode log's setup).
fn planner(args: &StudyArgs) -> AppResult<(Box<dyn Planner + Send + Sync>, serde_json::Value)> {
    Ok(match args.planner {
        PlannerChoice::Ddp => {
            let mut c = DdpConfig::paper();
            if let Some(kappa) = args.ucb {
                c.criterion = Criterion::Ucb { kappa };
            }
            (
                Box::new(DdpPlanner::new(c)?),
                serde_json::json!({ "ddp": c }),
            )
        }
        PlannerChoice::Cem => {
            let mut c = CemConfig::default();
            if let Some(kappa) = args.ucb {
                c.criterion = Criterion::Ucb { kappa };
            }
            (
                Box::new(CemPlanner::new(c)?),
                serde_json::json!({ "cem": c }),
            )
        }
    })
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
