//! Stochastic differential dynamic programming over temporally decomposed processes
//! (the paper's Section III, docs/method.md §7).
//!
//! A task is a chain of processes `x_{n+1} = F_n(x_n, a_n)` with rewards `r_n = R_n(x_n)`
//! on the states; at stage `n`, after observing `x_n`, the planner chooses `a_n, …, a_{N−1}`
//! to maximise (Eq. 24)
//!
//! ```text
//! J_n = Σ_{n'=n+1..N} E[R_{n'}(x_{n'})]
//! ```
//!
//! The planners' vocabulary lives in [`crate::task`]: the [`Reward`](crate::task::Reward)s
//! on the states and the [`ActionBounds`](crate::task::ActionBounds) of each action.
//!
//! * [`Chain`]: the process models with their action bounds and the rewards, its forward
//!   pass (moment propagation with deterministic actions) and backward pass
//!   (`λ_k = ∂c_k/∂μ_k + F_{k,x}ᵀ λ_{k+1}`, `∂J/∂a_k = F_{k,a}ᵀ λ_{k+1}`, the paper's mean
//!   path) and the total derivative through the covariances as well
//!   ([`Chain::total_gradient`], reverse mode through the models' adjoints);
//! * [`Criterion`]: `Sum` (the paper's), `ESum`, `Ucb`, `Lcb`;
//! * [`Planner`]: the trait of a planner, with its [`PlanRequest`]s, [`Plan`]s and their
//!   [`PlanReport`]s (receding horizon);
//! * [`DdpPlanner`]: the paper's multi-criteria gradient ascent, with reference states;
//! * [`CemPlanner`]: the cross-entropy method behind the same trait;
//! * [`IlqrPlanner`]: DDP in its iterative-LQR form (second-order backward pass, feedback
//!   line search) on the mean path, for the `Sum` criterion: the controller of the
//!   time-stepped benchmarks.
//!
//! ```
//! use nalgebra::{DMatrix, DVector, dmatrix, dvector};
//! use nnddp::Gaussian;
//! use nnddp::analytic::LinearModel;
//! use nnddp::ddp::{Chain, DdpConfig, DdpPlanner, PlanRequest, Planner, Process};
//! use nnddp::task::{ActionBounds, QuadraticReward};
//!
//! # fn main() -> nnddp::Result<()> {
//! // x1 = x0 + a0; reward −(x1 − 0.5)²; the best action from x0 = 0 is 0.5.
//! let model = LinearModel::new(dmatrix![1.0, 1.0], dvector![0.0])?;
//! let bounds = ActionBounds::from_pairs(&[(-1.0, 1.0)])?;
//! let reward = QuadraticReward::target(dvector![0.5], &dvector![1.0])?;
//! let chain = Chain::from_processes(vec![Process { model: &model, bounds: &bounds }])?
//!     .with_reward(1, &reward)?;
//! let planner = DdpPlanner::new(DdpConfig::default())?;
//! let plan = planner.plan(&chain, &PlanRequest::new(0, Gaussian::point(dvector![0.0])?).with_seed(1))?;
//! assert!((plan.first()[0] - 0.5).abs() < 0.02);
//! # let _ = DMatrix::<f64>::zeros(1, 1);
//! # Ok(())
//! # }
//! ```

mod backward;
mod box_qp;
mod cem;
mod chain;
mod criterion;
mod feedback;
mod forward;
mod gradient_ascent;
mod gradient_ascent_config;
mod ilqr;
mod ilqr_config;
mod plan;
mod planner_config;
mod pull;
mod reference;
mod refine;
mod rollout_check;
mod rollouts;
mod total;

pub use cem::{CemConfig, CemPlanner};
pub use chain::{Actions, Chain, Process, Rollout};
pub use criterion::Criterion;
pub use feedback::Feedback;
pub use gradient_ascent::DdpPlanner;
pub use gradient_ascent_config::{DdpConfig, GradientMode, MultiCriteria, StepRule};
pub use ilqr::{IlqrConfig, IlqrPlanner};
pub use plan::{PhaseKind, PhaseReport, Plan, PlanReport, PlanRequest, Planner, StopReason};
pub use planner_config::PlannerConfig;
pub use pull::Pull;
pub use refine::Refined;
