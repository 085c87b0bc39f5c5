#![warn(missing_docs)]
// Unsafe code lives in `linalg` only (SIMD kernels behind detected instruction sets).
#![deny(unsafe_code)]
//! # nnddp
//!
//! Model-based reinforcement learning with probabilistic neural networks and stochastic
//! differential dynamic programming, after Yamaguchi & Atkeson, "Neural Networks and
//! Differential Dynamic Programming for Reinforcement Learning Problems" (ICRA 2016).
//!
//! A task is decomposed into processes `x_{n+1} = F_n(x_n, a_n)`. Each process is learned
//! by a [`ProcessModel`]: a ReLU network `F` with an error network `ΔF`
//! ([`nn::NnModel`]) whose output distribution for a Gaussian input is computed
//! analytically (Eq. 5-16), together with the gradient of the output mean (Eq. 17-22).
//!
//! ```
//! use nalgebra::DVector;
//! use nnddp::{Gaussian, LearningModel, ProcessModel};
//! use nnddp::nn::{NnModel, NnConfig};
//!
//! # fn main() -> nnddp::Result<()> {
//! // A small model of y = 2x learned from 20 samples.
//! let mut params = NnConfig::default().with_hidden(&[16, 16]).with_seed(7);
//! params.train.max_updates = 500;
//! let mut model = NnModel::new(1, 1, params)?;
//! for i in 0..20 {
//!     let x = -1.0 + 0.1 * i as f64;
//!     model.add_sample(&DVector::from_element(1, x), &DVector::from_element(1, 2.0 * x))?;
//! }
//! model.fit()?;
//! // Predict for an uncertain input x ~ N(0.5, 0.1²), with the Jacobian of E[y].
//! let x = Gaussian::isotropic(DVector::from_element(1, 0.5), 0.01)?;
//! let p = model.predict(&x, true)?;
//! assert!((p.mean[0] - 1.0).abs() < 0.3);
//! assert!(p.cov[(0, 0)] > 0.0);
//! assert_eq!(p.jacobian.unwrap().shape(), (1, 1));
//! # Ok(())
//! # }
//! ```
//!
//! At the root: [`Gaussian`] (a validated `N(μ, Σ)`), the [`ProcessModel`] and
//! [`LearningModel`] traits with their [`Prediction`]s and [`FitReport`]s, and the crate's
//! [`Error`]. Modules: [`rectified`] (rectified-Gaussian moments, Eq. 9-12),
//! [`nn`] (networks, training, moment propagation, the combined model), [`lwr`] (the
//! locally weighted regression baseline), [`analytic`] (linear and function models),
//! [`ensemble`] (ensembles of models: epistemic apart from aleatoric uncertainty),
//! [`ddp`] (chains, criteria, the multi-criteria gradient planner and CEM, Section III),
//! [`task`] (the [`DecomposedTask`](task::DecomposedTask) and [`StepTask`](task::StepTask)
//! traits, action bounds, rewards on states and stages), [`control`] (Gymnasium's
//! Pendulum-v1, a cart-pole swing-up on CartPole-v1's equations and MountainCarContinuous-v0,
//! docs/control.md),
//! [`StateChange`] (models of the state's change), [`UnitCircle`] (angles kept on the unit
//! circle), `pour` (feature `sim`: the rapier3d pouring simulation,
//! Section IV), [`pr2`] (the robot task of Section V, simulated or over TCP), [`rl`] (the
//! on-line learning loop, its episode log, checkpoints and studies), [`fsio`] (atomic
//! and bounded file access). [`prelude`] imports the common names at once.
//!

mod adjoint;
pub mod analytic;
mod angles;
mod check;
mod checksum;
mod clipped;
pub mod control;
pub mod ddp;
pub mod density;
pub mod ensemble;
mod error;
pub mod fsio;
mod gaussian;
#[allow(unsafe_code)]
mod linalg;
pub mod lwr;
mod model;
pub mod nn;
#[cfg(feature = "plot")]
pub mod plot;
#[cfg(feature = "sim")]
pub mod pour;
pub mod pr2;
pub mod prelude;
pub mod rectified;
pub mod rl;
mod state_change;
pub mod task;

/// The linear algebra crate of the API (vectors, matrices), re-exported so users need not
/// pin the same version.
///
/// Its types and functions work through this path (`nnddp::nalgebra::DVector::from_vec`).
/// Its `dvector!`/`dmatrix!` macros do not: they expand to `nalgebra::…`, which needs
/// `nalgebra` (0.35) among the user's own dependencies; without it, write
/// `DVector::from_vec(vec![…])` and `DMatrix::from_row_slice(rows, cols, &[…])`.
pub use nalgebra;
/// The random number crate the API's seeds and `Rng` bounds refer to.
pub use rand;
/// The distributions crate the learners and planners sample from (normal, uniform), for
/// a user's own noise models and tasks.
pub use rand_distr;

pub use angles::{UnitCircle, check_angles, project_prediction};
pub use clipped::{Clipped, StateRange};
pub use ensemble::{Bootstrap, Ensemble, Prior};
pub use error::{Error, Result};
pub use gaussian::{CovStructure, Gaussian, MAX_MAGNITUDE};
pub use model::{
    Epistemic, FitReport, FitStopReason, LearningModel, MeanGradient, MomentAdjoint,
    PointPrediction, Prediction, ProcessModel,
};
pub use state_change::StateChange;

/// The README's code samples, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;

/// The "your own task" examples of docs/control.md, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../docs/control.md")]
pub struct ControlDoctests;
