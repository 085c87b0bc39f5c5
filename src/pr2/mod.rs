//! The robot pouring experiment of Section V (docs/method.md §9) behind a trait, with a simulated
//! stand-in (`SimPr2`, feature `sim`) and a bridge to a real robot over TCP ([`RemotePr2`]).
//!
//! The [`Pr2`] trait is what the experiment needs from a robot: observe the receiver, move
//! the source container to a pouring pose (or say why it cannot), shake with an amplitude,
//! read the two cameras and the amounts, go home, wait for the operator.
//!
//! [`Pr2Task`] is the three-process task of Section V on top of it, a
//! [`DecomposedTask`], so the on-line loop and the planners run it unchanged:
//!
//! | state | contents | action |
//! |---|---|---|
//! | `x0` | receiver `x, y` (robot frame) | `a0`: pouring height above the rim and distance from the receiver centre |
//! | `x1` | actual height and distance, receiver `x, y` | `a1`: shaking amplitude |
//! | `x2` | the 8 camera numbers ([`CameraReading`]) | — |
//! | `x3` | `a_rcv`, `a_spill` (fractions of the material) | — |
//!
//! Rewards: at `x2`, `−movement_weight (m_x² + m_y²)` on the receiver movement seen by the
//! cameras; at `x3` the paper's `(1 − 5 (0.1 − a_rcv)) − 100 a_spill` (target 0.1; the
//! amounts clipped to `[0, 1]`).
//!
//! Actions outside the safety bounds ([`SafetyBounds`]) are refused before anything moves
//! or is sent.

mod error;
mod remote;
#[cfg(feature = "sim")]
mod sim;

pub use error::RobotError;
pub use remote::{PROTOCOL_VERSION, RemotePr2};
#[cfg(feature = "sim")]
pub use sim::{SimPr2, SimPr2Config};

use nalgebra::{DMatrix, DVector, dvector};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::task::{ActionBounds, ClosureReward, QuadraticReward, Reward};
use crate::task::{DecomposedTask, check_action};

/// A pouring pose: the lip's height above the receiver's rim and its horizontal distance
/// from the receiver's centre (metres), with the cup tilted for the flow control (where the
/// material leaves it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PourPose {
    /// Height of the lip above the rim.
    pub height: f64,
    /// Distance of the lip from the receiver's centre.
    pub distance: f64,
}

/// The two cameras' measurements of one flow: camera 1 sees `x`, camera 2 sees `y`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraReading {
    /// Per camera: receiver movement, average flow position relative to the receiver, flow
    /// variance, amount that flowed (fraction of the material).
    pub cameras: [[f64; 4]; 2],
}

impl CameraReading {
    /// The 8 numbers of state `x2`, camera 1 first.
    pub fn to_vector(&self) -> DVector<f64> {
        DVector::from_iterator(8, self.cameras.iter().flatten().copied())
    }
}

/// Amounts poured into the receiver and spilled (fractions of the material).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Amounts {
    /// `a_rcv`.
    pub poured: f64,
    /// `a_spill`.
    pub spilled: f64,
}

/// What the pouring experiment needs from a robot.
pub trait Pr2 {
    /// Waits until the operator has placed the receiver for the next episode (`seed` drives
    /// a simulated operator; a real one ignores it).
    ///
    /// # Errors
    /// Communication failures.
    fn wait_for_operator(&mut self, seed: u64) -> Result<()>;

    /// The receiver's position `(x, y)` in the robot frame.
    ///
    /// # Errors
    /// Communication failures.
    fn observe_receiver(&mut self) -> Result<[f64; 2]>;

    /// Checks a pouring pose and moves the source container there; returns the pose
    /// actually reached.
    ///
    /// # Errors
    /// [`RobotError::Unreachable`] with the reason when the pose is not reachable or not
    /// collision-free; communication failures.
    fn move_to(&mut self, pose: PourPose) -> Result<PourPose>;

    /// Runs the shaking skill with `amplitude` (metres) until the flow stops; returns the
    /// cameras' measurements.
    ///
    /// # Errors
    /// Communication failures.
    fn shake(&mut self, amplitude: f64) -> Result<CameraReading>;

    /// The amounts poured and spilled, measured once the material has settled.
    ///
    /// # Errors
    /// Communication failures.
    fn read_amounts(&mut self) -> Result<Amounts>;

    /// Moves the arm back to its initial pose.
    ///
    /// # Errors
    /// Communication failures.
    fn return_home(&mut self) -> Result<()>;
}

/// The safety bounds of the actions (refused before anything moves).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SafetyBounds {
    /// `[min, max]` pouring height above the rim.
    pub height: [f64; 2],
    /// `[min, max]` distance from the receiver centre.
    pub distance: [f64; 2],
    /// `[min, max]` shaking amplitude.
    pub amplitude: [f64; 2],
}

impl Default for SafetyBounds {
    fn default() -> Self {
        // The pose is the lip's while shaking (the simulated robot's cup tilted at 1.5 rad).
        // Measured on the simulated robot (3 seeds per cell, amplitudes 3, 6 and 12 mm): the
        // flow lands about 5 cm beyond the lip, so a lip over the receiver's centre spills
        // 6-15 particles of 100, one 2-8 cm from it pours with 0-5 spilled, 6 cm being the
        // best; 2 cm is the nearest, 9 cm the farthest the scene's stage-1 action reaches.
        // Shaking below 3 mm moves almost nothing (2 mm pours 0-2 particles in the 4 s
        // timeout); 3 mm stops within a particle or two of the target of 10; the stronger
        // shaking throws more over the lip than the stop can catch (12 mm: 14-20).
        SafetyBounds {
            height: [0.07, 0.15],
            distance: [0.02, 0.09],
            amplitude: [0.003, 0.012],
        }
    }
}

/// The Section V task on a [`Pr2`].
pub struct Pr2Task<R: Pr2> {
    robot: R,
    bounds: Vec<ActionBounds>,
    movement_reward: QuadraticReward,
    outcome_reward: ClosureReward,
    stage: Option<usize>,
    receiver: [f64; 2],
    amounts: Option<Amounts>,
}

impl<R: Pr2> Pr2Task<R> {
    /// The task with the given safety bounds and receiver-movement weight.
    ///
    /// # Errors
    /// Bounds that are not ordered or not finite.
    pub fn new(robot: R, safety: SafetyBounds, movement_weight: f64) -> Result<Self> {
        crate::error::check_finite("movement weight", [movement_weight].iter())?;
        let bounds = vec![
            ActionBounds::from_pairs(&[
                (safety.height[0], safety.height[1]),
                (safety.distance[0], safety.distance[1]),
            ])?,
            ActionBounds::from_pairs(&[(safety.amplitude[0], safety.amplitude[1])])?,
            ActionBounds::none(),
        ];
        let mut w = vec![0.0; 8];
        w[0] = movement_weight;
        w[4] = movement_weight;
        let movement_reward = QuadraticReward::target(DVector::zeros(8), &DVector::from_vec(w))?;
        Ok(Pr2Task {
            robot,
            bounds,
            movement_reward,
            outcome_reward: paper_reward()?,
            stage: None,
            receiver: [0.0; 2],
            amounts: None,
        })
    }

    /// The robot.
    pub fn robot(&self) -> &R {
        &self.robot
    }

    /// The robot, mutably.
    pub fn robot_mut(&mut self) -> &mut R {
        &mut self.robot
    }
}

/// The target amount of Section V, as a fraction of the material.
pub const TARGET_AMOUNT: f64 = 0.1;

/// The return of an episode that pours the target amount exactly, spills nothing and does
/// not move the receiver: the reward at `x3`, `1 − 5 (0.1 − 0.1) − 0 = 1`. The reward pays
/// 5 per unit poured past the target, so it is a reference for the returns' scale (e.g.
/// [`crate::rl::Exploration::best_return`]), not their maximum.
pub const TARGET_RETURN: f64 = 1.0;

/// `(1 − 5 (0.1 − c(a_rcv))) − 100 c(a_spill)`, `c` clipping to `[0, 1]`.
fn paper_reward() -> Result<ClosureReward> {
    use crate::task::{clip_unit as clip, unit_slope as inside};
    Ok(ClosureReward::new(
        2,
        move |x| 1.0 - 5.0 * (TARGET_AMOUNT - clip(x[0])) - 100.0 * clip(x[1]),
        move |x| dvector![5.0 * inside(x[0]), -100.0 * inside(x[1])],
    )?
    .with_hessian(|_| DMatrix::zeros(2, 2)))
}

impl<R: Pr2> DecomposedTask for Pr2Task<R> {
    fn state_dims(&self) -> &[usize] {
        &[2, 4, 8, 2]
    }

    fn action_bounds(&self) -> &[ActionBounds] {
        &self.bounds
    }

    fn reward(&self, k: usize) -> Option<&dyn Reward> {
        match k {
            2 => Some(&self.movement_reward),
            3 => Some(&self.outcome_reward),
            _ => None,
        }
    }

    /// The outcome `(a_rcv, a_spill)`: amounts, never negative.
    fn state_range(&self, k: usize) -> Option<crate::StateRange> {
        (k == 3).then(|| crate::StateRange::non_negative(2))
    }

    fn reset(&mut self, seed: u64) -> Result<DVector<f64>> {
        self.stage = None;
        self.amounts = None;
        self.robot.wait_for_operator(seed)?;
        self.receiver = self.robot.observe_receiver()?;
        self.stage = Some(0);
        Ok(DVector::from_row_slice(&self.receiver))
    }

    fn execute(&mut self, action: &DVector<f64>) -> Result<DVector<f64>> {
        let stage = self
            .stage
            .ok_or_else(|| Error::state("robot task", "call reset before execute"))?;
        if stage >= 3 {
            return Err(Error::state(
                "robot task",
                "the episode is over; call reset",
            ));
        }
        check_action(stage, &self.bounds[stage], action)?;
        let next = match stage {
            0 => {
                let reached = self.robot.move_to(PourPose {
                    height: action[0],
                    distance: action[1],
                })?;
                dvector![
                    reached.height,
                    reached.distance,
                    self.receiver[0],
                    self.receiver[1]
                ]
            }
            1 => self.robot.shake(action[0])?.to_vector(),
            _ => {
                let a = self.robot.read_amounts()?;
                self.robot.return_home()?;
                self.amounts = Some(a);
                dvector![a.poured, a.spilled]
            }
        };
        self.stage = Some(stage + 1);
        Ok(next)
    }

    fn outcome(&self) -> Vec<(String, f64)> {
        self.amounts
            .map(|a| {
                vec![
                    ("poured".to_string(), a.poured),
                    ("spilled".to_string(), a.spilled),
                ]
            })
            .unwrap_or_default()
    }
}
