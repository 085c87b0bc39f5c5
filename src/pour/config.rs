//! The pouring scene's settings: geometry, material, solver, motion, flow control, rewards.
//! All lengths in metres, times in seconds, angles in radians; validated in one place
//! ([`PourConfig::validate`]) before a scene is built.

use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::pour::outcome::{StateLayout, TaskConfig};

/// Everything that defines a pouring episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PourConfig {
    /// Containers.
    pub geometry: Geometry,
    /// Particles and surfaces.
    pub material: Material,
    /// Rapier's integration settings.
    pub solver: Solver,
    /// The gripper's motion.
    pub motion: Motion,
    /// How the flow is controlled.
    pub flow: FlowControl,
    /// Stop rules and the reward weights.
    pub task: TaskConfig,
    /// The paper's compact states (2, 3, 5, 4, 2) or the redundant ones (12, 13, 16, 4, 2).
    pub states: StateLayout,
}

impl Default for PourConfig {
    fn default() -> Self {
        PourConfig {
            geometry: Geometry::default(),
            material: Material::default(),
            solver: Solver::default(),
            motion: Motion::default(),
            flow: FlowControl::default(),
            task: TaskConfig::default(),
            states: StateLayout::Compact,
        }
    }
}

/// Container geometry (inner sizes; walls are added outside).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Geometry {
    /// Source cup inner size `[x, y, z]` (the pouring lip is on its `+x` wall).
    pub source_inner: [f64; 3],
    /// Receiver inner size `[x, y, z]`.
    pub receiver_inner: [f64; 3],
    /// Wall thickness of both containers (≥ 4 mm keeps particles from tunnelling).
    pub wall: f64,
    /// Length of the lip plate on top of the source's `+x` wall.
    pub lip_length: f64,
    /// Outward tilt of the lip from vertical.
    pub lip_angle: f64,
    /// Where the source cup stands at the start `[x, y]`.
    pub source_start: [f64; 2],
    /// The receiver's centre is drawn uniformly from `[x_min, x_max] × [y_min, y_max]`.
    pub receiver_region: [f64; 4],
}

impl Default for Geometry {
    fn default() -> Self {
        Geometry {
            source_inner: [0.05, 0.05, 0.06],
            receiver_inner: [0.08, 0.08, 0.05],
            wall: 0.004,
            lip_length: 0.0,
            lip_angle: 0.5,
            source_start: [-0.25, 0.0],
            receiver_region: [0.0, 0.08, -0.08, 0.08],
        }
    }
}

/// Particles and surface properties.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Material {
    /// Number of particles.
    pub particles: usize,
    /// Mean particle radius.
    pub radius: f64,
    /// Relative spread of the radii: particle `i` has radius `radius · (1 + spread · u_i)`
    /// with `u_i` evenly spread over `[−1, 1]` (a fixed low-discrepancy sequence, no RNG).
    /// Equal spheres in a box a whole number of diameters wide stack as a crystal that
    /// slides out as one block; a spread of 0.2 gives a random packing that flows.
    pub radius_spread: f64,
    /// Particle density (kg/m³).
    pub density: f64,
    /// Friction of particles.
    pub friction: f64,
    /// Restitution of particles (how they bounce).
    pub restitution: f64,
    /// Angular damping of particles (stands in for rolling friction).
    pub angular_damping: f64,
    /// Linear damping of particles.
    pub linear_damping: f64,
    /// Density of the receiver's walls (kg/m³); sets how easily it is pushed.
    pub receiver_density: f64,
    /// Friction between the containers and the ground.
    pub ground_friction: f64,
    /// Random speed (m/s) given to the settled particles per episode, so that outcomes
    /// vary between seeds as in the paper's simulator.
    pub jitter: f64,
}

impl Default for Material {
    fn default() -> Self {
        Material {
            particles: 100,
            radius: 0.005,
            radius_spread: 0.2,
            density: 1000.0,
            friction: 0.3,
            restitution: 0.5,
            angular_damping: 2.0,
            linear_damping: 0.05,
            receiver_density: 1000.0,
            ground_friction: 0.6,
            jitter: 0.01,
        }
    }
}

/// Rapier's integration settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Solver {
    /// Time step (default 1/180 s: with 4 solver iterations a 1/720 s substep; 1/240 s
    /// gives the same pouring statistics at 1.3 times the cost, see BENCHMARKS.md).
    pub dt: f64,
    /// Solver iterations per step.
    pub iterations: usize,
    /// `IntegrationParameters::length_unit` (about the particle size; 1 m makes every
    /// particle pair a contact and runs 10-60 times slower).
    pub length_unit: f64,
    /// Soft-CCD prediction distance of the particles.
    pub soft_ccd: f64,
    /// Gravity (m/s², downward positive).
    pub gravity: f64,
    /// Time the filled cup settles before the snapshot.
    pub settle_time: f64,
}

impl Default for Solver {
    fn default() -> Self {
        Solver {
            dt: 1.0 / 180.0,
            iterations: 4,
            length_unit: 0.02,
            soft_ccd: 0.01,
            gravity: 9.81,
            settle_time: 1.0,
        }
    }
}

/// The gripper's motion between the grasp and the flow control.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Motion {
    /// Height of the grip point while travelling.
    pub travel_height: f64,
    /// Height of the grip point at the pouring location.
    pub pour_height: f64,
    /// Length of the final approach: the cup comes down this far short (in `x`) of the
    /// pouring location and moves in horizontally at the pouring height, so a cup whose
    /// bottom is below the receiver's rim runs into the receiver's near wall and pushes it.
    pub approach: f64,
    /// Largest linear speed of the gripper.
    pub speed: f64,
    /// Linear acceleration and deceleration of the gripper: each move starts and ends at
    /// rest (an abrupt stop at full speed throws the top layer over the rim).
    pub acceleration: f64,
    /// Angular speed of returning the cup upright after the flow.
    pub return_speed: f64,
    /// Time everything settles after the cup is upright again.
    pub settle_time: f64,
    /// Standard deviation of the grasp slip (as a height ratio).
    pub grasp_slip: f64,
}

impl Default for Motion {
    fn default() -> Self {
        Motion {
            travel_height: 0.18,
            pour_height: 0.10,
            approach: 0.1,
            speed: 0.5,
            acceleration: 4.0,
            return_speed: 3.0,
            settle_time: 0.25,
            grasp_slip: 0.01,
        }
    }
}

/// How the flow is controlled once the cup is at the pouring location.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum FlowControl {
    /// Tip the cup about the grip point (the paper's simulation), a simple flow feedback:
    /// forward at `speed` until the first particle leaves the cup, then at `pour_speed`
    /// while fewer than `hold_fraction` of the particles are in the air, back at `speed`
    /// while at least twice as many are, holding the angle in between, so the flow is
    /// metered instead of dumped.
    Tipping {
        /// Angular speed before the flow starts and when backing off.
        speed: f64,
        /// Angular speed of tipping on once the tilt has reached `slow_from` or the flow
        /// has started.
        pour_speed: f64,
        /// The tilt from which the cup tips at `pour_speed`.
        slow_from: f64,
        /// Angular speed of tipping back while the flow is too strong.
        back_speed: f64,
        /// Amplitude of a vibration along the cup's axis while tipping (0: none).
        #[serde(default)]
        vibration_amplitude: f64,
        /// Frequency of that vibration (Hz).
        #[serde(default)]
        vibration_frequency: f64,
        /// Largest tilt.
        max_angle: f64,
        /// Fraction of the particles in flight at which the tilt is held (0: never hold).
        hold_fraction: f64,
    },
    /// Tilt to a fixed angle, then shake along the cup's axis (the robot experiment).
    Shaking {
        /// Tilt held while shaking.
        angle: f64,
        /// Shaking amplitude.
        amplitude: f64,
        /// Shaking frequency (Hz).
        frequency: f64,
        /// Angular speed of tilting to `angle`.
        tilt_speed: f64,
    },
}

impl Default for FlowControl {
    fn default() -> Self {
        FlowControl::Tipping {
            speed: 1.5,
            pour_speed: 0.3,
            slow_from: 1.3,
            back_speed: 2.5,
            vibration_amplitude: 0.002,
            vibration_frequency: 8.0,
            max_angle: 2.4,
            hold_fraction: 0.04,
        }
    }
}

/// The most particles a scene may hold (10 000; 1000 particles take about 6 s per episode).
pub const MAX_PARTICLES: usize = 10_000;
/// The most physics steps one timed phase (settling, the flow's timeout) may take.
pub const MAX_STEPS_PER_PHASE: usize = 200_000;

impl PourConfig {
    /// How many particles fit the source cup: a simple-cubic packing of the inner volume
    /// at the mean diameter (a random packing of the spread radii settles at about the
    /// same density; [`crate::pour::PourTask::new`] checks that they all settle inside).
    pub fn source_capacity(&self) -> usize {
        let d = 2.0 * self.material.radius;
        let n = |len: f64| (len / d).floor().max(0.0) as usize;
        let [x, y, z] = self.geometry.source_inner;
        n(x) * n(y) * n(z)
    }

    /// The radius of particle `i` (see [`Material::radius_spread`]).
    pub fn particle_radius(&self, i: usize) -> f64 {
        // The fractional parts of i·φ (φ the golden ratio) spread evenly over [0, 1).
        let u = (i as f64 * 0.618_033_988_749_894_9).fract();
        self.material.radius * (1.0 + self.material.radius_spread * (2.0 * u - 1.0))
    }

    /// Reads a configuration from JSON (missing fields take their defaults) and validates it.
    ///
    /// # Errors
    /// Malformed JSON or invalid values.
    pub fn from_json(json: &str) -> Result<Self> {
        let c: PourConfig = serde_json::from_str(json)?;
        c.validate()?;
        Ok(c)
    }
}
