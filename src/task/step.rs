//! Time-stepped control tasks: [`StepTask`] (reset with a seed, step with an action, a
//! known reward on state and action, optionally one on the state a step arrives at and a
//! terminal one) and [`Stepwise`], the same task as a [`DecomposedTask`] of `T` processes
//! `x_{t+1} = F(x_t, u_t)` that share one time-invariant model, with the running reward as
//! each process's stage reward, the arrival reward on each state `x_1 … x_T` and the
//! terminal reward on `x_T`.
//!
//! A step's reward is Gymnasium's `r(x_t, u_t, x_{t+1})` in the form
//! `r(x_t, u_t) + r_a(x_{t+1})`, which says "reached the goal on this step" (a
//! mountain car's +100) as well as a cost on the action. An episode returns
//!
//! ```text
//! Σ_{t=0..T'−1} [r(x_t, u_t) + r_a(x_{t+1})] + r_T(x_T) [T' = T]
//! ```
//!
//! with `T' ≤ T` the step at which the task reported `done` (else `T`): the arrival
//! reward of the step that ends an episode early counts, the terminal reward (a time
//! limit's) only at `T` itself.

use nalgebra::DVector;

use crate::error::{Error, Result};
use crate::task::{ActionBounds, DecomposedTask, Reward};

/// What one step of a [`StepTask`] observed.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// The next state `x_{t+1}`.
    pub state: DVector<f64>,
    /// Whether the episode ended at this step (a terminal state, e.g. a cart off its track).
    pub done: bool,
}

/// A time-stepped control task: the daily bread of model-based RL (a pendulum, a
/// cart-pole), learned by one model of its dynamics and planned over a receding horizon.
pub trait StepTask {
    /// The state dimension.
    fn state_dim(&self) -> usize;

    /// The bounds of the action, the same at every step.
    fn action_bounds(&self) -> &ActionBounds;

    /// The episode's length `T` in steps (its time limit).
    fn steps(&self) -> usize;

    /// The running reward `r(x_t, u_t)` on `[x_t; u_t]` (dimension `state_dim + action
    /// dim`), known to the planner.
    fn step_reward(&self) -> &dyn Reward;

    /// The running reward on `[x_t; u_t]` that the planner maximises in place of
    /// [`Self::step_reward`], where they differ (a shaping term, a margin); the log and the
    /// return count [`Self::step_reward`] only. By default the task's own.
    fn planning_step_reward(&self) -> &dyn Reward {
        self.step_reward()
    }

    /// The reward `r_a(x_{t+1})` on the state each step arrives at (dimension
    /// `state_dim`), if any: Gymnasium's rewards that depend on the next state (a goal
    /// reached on this step), counted on the step that ends an episode early too.
    fn arrival_reward(&self) -> Option<&dyn Reward> {
        None
    }

    /// The terminal reward `r_T(x_T)` at the time limit, if any (a task cannot have both
    /// this and an [`Self::arrival_reward`]: fold one into the other).
    fn terminal_reward(&self) -> Option<&dyn Reward> {
        None
    }

    /// Starts an episode; every random choice of the episode follows from `seed`.
    ///
    /// # Errors
    /// Task-specific failures.
    fn reset(&mut self, seed: u64) -> Result<DVector<f64>>;

    /// Applies `action` for one step.
    ///
    /// # Errors
    /// An action of the wrong dimension, non-finite or outside the bounds; a step before
    /// [`StepTask::reset`] or after the episode ended; task-specific failures.
    fn step(&mut self, action: &DVector<f64>) -> Result<Step>;

    /// Where the state holds angles as `(cos θ, sin θ)` pairs: the position of each
    /// cosine, its sine next to it ([`DecomposedTask::angles`]). None by default.
    fn angles(&self) -> &[usize] {
        &[]
    }

    /// Named scalar outcomes of the last episode (e.g. the time spent upright).
    fn outcome(&self) -> Vec<(String, f64)> {
        Vec::new()
    }
}

/// A [`StepTask`] seen as a [`DecomposedTask`] of `T` processes that share model 0.
#[derive(Debug, Clone)]
pub struct Stepwise<T> {
    task: T,
    dims: Vec<usize>,
    bounds: Vec<ActionBounds>,
    done: bool,
}

impl<T: StepTask> Stepwise<T> {
    /// Wraps `task`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a task of no steps or of an empty state;
    /// [`Error::DimensionMismatch`] when a reward does not fit the state and action;
    /// [`Error::InvalidParameter`] for a task with both an arrival and a terminal reward.
    pub fn new(task: T) -> Result<Self> {
        let (dx, steps) = (task.state_dim(), task.steps());
        if steps == 0 || dx == 0 {
            return Err(Error::invalid(
                "step task",
                format!("{steps} steps of a {dx}-dimensional state: needs at least one of each"),
            ));
        }
        let du = task.action_bounds().dim();
        crate::error::check_dim("step reward ([x; u])", dx + du, task.step_reward().dim())?;
        if let Some(r) = task.terminal_reward() {
            crate::error::check_dim("terminal reward", dx, r.dim())?;
        }
        if let Some(r) = task.arrival_reward() {
            crate::error::check_dim("arrival reward", dx, r.dim())?;
            if task.terminal_reward().is_some() {
                return Err(Error::invalid(
                    "step task",
                    "has both an arrival and a terminal reward: fold one into the other",
                ));
            }
        }
        let bounds = vec![task.action_bounds().clone(); steps];
        Ok(Stepwise {
            dims: vec![dx; steps + 1],
            bounds,
            task,
            done: false,
        })
    }

    /// The task.
    pub fn task(&self) -> &T {
        &self.task
    }

    /// The task, mutably.
    pub fn task_mut(&mut self) -> &mut T {
        &mut self.task
    }

    /// Unwraps the task.
    pub fn into_inner(self) -> T {
        self.task
    }
}

impl<T: StepTask> DecomposedTask for Stepwise<T> {
    fn state_dims(&self) -> &[usize] {
        &self.dims
    }

    fn action_bounds(&self) -> &[ActionBounds] {
        &self.bounds
    }

    fn reward(&self, k: usize) -> Option<&dyn Reward> {
        match k {
            0 => None,
            k if k + 1 == self.dims.len() => self
                .task
                .terminal_reward()
                .or_else(|| self.task.arrival_reward()),
            _ => self.task.arrival_reward(),
        }
    }

    fn reset(&mut self, seed: u64) -> Result<DVector<f64>> {
        self.done = false;
        self.task.reset(seed)
    }

    fn execute(&mut self, action: &DVector<f64>) -> Result<DVector<f64>> {
        if self.done {
            return Err(Error::state("step task", "the episode has ended"));
        }
        let step = self.task.step(action)?;
        self.done = step.done;
        Ok(step.state)
    }

    fn outcome(&self) -> Vec<(String, f64)> {
        self.task.outcome()
    }

    fn stage_reward(&self, n: usize) -> Option<&dyn Reward> {
        (n < self.bounds.len()).then(|| self.task.step_reward())
    }

    fn planning_stage_reward(&self, n: usize) -> Option<&dyn Reward> {
        (n < self.bounds.len()).then(|| self.task.planning_step_reward())
    }

    fn model_index(&self, _n: usize) -> usize {
        0
    }

    fn angles(&self, _k: usize) -> &[usize] {
        self.task.angles()
    }

    fn ended(&self) -> bool {
        self.done
    }
}
