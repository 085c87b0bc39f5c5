//! [`SimPr2`]: a stand-in for the robot, built on the pouring scene with the shaking skill.
//!
//! * Workspace: the shoulder stands at `shoulder` (robot frame = scene frame); the lip must
//!   stay within `[reach_min, reach_max]` horizontally of it and below `max_lip_height`,
//!   the cup's bottom must clear the table, and the receiver's rim when the cup is over
//!   the receiver.
//!   Anything else is [`RobotError::Unreachable`] with the reason.
//! * Grasp: fixed at half the cup's height (the robot holds the cup from the start).
//! * Cameras: camera 1 measures `x`, camera 2 `y`; each reports the receiver movement, the
//!   average flow position relative to the receiver, the flow variance (half the scene's
//!   `var x + var y`) and the amount that flowed, with Gaussian noise.
//! * Operator: places the receiver at a random position of the scene's region per episode.
//! * Timing: [`SimPr2::robot_seconds`] adds up how long the real robot would take (arm
//!   motion at `arm_speed`, the shaking as simulated, fixed overheads for planning, going
//!   home and the operator).

use rand::RngExt;
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use nalgebra::DVector;

use crate::error::Result;
use crate::pour::{FlowControl, PourConfig, PourTask, TaskConfig};
use crate::pr2::RobotError;
use crate::pr2::{Amounts, CameraReading, PourPose, Pr2};
use crate::task::DecomposedTask;

/// Settings of [`SimPr2`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimPr2Config {
    /// The pouring scene (its flow control is replaced by shaking).
    pub scene: PourConfig,
    /// Shoulder position `(x, y)`.
    pub shoulder: [f64; 2],
    /// Horizontal reach of the lip from the shoulder, `[min, max]`.
    pub reach: [f64; 2],
    /// Highest lip position above the ground.
    pub max_lip_height: f64,
    /// Tilt held while shaking (1.5 rad: below the angle at which the pile slides out
    /// as one avalanche, so the amplitude meters the flow; at 1.9 rad the simulated cup
    /// poured about half its particles whatever the amplitude, against a target of 0.1).
    pub shake_angle: f64,
    /// Shaking frequency (Hz).
    pub shake_frequency: f64,
    /// Standard deviation of where the arm ends up (m).
    pub arm_noise: f64,
    /// Standard deviation of the cameras' positions and amounts.
    pub camera_noise: f64,
    /// Arm speed for the timing (m/s).
    pub arm_speed: f64,
    /// Fixed seconds per episode: motion planning, going home, the operator.
    pub overhead: f64,
}

impl SimPr2Config {
    /// The robot's cup and material: a 6 × 6 × 10 cm cup with a 1.5 cm lip holding 100
    /// equal 5 mm spheres, moved in from above (no horizontal approach), and the amounts as
    /// fractions of the material as in Section V (target 0.1, a tenth of it).
    pub fn robot_scene() -> PourConfig {
        let mut scene = PourConfig::default();
        scene.geometry.source_inner = [0.06, 0.06, 0.10];
        scene.geometry.lip_length = 0.015;
        scene.material.radius_spread = 0.0;
        scene.motion.travel_height = 0.25;
        scene.motion.approach = 0.0;
        scene.motion.settle_time = 0.4;
        scene.task = TaskConfig {
            target: 0.1,
            amount_per_particle: 0.01,
            spill_per_particle: 0.01,
            timeout: 4.0,
            ..TaskConfig::normalised()
        };
        scene
    }
}

impl Default for SimPr2Config {
    fn default() -> Self {
        SimPr2Config {
            scene: SimPr2Config::robot_scene(),
            shoulder: [-0.45, 0.0],
            reach: [0.2, 0.6],
            max_lip_height: 0.3,
            shake_angle: 1.5,
            shake_frequency: 4.0,
            arm_noise: 0.002,
            camera_noise: 0.002,
            arm_speed: 0.1,
            overhead: 30.0,
        }
    }
}

/// The simulated robot (module docs).
pub struct SimPr2 {
    config: SimPr2Config,
    task: PourTask,
    rng: Xoshiro256PlusPlus,
    receiver: [f64; 2],
    robot_seconds: f64,
}

const GRASP: f64 = 0.5;

/// The least height of the cup's bottom above the table when it arrives (m).
const GROUND_CLEARANCE: f64 = 0.005;

impl SimPr2 {
    /// Builds the scene (settles the filled cup once).
    ///
    /// # Errors
    /// An invalid scene configuration.
    pub fn new(config: SimPr2Config) -> Result<Self> {
        let mut scene = config.scene.clone();
        scene.flow = shaking(&config, 0.0);
        let task = PourTask::new(scene)?;
        Ok(SimPr2 {
            config,
            task,
            rng: Xoshiro256PlusPlus::seed_from_u64(0),
            receiver: [0.0; 2],
            robot_seconds: 0.0,
        })
    }

    /// Seconds the real robot would have spent so far.
    pub fn robot_seconds(&self) -> f64 {
        self.robot_seconds
    }

    /// The simulated scene (for pictures and summaries).
    pub fn scene(&self) -> &PourTask {
        &self.task
    }

    fn noise(&mut self, sd: f64) -> f64 {
        if sd > 0.0 {
            sd * self.rng.sample::<f64, _>(StandardNormal)
        } else {
            0.0
        }
    }

    /// A point of the cup's frame (`x` forward, `z` up, origin at the grip) seen from the
    /// grip with the cup tilted by the shaking angle: `(x cos θ + z sin θ, −x sin θ + z cos θ)`.
    fn tilted(&self, [x, z]: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.config.shake_angle.sin_cos();
        [x * c + z * s, -x * s + z * c]
    }

    /// The lip tip from the grip, upright (`[x, z]`) and at the shaking tilt.
    fn lip_offsets(&self) -> ([f64; 2], [f64; 2]) {
        let lip = self.config.scene.lip_tip(GRASP * self.cup_height());
        ([lip[0], lip[2]], self.tilted([lip[0], lip[2]]))
    }

    fn cup_height(&self) -> f64 {
        let g = &self.config.scene.geometry;
        g.source_inner[2] + g.wall
    }

    /// The lowest point of the cup below the grip at the shaking tilt (its bottom corners,
    /// its top edge and the lip).
    fn lowest_tilted(&self) -> f64 {
        let g = &self.config.scene.geometry;
        let (half, grasp) = (0.5 * g.source_inner[0] + g.wall, GRASP * self.cup_height());
        let top = self.cup_height() - grasp;
        let (_, lip) = self.lip_offsets();
        [[half, -grasp], [-half, -grasp], [half, top], [-half, top]]
            .into_iter()
            .map(|p| self.tilted(p)[1])
            .fold(lip[1], f64::min)
    }

    /// Where the lip would be while shaking for `pose` (its height above the rim and its
    /// distance from the receiver's centre are the pose's at the shaking tilt, as on the
    /// robot), the grip's height, and the checks of the workspace model.
    fn check_reachable(&self, pose: PourPose) -> Result<([f64; 3], f64)> {
        let g = &self.config.scene.geometry;
        let rim = g.wall + g.receiver_inner[2];
        let lip = [
            self.receiver[0] - pose.distance,
            self.receiver[1],
            rim + pose.height,
        ];
        let d = (lip[0] - self.config.shoulder[0]).hypot(lip[1] - self.config.shoulder[1]);
        let [lo, hi] = self.config.reach;
        if d < lo || d > hi {
            return Err(RobotError::Unreachable {
                reason: format!(
                    "the lip would be {d:.3} m from the shoulder, outside the reach [{lo}, {hi}] m"
                ),
            }
            .into());
        }
        if lip[2] > self.config.max_lip_height {
            return Err(RobotError::Unreachable {
                reason: format!(
                    "the lip would be {:.3} m high, above {} m",
                    lip[2], self.config.max_lip_height
                ),
            }
            .into());
        }
        let (_, tilted_lip) = self.lip_offsets();
        let grip_z = lip[2] - tilted_lip[1];
        // Upright, on its way in, the cup's bottom is higher than anything of it tilted.
        let lowest = grip_z + self.lowest_tilted();
        if lowest < GROUND_CLEARANCE {
            return Err(RobotError::Unreachable {
                reason: format!(
                    "the cup's lowest point ({lowest:.3} m) would be below the table (clearance {GROUND_CLEARANCE} m)"
                ),
            }
            .into());
        }
        let over_receiver = pose.distance < 0.5 * g.receiver_inner[0] + g.wall;
        if over_receiver && lowest < rim + 0.005 {
            return Err(RobotError::Unreachable {
                reason: format!(
                    "the cup's lowest point ({lowest:.3} m) would hit the receiver's rim ({rim:.3} m)"
                ),
            }
            .into());
        }
        Ok((lip, grip_z))
    }
}

fn shaking(config: &SimPr2Config, amplitude: f64) -> FlowControl {
    FlowControl::Shaking {
        angle: config.shake_angle,
        amplitude,
        frequency: config.shake_frequency,
        tilt_speed: 0.8,
    }
}

impl Pr2 for SimPr2 {
    fn wait_for_operator(&mut self, seed: u64) -> Result<()> {
        self.rng = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x0bad_cafe);
        let x0 = self.task.reset(seed)?;
        self.receiver = [x0[0], x0[1]];
        self.robot_seconds += self.config.overhead;
        Ok(())
    }

    fn observe_receiver(&mut self) -> Result<[f64; 2]> {
        Ok(self.receiver)
    }

    fn move_to(&mut self, pose: PourPose) -> Result<PourPose> {
        let (lip, grip_z) = self.check_reachable(pose)?;
        let (upright, tilted) = self.lip_offsets();
        self.task.execute(&DVector::from_element(1, GRASP))?;
        self.task.set_pour_height(grip_z)?;
        // The scene places the upright lip at the action's offset from the receiver; the
        // pose is the tilted lip's, `tilted[0] − upright[0]` further forward.
        let shift = tilted[0] - upright[0];
        let x2 = self
            .task
            .execute(&DVector::from_vec(vec![-pose.distance - shift, 0.0]))?;
        let start = self.config.scene.geometry.source_start;
        let travel = (lip[0] - start[0]).hypot(lip[1] - start[1])
            + 2.0 * self.config.scene.motion.travel_height;
        self.robot_seconds += travel / self.config.arm_speed;
        let (nh, nd) = (
            self.noise(self.config.arm_noise),
            self.noise(self.config.arm_noise),
        );
        Ok(PourPose {
            height: pose.height + nh,
            distance: -(x2[3] + shift) + nd,
        })
    }

    fn shake(&mut self, amplitude: f64) -> Result<CameraReading> {
        let flow = shaking(&self.config, amplitude);
        self.task.set_flow(flow)?;
        let before = self.task.summary().map_or(0.0, |s| s.sim_time);
        let x3 = self.task.execute(&DVector::zeros(0))?;
        let s = self.task.summary().cloned().unwrap_or_default();
        self.robot_seconds += s.sim_time - before;
        let moved = self.task.receiver_displacement().unwrap_or([0.0; 2]);
        let n = self.config.scene.material.particles as f64;
        let flowed = (s.poured + s.spilled) as f64 / n;
        let sd = self.config.camera_noise;
        let mut camera = |axis: usize| -> [f64; 4] {
            [
                moved[axis] + self.noise(sd),
                x3[axis] + self.noise(sd),
                (0.5 * x3[2] + self.noise(sd * sd)).max(0.0),
                flowed + self.noise(sd),
            ]
        };
        Ok(CameraReading {
            cameras: [camera(0), camera(1)],
        })
    }

    fn read_amounts(&mut self) -> Result<Amounts> {
        let x4 = self.task.execute(&DVector::zeros(0))?;
        Ok(Amounts {
            poured: x4[0],
            spilled: x4[1],
        })
    }

    fn return_home(&mut self) -> Result<()> {
        self.robot_seconds += 0.4 / self.config.arm_speed;
        Ok(())
    }
}
