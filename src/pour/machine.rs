//! The pouring state machine: grasp → lift → travel → descend → approach → flow control →
//! return → settle, as a plain type that turns time and particle counts into gripper poses. It does
//! not touch the physics, so it can be tested on its own.
//!
//! The gripper pose is the grip point (the cup's pivot) and the cup's tilt about the `+y`
//! axis: a tilt `θ` carries a point at height `L` above the pivot to `(L sin θ, 0, L cos θ)`,
//! so the lip on the `+x` wall moves toward `+x` and down.

use serde::{Deserialize, Serialize};

use crate::pour::config::{FlowControl, Motion};
use crate::pour::outcome::TaskConfig;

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
    /// Descending to the pouring height, short of the pouring location.
    Descend,
    /// Moving horizontally at the pouring height into the pouring location.
    Approach,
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
    /// Of those in the air, how many will miss the receiver (ballistic prediction).
    pub missing: usize,
    /// Particles still in the cup's box but past the inner face of its front wall (on the
    /// wall's top or the lip): on their way out ([`FlowControl::Shaking`]'s stop counts them;
    /// the pouring task counts them only while [`StateMachine::counts_leaving`]).
    pub leaving: usize,
}

/// How far short of the tilt at which particles last left the cup the tipping slows down
/// again after backing off (rad).
const FLOW_TILT_MARGIN: f64 = 0.1;

/// The pouring state machine (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct StateMachine {
    motion: Motion,
    flow: FlowControl,
    target_count: usize,
    hold_count: usize,
    spill_limit: usize,
    landing_prediction: bool,
    timeout: f64,
    phase: Phase,
    time_in_phase: f64,
    pose: GripperPose,
    pour_position: [f64; 3],
    stop: Option<FlowStop>,
    flow_tilt: Option<f64>,
    last_flowing: usize,
    linear_speed: f64,
}

impl StateMachine {
    /// A machine holding the cup at `start`; `particles` sets the flow-hold count.
    pub fn new(
        motion: Motion,
        flow: FlowControl,
        task: &TaskConfig,
        particles: usize,
        start: GripperPose,
    ) -> Self {
        StateMachine {
            motion,
            flow,
            target_count: task.target_particles(),
            hold_count: match flow {
                FlowControl::Tipping { hold_fraction, .. } => {
                    (hold_fraction * particles as f64).ceil() as usize
                }
                FlowControl::Shaking { .. } => 0,
            },
            spill_limit: task.spill_limit,
            landing_prediction: task.landing_prediction,
            timeout: task.timeout,
            phase: Phase::Grasped,
            time_in_phase: 0.0,
            pose: start,
            pour_position: start.position,
            stop: None,
            flow_tilt: None,
            last_flowing: 0,
            linear_speed: 0.0,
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

    /// Whether the stop counts [`FlowStatus::leaving`] (the shaking flow control's does):
    /// a caller need count those particles only then.
    pub fn counts_leaving(&self) -> bool {
        matches!(self.flow, FlowControl::Shaking { .. })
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
        match self.phase {
            Phase::Grasped | Phase::Done => {}
            Phase::Lift => {
                let mut target = self.pose.position;
                target[2] = self.motion.travel_height;
                if self.glide(target, dt) {
                    self.enter(Phase::Travel);
                }
            }
            Phase::Travel => {
                let mut target = self.approach_start();
                target[2] = self.motion.travel_height;
                if self.glide(target, dt) {
                    self.enter(Phase::Descend);
                }
            }
            Phase::Descend => {
                if self.glide(self.approach_start(), dt) {
                    self.enter(Phase::Approach);
                }
            }
            Phase::Approach => {
                if self.glide(self.pour_position, dt) {
                    self.enter(Phase::Flow);
                }
            }
            Phase::Flow => self.flow_step(dt, status),
            Phase::Return => {
                let upright = move_axis(&mut self.pose.tilt, 0.0, self.motion.return_speed * dt);
                let step = self.motion.speed * dt;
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

    /// Moves the grip point in a straight line toward `target`, starting and ending at rest:
    /// the speed grows by at most `motion.acceleration · dt` per step, is at most
    /// `motion.speed`, and is low enough to stop at the target; `true` once there.
    fn glide(&mut self, target: [f64; 3], dt: f64) -> bool {
        let p = self.pose.position;
        let left = (0..3)
            .map(|i| (target[i] - p[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        let a = self.motion.acceleration;
        let speed = (self.linear_speed + a * dt)
            .min(self.motion.speed)
            .min((2.0 * a * left).sqrt());
        self.linear_speed = speed;
        // At least a sliver per step, so the stop at the target cannot stall.
        let arrived = move_towards(&mut self.pose.position, target, (speed * dt).max(1e-9));
        if arrived {
            self.linear_speed = 0.0;
        }
        arrived
    }

    fn flow_step(&mut self, dt: f64, mut status: FlowStatus) {
        if !self.landing_prediction {
            status.missing = 0;
        }
        // Particles in the air count where they will land (ballistic prediction): into the
        // receiver towards the target, outside it towards the spill limit. Counting only
        // what has landed stops the flow too late: by the time the limit's particles are on
        // the ground, the ones behind them are already in the air. Without the prediction
        // (`TaskConfig::landing_prediction`), nothing in the air counts as missing.
        let landing_in = status.flowing.saturating_sub(status.missing);
        match self.flow {
            FlowControl::Tipping {
                speed,
                pour_speed,
                slow_from,
                back_speed,
                max_angle,
                vibration_amplitude,
                vibration_frequency,
                ..
            } => {
                // Fast up to just short of the tilt at which the last flow started (before
                // any did, up to `slow_from`), slowly beyond.
                if status.flowing > 0 && self.last_flowing == 0 {
                    self.flow_tilt = Some(self.pose.tilt);
                }
                self.last_flowing = status.flowing;
                let slow_beyond = self.flow_tilt.map_or(slow_from, |t| t - FLOW_TILT_MARGIN);
                let forward = if self.pose.tilt < slow_beyond {
                    speed
                } else {
                    pour_speed
                };
                // Finer metering for the last few particles.
                let remaining = self.target_count.saturating_sub(status.poured + landing_in);
                let hold_flowing = if remaining <= 3 * self.hold_count {
                    (self.hold_count / 4).max(1).min(self.hold_count)
                } else {
                    self.hold_count
                };
                if status.missing == 0 && (hold_flowing == 0 || status.flowing < hold_flowing) {
                    move_axis(&mut self.pose.tilt, max_angle, forward * dt);
                } else if status.missing > 0 || status.flowing >= 2 * hold_flowing {
                    move_axis(&mut self.pose.tilt, 0.0, back_speed * dt);
                }
                self.shake(vibration_amplitude, vibration_frequency);
            }
            FlowControl::Shaking {
                angle,
                amplitude,
                frequency,
                tilt_speed,
            } => {
                if move_axis(&mut self.pose.tilt, angle, tilt_speed * dt) {
                    self.shake(amplitude, frequency);
                }
            }
        }
        // Shaking throws the material over the lip in bursts: what is on the lip when the
        // target is reached still pours, so the shaking stop counts it as on its way, as a
        // robot's camera sees the flow at the lip.
        let on_the_way = if self.counts_leaving() {
            landing_in + status.leaving
        } else {
            landing_in
        };
        self.stop = if status.poured + on_the_way >= self.target_count {
            Some(FlowStop::TargetReached)
        } else if status.spilled + status.missing >= self.spill_limit {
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

impl StateMachine {
    /// Where the final approach starts: `motion.approach` short of the pouring position in
    /// `x`, at the pouring height.
    fn approach_start(&self) -> [f64; 3] {
        let p = self.pour_position;
        [p[0] - self.motion.approach, p[1], p[2]]
    }

    /// Offsets the grip point from the pouring position along the cup's axis,
    /// `(sin θ, 0, cos θ)`, by `amplitude · sin(2π · frequency · t)`.
    fn shake(&mut self, amplitude: f64, frequency: f64) {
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
