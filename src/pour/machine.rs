//! The pouring state machine: grasp → lift → travel → descend → flow control → return →
//! settle, as a plain type that turns time and particle counts into gripper poses. It does
//! not touch the physics, so it can be tested on its own.
//!
//! The gripper pose is the grip point (the cup's pivot) and the cup's tilt about the `+y`
//! axis: a tilt `θ` carries a point at height `L` above the pivot to `(L sin θ, 0, L cos θ)`,
//! so the lip on the `+x` wall moves toward `+x` and down.

use serde::{Deserialize, Serialize};

use crate::pour::config::{FlowControl, Motion, TaskSettings};

/// The grip point and the cup's tilt.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GripperPose {
    /// Grip point (the pivot), world frame.
    pub position: [f64; 3],
    /// Tilt about `+y` (0 = upright).
    pub tilt: f64,
}

/// Where the state machine is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    /// Holding the cup at the start, waiting for the pouring location.
    Grasped,
    /// Lifting to the travel height.
    Lift,
    /// Travelling above the pouring location.
    Travel,
    /// Descending to the pouring height.
    Descend,
    /// Tipping or shaking until a stop rule fires.
    Flow,
    /// Turning the cup upright again.
    Return,
    /// Holding still while the material settles.
    Settle,
    /// The episode's motion is over.
    Done,
}

/// Why the flow stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FlowStop {
    /// The poured amount reached the target.
    TargetReached,
    /// The spilled particles reached the limit.
    SpillLimit,
    /// The flow-control timeout passed.
    Timeout,
}

/// The particle counts the flow control reacts to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FlowStatus {
    /// Particles in the receiver.
    pub poured: usize,
    /// Particles on the ground outside both containers.
    pub spilled: usize,
    /// Particles in the air.
    pub flowing: usize,
}

/// The pouring state machine (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct StateMachine {
    motion: Motion,
    flow: FlowControl,
    target_count: usize,
    hold_count: usize,
    spill_limit: usize,
    timeout: f64,
    phase: Phase,
    time_in_phase: f64,
    pose: GripperPose,
    pour_position: [f64; 3],
    stop: Option<FlowStop>,
}

impl StateMachine {
    /// A machine holding the cup at `start`; `particles` sets the target count.
    pub fn new(
        motion: Motion,
        flow: FlowControl,
        task: &TaskSettings,
        particles: usize,
        start: GripperPose,
    ) -> Self {
        StateMachine {
            motion,
            flow,
            target_count: ((task.target * particles as f64).ceil() as usize).max(1),
            hold_count: match flow {
                FlowControl::Tipping { hold_fraction, .. } => {
                    (hold_fraction * particles as f64).ceil() as usize
                }
                FlowControl::Shaking { .. } => 0,
            },
            spill_limit: task.spill_limit,
            timeout: task.timeout,
            phase: Phase::Grasped,
            time_in_phase: 0.0,
            pose: start,
            pour_position: start.position,
            stop: None,
        }
    }

    /// Starts moving to the pouring location (the grip point's target).
    pub fn start_move(&mut self, pour_position: [f64; 3]) {
        self.pour_position = pour_position;
        self.enter(Phase::Lift);
    }

    /// Replaces the flow control (before the flow starts, e.g. a shaking amplitude chosen
    /// by a planner).
    pub fn set_flow(&mut self, flow: FlowControl) {
        self.flow = flow;
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The current pose.
    pub fn pose(&self) -> GripperPose {
        self.pose
    }

    /// Why the flow stopped, once it has.
    pub fn stop_reason(&self) -> Option<FlowStop> {
        self.stop
    }

    /// The particle count that stops the flow as "target reached".
    pub fn target_count(&self) -> usize {
        self.target_count
    }

    fn enter(&mut self, phase: Phase) {
        self.phase = phase;
        self.time_in_phase = 0.0;
    }

    /// Advances by `dt` with the current counts and returns the pose for the next step.
    pub fn advance(&mut self, dt: f64, status: FlowStatus) -> GripperPose {
        self.time_in_phase += dt;
        let step = self.motion.speed * dt;
        match self.phase {
            Phase::Grasped | Phase::Done => {}
            Phase::Lift => {
                if move_axis(&mut self.pose.position[2], self.motion.travel_height, step) {
                    self.enter(Phase::Travel);
                }
            }
            Phase::Travel => {
                let target = [
                    self.pour_position[0],
                    self.pour_position[1],
                    self.motion.travel_height,
                ];
                if move_towards(&mut self.pose.position, target, step) {
                    self.enter(Phase::Descend);
                }
            }
            Phase::Descend => {
                if move_towards(&mut self.pose.position, self.pour_position, step) {
                    self.enter(Phase::Flow);
                }
            }
            Phase::Flow => self.flow_step(dt, status),
            Phase::Return => {
                let upright = move_axis(&mut self.pose.tilt, 0.0, self.motion.return_speed * dt);
                let home = move_towards(&mut self.pose.position, self.pour_position, step);
                if upright && home {
                    self.enter(Phase::Settle);
                }
            }
            Phase::Settle => {
                if self.time_in_phase >= self.motion.settle_time {
                    self.enter(Phase::Done);
                }
            }
        }
        self.pose
    }

    fn flow_step(&mut self, dt: f64, status: FlowStatus) {
        match self.flow {
            FlowControl::Tipping {
                speed, max_angle, ..
            } => {
                let hold_flowing = self.hold_count;
                if hold_flowing == 0 || status.flowing < hold_flowing {
                    move_axis(&mut self.pose.tilt, max_angle, speed * dt);
                } else if status.flowing >= 2 * hold_flowing {
                    move_axis(&mut self.pose.tilt, 0.0, speed * dt);
                }
            }
            FlowControl::Shaking {
                angle,
                amplitude,
                frequency,
                tilt_speed,
            } => {
                if move_axis(&mut self.pose.tilt, angle, tilt_speed * dt) {
                    // Shake along the cup's axis, (sin θ, 0, cos θ).
                    let phase = 2.0 * std::f64::consts::PI * frequency * self.time_in_phase;
                    let offset = amplitude * phase.sin();
                    let (s, c) = self.pose.tilt.sin_cos();
                    self.pose.position = [
                        self.pour_position[0] + offset * s,
                        self.pour_position[1],
                        self.pour_position[2] + offset * c,
                    ];
                }
            }
        }
        // Particles in the air will mostly land in the receiver: count them in, or the cup
        // keeps pouring while they fall.
        self.stop = if status.poured + status.flowing >= self.target_count {
            Some(FlowStop::TargetReached)
        } else if status.spilled >= self.spill_limit {
            Some(FlowStop::SpillLimit)
        } else if self.time_in_phase >= self.timeout {
            Some(FlowStop::Timeout)
        } else {
            None
        };
        if self.stop.is_some() {
            self.enter(Phase::Return);
        }
    }
}

/// Moves `x` toward `target` by at most `step`; `true` once there.
fn move_axis(x: &mut f64, target: f64, step: f64) -> bool {
    let d = target - *x;
    if d.abs() <= step {
        *x = target;
        true
    } else {
        *x += step * d.signum();
        false
    }
}

/// Moves `p` toward `target` in a straight line by at most `step`; `true` once there.
fn move_towards(p: &mut [f64; 3], target: [f64; 3], step: f64) -> bool {
    let d = [target[0] - p[0], target[1] - p[1], target[2] - p[2]];
    let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    if len <= step {
        *p = target;
        true
    } else {
        for i in 0..3 {
            p[i] += step * d[i] / len;
        }
        false
    }
}
