//! On-line model-based reinforcement learning over a decomposed task (Section IV).
//!
//! Each episode: reset the task; at each stage `n` plan `a_n … a_{N−1}` from the observed
//! `x_n` with the current models and execute only `a_n` (receding horizon); add each sample
//! `([x_n; a_n], x_{n+1})` to process `n`'s model and re-train it warm-started. (Process
//! `n`'s model is not consulted again within the episode, so the samples are added when the
//! episode ends: the same run as training right after each observation, and a failed
//! episode leaves the models untouched.) The first episodes use uniform random actions (paper: 3), and
//! the planner itself acts randomly while a downstream model cannot predict.
//!
//! * [`OnlineLearner`]: the loop, generic over any [`DecomposedTask`](crate::task::DecomposedTask),
//!   any [`Planner`](crate::ddp::Planner) and the models of [`ModelKind`] (or custom ones);
//! * [`EpisodeLog`]: JSON lines, one [`EpisodeRecord`] per episode, flushed as it ends;
//!   [`OnlineLearner::restore`] (the one way back to a logged state: checkpoint, replay,
//!   calibration) makes a resumed run equal an uninterrupted one, and
//!   [`EpisodeLog::with_setup`] refuses to resume a log under other settings;
//! * [`Trial`]: a resumable run in its own folder — log, lock, setup and model
//!   checkpoints ([`checkpoint`]), so resuming re-fits only the episodes the checkpoint
//!   lacks;
//! * [`Calibration`]: the error bars of the models scaled, after every episode, so that
//!   ±2σ holds the share of the recent one-step checks it should (split conformal
//!   prediction on the run's own held-out observations);
//! * [`Optimism`]: exploration by what the models do not know — the planner may move
//!   each prediction within the ensemble's spread (hallucinated control), under any
//!   horizon and reward scale;
//! * [`model_health`]: per process, the one-step error of the models' predictions of the
//!   next observation, the share inside their ±2σ, and how their fits ended.

mod act;
mod calibration;
mod capabilities;
mod config;
mod episode;
mod exploration;
mod health;
mod learner;
mod log;
mod model_set;
mod online_model;
mod optimism;
mod planning;
mod restore;
mod scaled;
mod trial;

pub mod checkpoint;

pub use act::StagePlan;
pub use calibration::{Calibration, MAX_NOISE_SCALE, MIN_NOISE_SCALE, WIDENING_QUANTILE};
pub use capabilities::OnlineCapabilities;
pub use config::{LearnerConfig, WarmStart};
pub use exploration::{Exploration, NoveltyBonus, Regret, median};
pub use health::{
    COVERAGE_BAND, MIN_FLAGGED_SCORES, ProcessHealth, model_health, shared_model_health,
};
pub use learner::OnlineLearner;
pub use log::{
    EpisodeLog, EpisodeRecord, MAX_LOG_BYTES, PredictionRecord, StepCheck, TailRepair, Timings,
    check_episode_sequence,
};
pub use online_model::{FixedModel, ModelKind, OnlineModel};
pub use optimism::Optimism;
pub use restore::Restored;
pub use scaled::return_scale;
pub use trial::{Trial, TrialConfig, TrialEvent, TrialReport, load_trials};
