//! A rapier3d particle pouring simulator with the paper's state machine and decomposed
//! states (Section IV, docs/method.md §8; the design and its measurements are in
//! docs/pouring.md).
//!
//! A kinematic source cup (5 × 5 × 6 cm inside, pouring over its `+x` rim), held by a
//! simulated gripper, is filled with 100 spheres of 5 mm mean radius (radii spread ±20 %, so
//! they pack at random instead of as a sliding crystal; settled once, snapshot, restored per
//! episode with a small random velocity each so outcomes vary between seeds as in the
//! paper); a dynamic receiver (8 × 8 × 5 cm) stands on the ground at a random place; the
//! [`StateMachine`] grasps, lifts, travels, descends short of the pouring location, moves in
//! horizontally, tips with flow feedback (or shakes) and stops. Units: metres, seconds,
//! radians; `z` is up.
//!
//! The five processes and their states ([`StateLayout::Compact`], dimensions 2, 3, 5, 4, 2):
//!
//! | state | contents | action |
//! |---|---|---|
//! | `x0` | receiver `x, y` | `a0`: grasp height (ratio of the cup's height) |
//! | `x1` | receiver `x, y`, actual grasp height (ratio) | `a1`: lip position relative to the receiver centre `(x, y)` |
//! | `x2` | receiver displacement `dx, dy` during the move, its peak speed, lip position relative to the receiver `(x, y)` | — |
//! | `x3` | average flow centre relative to the receiver `(x, y)`, flow variance (`var x + var y`), lip height `z` at the start of the flow | — |
//! | `x4` | `a_rcv`, `a_spill`: the amounts in the receiver and spilled, in the authors' units | — |
//!
//! [`StateLayout::Redundant`] (12, 13, 16, 4, 2) replaces the receiver pose by the 4 corners
//! of its mouth (`x, y, z` each; in `x2` their displacements; relative positions are then
//! taken to the corners' centre) and adds the lip's absolute `y` to `x2`.
//!
//! Units and rewards ([`TaskConfig`]): a particle in the receiver counts 0.0055 towards
//! `a_rcv`, a spilled one 0.1 towards `a_spill`; the target is `a_rcv = 0.3` (55 particles).
//! At `x4` the authors' `R = −100 max(0, 0.3 − a_rcv)² − max(0, a_rcv − 0.3)² −
//! max(0, a_spill)²`: pouring nothing costs −9, 5 spilled particles 0.25. At `x2`,
//! `−w_d ‖Δc‖² − w_v v²` over the mouth corners' displacement and the receiver's peak speed
//! during the move: a push of 1.5 cm at the gripper's speed costs about 0.2.
//!
//! Flow control ([`FlowControl::Tipping`]): tip fast to 1.3 rad, then slowly with a 2 mm,
//! 8 Hz vibration along the cup's axis (which turns the pile's stick-slip avalanches into a
//! stream); hold while 4 particles are in the air, tip back while 8 are or while any is
//! predicted to miss the receiver. Stops: the particles in the receiver plus those in the air
//! predicted (ballistically) to land in it reach the target; 5 particles spilled or predicted
//! to miss; the timeout.
//!
//! The grasp height matters physically: the cup pivots about the grip point, so a low grip
//! raises the lip (a higher pour that bounces out and moves the clean band closer to the
//! receiver's centre) and a high grip lowers the cup's bottom below the receiver's rim,
//! where the horizontal approach runs into the receiver's wall and pushes it.
//!
//! Physics ([`Solver`]): rapier at `dt = 1/180` s with 4 solver iterations (a 1/720 s
//! substep), `length_unit = 0.02` m, soft CCD of 1 cm on the particles; kinematic walls move
//! less than their thickness per step (checked by [`PourConfig::validate`]). One episode
//! costs about a quarter of a second of wall time with 100 particles on the project's 2-core
//! machine (BENCHMARKS.md, "Pouring episode").

mod config;
mod cup;
mod error;
mod machine;
mod outcome;
mod record;
mod scene;
pub mod sweep;
mod task;
mod validate;

pub use config::{
    FlowControl, Geometry, MAX_PARTICLES, MAX_STEPS_PER_PHASE, Material, Motion, PourConfig, Solver,
};
pub use error::SimulationError;
pub use machine::{FlowStatus, FlowStop, GripperPose, Phase, StateMachine};
pub use outcome::{OutcomeReward, SPILLED_PARTICLES, StateLayout, TaskConfig};
pub use record::{EpisodeSummary, Frame};
pub use scene::Place;
pub use task::PourTask;

impl PourConfig {
    /// The lip tip in the source cup's frame (origin at the grip point) for a grip `grasp`
    /// metres above the cup's outer bottom.
    pub fn lip_tip(&self, grasp: f64) -> [f64; 3] {
        scene::Scene::lip_tip(self, grasp)
    }
}
