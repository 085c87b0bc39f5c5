//! The pouring task's units, stop rules and rewards (Section IV; docs/pouring.md).
//!
//! Amounts are in the authors' units: a particle in the receiver counts
//! `amount_per_particle` (0.0055: 100 particles make 0.55) towards `a_rcv`, a spilled one
//! `spill_per_particle` (0.1) towards `a_spill`; the target is `a_rcv = 0.3`, 55 particles.
//!
//! The outcome reward at `x4` ([`OutcomeReward::Authors`], the default) is the authors':
//!
//! ```text
//! R4 = −100 max(0, t − a_rcv)² − max(0, a_rcv − t)² − max(0, a_spill)²
//! ```
//!
//! so pouring nothing costs `−100 t² = −9`, pouring too little costs a hundred times more
//! than pouring as much too much, and spilling 5 particles costs 0.25, 10 particles 1.
//! The movement reward at `x2` penalises the receiver's push during the move: the
//! displacement of its mouth's 4 corners `Δc` (12 numbers) and its peak speed `v`,
//! `R2 = −w_d ‖Δc‖² − w_v v²`. The compact layout holds the receiver's `(dx, dy)` instead of
//! the corners; for a translation `‖Δc‖² = 4 (dx² + dy²)`, which is what it uses.

use nalgebra::{DMatrix, DVector, dvector};
use serde::{Deserialize, Serialize};

use crate::check::{all_positive, non_negative};
use crate::error::{Error, Result};
use crate::task::{ClosureReward, QuadraticReward};

/// The name of the pouring task's spilled-particle count among an episode's outcomes
/// ([`crate::task::DecomposedTask::outcome`]).
pub const SPILLED_PARTICLES: &str = "spilled_particles";

/// Which state vectors the task reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum StateLayout {
    /// Dimensions (2, 3, 5, 4, 2), docs/method.md §8.
    #[default]
    Compact,
    /// Dimensions (12, 13, 16, 4, 2): the receiver pose replaced by its mouth's 4 corners,
    /// and the pour position's `y` added.
    Redundant,
}

impl StateLayout {
    /// `[dim x_0, …, dim x_4]`.
    pub fn dims(self) -> &'static [usize; 5] {
        match self {
            StateLayout::Compact => &[2, 3, 5, 4, 2],
            StateLayout::Redundant => &[12, 13, 16, 4, 2],
        }
    }
}

/// The reward on the outcome `x4 = (a_rcv, a_spill)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub enum OutcomeReward {
    /// The authors': `−100 max(0, t − a_rcv)² − max(0, a_rcv − t)² − max(0, a_spill)²`.
    #[default]
    Authors,
    /// The project's earlier reward, `1 − ((c(a_rcv) − t)/t)² − spill_weight · c(a_spill)/t`
    /// with the amounts clipped to `[0, 1]` (`c`); meant for amounts as fractions of the
    /// particles (`amount_per_particle = spill_per_particle = 1/particles`).
    Normalised {
        /// The spill weight (8 in the earlier default).
        spill_weight: f64,
    },
}

/// Units, stop rules and reward weights.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TaskConfig {
    /// Target amount in the receiver, in amount units (0.3).
    pub target: f64,
    /// Amount one particle in the receiver adds to `a_rcv` (0.0055).
    pub amount_per_particle: f64,
    /// Amount one spilled particle adds to `a_spill` (0.1).
    pub spill_per_particle: f64,
    /// Stop the flow once this many particles have spilled or are on their way to spill
    /// (paper: 5).
    pub spill_limit: usize,
    /// Stop the flow after this long (s).
    pub timeout: f64,
    /// The reward at `x4`.
    pub outcome_reward: OutcomeReward,
    /// `w_d` of the movement reward at `x2`, per m² of corner displacement.
    pub displacement_weight: f64,
    /// `w_v` of the movement reward at `x2`, per (m/s)² of the receiver's peak speed.
    pub speed_weight: f64,
    /// Whether the flow control classifies the particles in the air by where they will land
    /// (ballistic prediction, the default): those predicted to miss count towards the spill
    /// limit and make the cup tip back, the others towards the target. `false` is the plain
    /// stop of the authors' state machine: only particles on the ground count as spilled,
    /// and every particle in the air counts as on its way into the receiver.
    pub landing_prediction: bool,
    /// The units of the reward: both rewards (and the logged spill penalty) are
    /// multiplied by this positive constant (1). A learner that is scale-free in the
    /// reward plans the same actions for any.
    #[serde(skip_serializing_if = "is_unit")]
    pub reward_scale: f64,
}

fn is_unit(v: &f64) -> bool {
    *v == 1.0
}

impl Default for TaskConfig {
    fn default() -> Self {
        TaskConfig {
            target: 0.3,
            amount_per_particle: 0.0055,
            spill_per_particle: 0.1,
            spill_limit: 5,
            timeout: 10.0,
            outcome_reward: OutcomeReward::Authors,
            displacement_weight: 200.0,
            speed_weight: 1.0,
            landing_prediction: true,
            reward_scale: 1.0,
        }
    }
}

impl TaskConfig {
    /// The earlier defaults: amounts as fractions of 100 particles, target 0.4, the
    /// [`OutcomeReward::Normalised`] reward with spill weight 8, movement weights 250 (per
    /// m² of corner displacement, i.e. 1000 per m² of receiver displacement) and 10.
    pub fn normalised() -> Self {
        TaskConfig {
            target: 0.4,
            amount_per_particle: 0.01,
            spill_per_particle: 0.01,
            spill_limit: 5,
            timeout: 10.0,
            outcome_reward: OutcomeReward::Normalised { spill_weight: 8.0 },
            displacement_weight: 250.0,
            speed_weight: 10.0,
            landing_prediction: true,
            reward_scale: 1.0,
        }
    }

    /// Particles in the receiver that reach the target.
    pub fn target_particles(&self) -> usize {
        ((self.target / self.amount_per_particle) - 1e-9)
            .ceil()
            .max(1.0) as usize
    }

    /// Checks every value; `particles` is the scene's particle count.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first bad value.
    pub fn validate(&self, particles: usize) -> Result<()> {
        all_positive(&[
            ("task.target", self.target),
            ("task.amount_per_particle", self.amount_per_particle),
            ("task.spill_per_particle", self.spill_per_particle),
            ("task.timeout", self.timeout),
            ("task.reward_scale", self.reward_scale),
        ])?;
        if self.target_particles() > particles {
            return Err(Error::invalid(
                "task.target",
                format!(
                    "{} needs {} particles in the receiver, more than the {particles} there are",
                    self.target,
                    self.target_particles()
                ),
            ));
        }
        non_negative("task.displacement_weight", self.displacement_weight)?;
        non_negative("task.speed_weight", self.speed_weight)?;
        match self.outcome_reward {
            OutcomeReward::Normalised { spill_weight } => {
                non_negative("task.outcome_reward.spill_weight", spill_weight)
            }
            _ => Ok(()),
        }
    }

    /// The reward at `x4`, with its exact (piecewise constant) Hessian.
    ///
    /// # Errors
    /// None for validated settings.
    pub fn outcome_reward(&self) -> Result<ClosureReward> {
        let c = self.reward_scale;
        match self.outcome_reward {
            OutcomeReward::Authors => authors_reward(self.target, c),
            OutcomeReward::Normalised { spill_weight } => {
                normalised_reward(self.target, spill_weight, c)
            }
        }
    }

    /// The spill term of the outcome reward for a spilled amount `a_spill`.
    pub fn spill_penalty(&self, spilled: f64) -> f64 {
        self.reward_scale
            * match self.outcome_reward {
                OutcomeReward::Authors => -spilled.max(0.0).powi(2),
                OutcomeReward::Normalised { spill_weight } => {
                    -spill_weight * spilled.clamp(0.0, 1.0) / self.target
                }
            }
    }

    /// The movement reward at `x2` for a layout whose `x2` has `dim` entries.
    ///
    /// # Errors
    /// None for validated settings.
    pub fn movement_reward(&self, layout: StateLayout) -> Result<QuadraticReward> {
        let c = self.reward_scale;
        let (w_d, w_v) = (c * self.displacement_weight, c * self.speed_weight);
        let weights = match layout {
            StateLayout::Compact => vec![4.0 * w_d, 4.0 * w_d, w_v, 0.0, 0.0],
            StateLayout::Redundant => {
                let mut w = vec![w_d; 12];
                w.extend([w_v, 0.0, 0.0, 0.0]);
                w
            }
        };
        QuadraticReward::target(DVector::zeros(weights.len()), &DVector::from_vec(weights))
    }
}

/// [`OutcomeReward::Authors`] times `c`, with its gradient and Hessian.
fn authors_reward(target: f64, c: f64) -> Result<ClosureReward> {
    let short = move |a: f64| (target - a).max(0.0);
    let over = move |a: f64| (a - target).max(0.0);
    Ok(ClosureReward::new(
        2,
        move |x| c * (-100.0 * short(x[0]).powi(2) - over(x[0]).powi(2) - x[1].max(0.0).powi(2)),
        move |x| c * dvector![200.0 * short(x[0]) - 2.0 * over(x[0]), -2.0 * x[1].max(0.0)],
    )?
    .with_hessian(move |x| {
        let h_a = if x[0] < target { -200.0 } else { -2.0 };
        let h_s = if x[1] > 0.0 { -2.0 } else { 0.0 };
        DMatrix::from_diagonal(&dvector![h_a, h_s]) * c
    }))
}

/// [`OutcomeReward::Normalised`]: amounts clipped to `[0, 1]` so that a model's impossible
/// predictions earn nothing; outside `[0, 1]` the gradient is zero.
fn normalised_reward(target: f64, spill_weight: f64, c: f64) -> Result<ClosureReward> {
    use crate::task::{clip_unit as clip, unit_slope as inside};
    Ok(ClosureReward::new(
        2,
        move |x| {
            c * (1.0
                - ((clip(x[0]) - target) / target).powi(2)
                - spill_weight * clip(x[1]) / target)
        },
        move |x| {
            c * dvector![
                -2.0 * (clip(x[0]) - target) / (target * target) * inside(x[0]),
                -spill_weight / target * inside(x[1])
            ]
        },
    )?
    .with_hessian(move |x| {
        DMatrix::from_diagonal(&dvector![-2.0 / (target * target) * inside(x[0]), 0.0]) * c
    }))
}
