//! The vocabulary of a temporally decomposed task, below the planners ([`crate::ddp`]) and
//! the on-line loop ([`crate::rl`]) that both use it: the [`DecomposedTask`] trait, the
//! [`ActionBounds`] of each process and the [`Reward`]s on the states and on the stages;
//! for time-stepped control, the [`StepTask`] trait and its [`Stepwise`] view as a
//! decomposed task whose steps share one model.
//!
//! A task has `N` processes over states `x_0 … x_N` (the paper's Fig. 5): each episode
//! starts with [`DecomposedTask::reset`], which returns `x_0`; then
//! [`DecomposedTask::execute`] runs the current stage with its action `a_n` (an empty
//! vector for stages without action) and returns the observed `x_{n+1}`. The rewards
//! `R_k(x_k)` are known functions of the states, shared with the planner; a stage reward
//! `R_n(x_n, a_n)` ([`DecomposedTask::stage_reward`]) is one of a process's input.
//! [`DecomposedTask::model_index`] lets processes share a model, and
//! [`DecomposedTask::ended`] lets an episode end early.
//!
//! The pouring simulation (`pour::PourTask`, feature `sim`), the robot task of Section V
//! ([`crate::pr2`]) and the analytic tasks of the tests implement this trait, so the same
//! loop and planners run them unchanged.

use nalgebra::DVector;

use crate::error::Result;

mod bounds;
mod model_reward;
mod reward;
mod step;

pub use bounds::{ActionBounds, MAX_ACTION_MAGNITUDE};
pub use model_reward::ModelReward;
pub use reward::{ClosureReward, QuadraticReward, Reward, RewardMoments};
pub(crate) use reward::{clip_unit, unit_slope};
pub use step::{Step, StepTask, Stepwise};

/// A task decomposed into processes with observable intermediate states.
pub trait DecomposedTask {
    /// `[dim x_0, …, dim x_N]`.
    fn state_dims(&self) -> &[usize];

    /// The bounds of `a_0 … a_{N−1}` (dimension 0 for stages without action).
    fn action_bounds(&self) -> &[ActionBounds];

    /// The reward on state `k` (`k = 0 … N`), if any.
    fn reward(&self, k: usize) -> Option<&dyn Reward>;

    /// Starts an episode; every random choice of the episode follows from `seed`.
    ///
    /// # Errors
    /// Task-specific failures (e.g. a robot that cannot be reached).
    fn reset(&mut self, seed: u64) -> Result<DVector<f64>>;

    /// Runs the current stage (`n = 0` after [`DecomposedTask::reset`], then one more per
    /// call) with `action` and returns the observed next state.
    ///
    /// # Errors
    /// An action of the wrong dimension, non-finite or outside the bounds; a call after
    /// the last stage or before [`DecomposedTask::reset`]; task-specific failures.
    fn execute(&mut self, action: &DVector<f64>) -> Result<DVector<f64>>;

    /// The number of processes `N`.
    fn num_processes(&self) -> usize {
        self.state_dims().len() - 1
    }

    /// Named scalar outcomes of the last episode for logs and plots (e.g. poured and
    /// spilled amounts); empty by default.
    fn outcome(&self) -> Vec<(String, f64)> {
        Vec::new()
    }

    /// The stage reward `R_n(x_n, a_n)` of process `n`, a reward on its input `[x_n; a_n]`
    /// (e.g. a control cost or a time-stepped task's running cost); none by default.
    fn stage_reward(&self, n: usize) -> Option<&dyn Reward> {
        let _ = n;
        None
    }

    /// The reward on state `k` that the planner maximises, where it differs from the
    /// task's own [`Self::reward`] (a shaping term, a margin, a penalty the task's return
    /// does not have). The log, the return and every figure count [`Self::reward`] only.
    /// By default the task's own.
    fn planning_reward(&self, k: usize) -> Option<&dyn Reward> {
        self.reward(k)
    }

    /// The stage reward on `[x_n; a_n]` that the planner maximises, where it differs from
    /// [`Self::stage_reward`] (as [`Self::planning_reward`]). By default the task's own.
    fn planning_stage_reward(&self, n: usize) -> Option<&dyn Reward> {
        self.stage_reward(n)
    }

    /// Which model learns process `n`: processes with the same index share one model,
    /// trained on all their transitions (a time-invariant process: every step of a
    /// time-stepped task). By default each process has its own (`n`). Processes that share
    /// a model must have the same input and output dimensions.
    fn model_index(&self, n: usize) -> usize {
        n
    }

    /// The range state `k` can take, where it is bounded (amounts that cannot be
    /// negative): the learner clips its models' predictions of the state to it
    /// ([`Clipped`](crate::Clipped), with
    /// [`LearnerConfig::clip_to_ranges`](crate::rl::LearnerConfig::clip_to_ranges)). None
    /// by default.
    fn state_range(&self, k: usize) -> Option<crate::clipped::StateRange> {
        let _ = k;
        None
    }

    /// Where state `k` holds angles as `(cos θ, sin θ)` pairs: the position of each
    /// cosine, its sine next to it. The learner keeps predicted pairs on the unit circle
    /// ([`UnitCircle`](crate::UnitCircle), with
    /// [`LearnerConfig::project_angles`](crate::rl::LearnerConfig::project_angles)). None
    /// by default.
    fn angles(&self, k: usize) -> &[usize] {
        let _ = k;
        &[]
    }

    /// Whether the episode ended at the last [`DecomposedTask::execute`] before its last
    /// stage (a time-stepped task's terminal state); `false` by default.
    fn ended(&self) -> bool {
        false
    }
}

/// Checks an action against its stage's bounds; shared by the task implementations.
///
/// # Errors
/// Wrong dimension, non-finite value, or outside the bounds.
pub fn check_action(stage: usize, bounds: &ActionBounds, action: &DVector<f64>) -> Result<()> {
    let what = format!("action of stage {stage}");
    crate::error::check_dim(&what, bounds.dim(), action.len())?;
    crate::error::check_finite(&what, action.iter())?;
    if !bounds.contains(action) {
        return Err(crate::Error::invalid(
            what,
            format!(
                "{:?} is outside [{:?}, {:?}]",
                action.as_slice(),
                bounds.lower().as_slice(),
                bounds.upper().as_slice()
            ),
        ));
    }
    Ok(())
}
