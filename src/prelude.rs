//! The names most programs use, in one import: `use nnddp::prelude::*;`.
//!
//! Models ([`NnModel`], [`Lwr`], [`LinearModel`], [`FnModel`], [`StateChange`] and the
//! [`ProcessModel`]/[`LearningModel`] traits), tasks ([`DecomposedTask`], [`StepTask`],
//! [`Stepwise`], [`ActionBounds`], the rewards), planning ([`Chain`], [`Process`],
//! [`Criterion`], the [`Planner`] trait, its request and plan, and the DDP, CEM and iLQR
//! planners with their configurations), on-line learning ([`OnlineLearner`],
//! [`LearnerConfig`], [`ModelKind`], [`OnlineModel`] and its [`OnlineCapabilities`],
//! [`FixedModel`], [`Optimism`],
//! [`StagePlan`], [`Trial`] with its [`TrialConfig`] and [`TrialEvent`]s), a step task's
//! [`Step`], [`Gaussian`], the crate's [`Error`], and nalgebra's [`DVector`] and
//! [`DMatrix`]. The crate's `Result` alias is not in it, so that a program's own
//! `fn main() -> Result<(), Box<dyn Error>>` keeps meaning what it says; name it
//! `nnddp::Result`.
//!
//! ```
//! use nnddp::prelude::*;
//!
//! # fn main() -> nnddp::Result<()> {
//! let model = LinearModel::new(DMatrix::from_row_slice(1, 2, &[1.0, 0.5]), DVector::zeros(1))?;
//! let p = model.predict(&Gaussian::point(DVector::from_vec(vec![1.0, 2.0]))?, false)?;
//! assert_eq!(p.mean[0], 2.0);
//! # Ok(())
//! # }
//! ```

pub use crate::analytic::{FnModel, LinearModel};
pub use crate::ddp::{
    CemConfig, CemPlanner, Chain, Criterion, DdpConfig, DdpPlanner, IlqrConfig, IlqrPlanner, Plan,
    PlanRequest, Planner, Process,
};
pub use crate::lwr::{Lwr, LwrConfig};
pub use crate::nn::{NnConfig, NnModel};
pub use crate::rl::{
    FixedModel, LearnerConfig, ModelKind, OnlineCapabilities, OnlineLearner, OnlineModel, Optimism,
    StagePlan, Trial, TrialConfig, TrialEvent,
};
pub use crate::task::{
    ActionBounds, ClosureReward, DecomposedTask, QuadraticReward, Reward, Step, StepTask, Stepwise,
};
pub use crate::{
    Ensemble, Epistemic, Error, Gaussian, LearningModel, Prior, ProcessModel, StateChange,
};
pub use nalgebra::{DMatrix, DVector};
