//! A rapier3d particle pouring simulator with the paper's state machine and decomposed
//! states (Section IV, docs/method.md §8).
//!
//! A kinematic source cup with a lip on its `+x` wall, held by a simulated gripper, is
//! filled with spherical particles (settled once, snapshot, restored per episode with a
//! small random velocity each so outcomes vary between seeds as in the paper); a dynamic
//! receiver stands on the ground at a random place; the [`StateMachine`] grasps, moves,
//! tips (or shakes) and stops. Units: metres, seconds, radians; `z` is up.
//!
//! The five processes and their states ([`StateLayout::Compact`], dimensions 2, 3, 5, 4, 2):
//!
//! | state | contents | action |
//! |---|---|---|
//! | `x0` | receiver `x, y` | `a0`: grasp height (ratio of the cup's height) |
//! | `x1` | receiver `x, y`, actual grasp height (ratio) | `a1`: lip position relative to the receiver centre `(x, y)` |
//! | `x2` | receiver displacement `dx, dy`, its peak speed during the move, lip position relative to the receiver `(x, y)` | — |
//! | `x3` | average flow centre relative to the receiver `(x, y)`, flow variance (`var x + var y`), lip height `z` at the start of the flow | — |
//! | `x4` | `a_rcv`, `a_spill`: fractions of the particles in the receiver and spilled | — |
//!
//! [`StateLayout::Redundant`] (12, 13, 16, 4, 2) replaces the receiver pose by the 4 corners
//! of its mouth (`x, y, z` each; relative positions are then taken to the corners' centre)
//! and adds the lip's absolute `y` to `x2`.
//!
//! Rewards ([`TaskSettings`]): at `x2`, `−w_d (dx² + dy²) − w_s speed²` (compact; the
//! redundant `x2` holds no displacement, so only the speed term); at `x4`,
//! `1 − ((a_rcv − target)/target)² − w_spill a_spill / target` (amounts clipped to `[0, 1]`
//! so that a model's impossible predictions earn nothing): pouring exactly the target
//! scores 1, pouring too little or too much loses quadratically, and spilling a fraction
//! `s` of the material costs `w_spill · s / target` (defaults `target = 0.4`, `w_spill = 8`: spilling 5 % of
//! the particles costs as much as pouring nothing).
//!
//! The grasp height matters physically: the cup pivots about the grip point, so a low grip
//! raises the lip (a higher, faster pour that bounces) and a high grip lowers the cup's
//! bottom below the receiver's rim, where it can hit and push the receiver.
//!
//! Physics ([`Solver`]): rapier at `dt = 1/180` s with 4 solver iterations (a 1/720 s
//! substep), `length_unit = 0.02` m, soft CCD of 1 cm on the particles; kinematic walls move
//! less than their thickness per step (checked by [`PourConfig::validate`]). One episode
//! costs about 0.22 s of wall time with 100 particles and 0.84 s with 300 on the project's
//! 2-core machine (BENCHMARKS.md, "Pouring episode").

pub mod config;
pub mod machine;
mod scene;
mod task;

pub use config::{
    FlowControl, Geometry, Material, Motion, PourConfig, Solver, StateLayout, TaskSettings,
};
pub use machine::{FlowStatus, FlowStop, GripperPose, Phase, StateMachine};
pub use scene::Place;
pub use task::{EpisodeSummary, Frame, PourTask};

/// The lip tip in the source cup's frame (origin at the grip point) for a grip `grasp`
/// metres above the cup's outer bottom.
pub fn lip_tip_for(config: &PourConfig, grasp: f64) -> [f64; 3] {
    scene::Scene::lip_tip(config, grasp)
}
