//! Time-stepped control benchmarks on published equations, as [`StepTask`](crate::task::StepTask)s:
//! Gymnasium's `Pendulum-v1` ([`Pendulum`]), a cart-pole swing-up on Gymnasium's
//! `CartPole-v1` equations of motion ([`CartPoleSwingUp`]) and Gymnasium's
//! `MountainCarContinuous-v0` ([`MountainCar`], a sparse reward that only exploration
//! finds). Each gives its exact step as a
//! [`ProcessModel`](crate::ProcessModel) with its Jacobian (`true_model`), so the same
//! planner can be run on the true dynamics as a baseline for the learned ones.
//!
//! They are learned like any decomposed task: [`Stepwise`](crate::task::Stepwise) makes
//! the episode's steps `T` processes that share one model, the running reward their stage
//! reward, and [`LearnerConfig::receding_horizon`](crate::rl::LearnerConfig::receding_horizon)
//! plans over a horizon warm-started from the previous plan (docs/control.md).

mod cartpole;
mod cartpole_reward;
pub mod mountain_car;
mod pendulum;

pub use cartpole::{CartPoleConfig, CartPoleReward, CartPoleSwingUp};
pub use mountain_car::MountainCar;
pub use pendulum::{Pendulum, PendulumConfig, PendulumReward, UPRIGHT_ANGLE, angle_normalize};
