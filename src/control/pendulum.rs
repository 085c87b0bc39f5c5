//! Gymnasium's `Pendulum-v1`, exactly (gymnasium/envs/classic_control/pendulum.py,
//! Gymnasium 1.x): a pendulum of mass `m = 1`, length `l = 1` under gravity `g = 10`,
//! torque `u ∈ [−2, 2]`, steps of `dt = 0.05` s, 200 steps per episode.
//!
//! ```text
//! θ̇'  = clip(θ̇ + (3g/(2l) sin θ + 3/(m l²) u) dt, −8, 8)
//! θ'  = θ + θ̇' dt
//! cost = norm(θ)² + 0.1 θ̇² + 0.001 u²      (norm(θ) = ((θ + π) mod 2π) − π)
//! ```
//!
//! with the cost computed on the state before the step and the torque clipped to its
//! bounds first. The observation (and the planner's state) is `[cos θ, sin θ, θ̇]`; an
//! episode starts at `θ ~ U[−π, π]`, `θ̇ ~ U[−1, 1]`. The reward is `−cost`
//! ([`PendulumReward`], on `[cos θ, sin θ, θ̇, u]` with `norm(θ) = atan2(sin θ, cos θ)`).
//! [`Pendulum::true_model`] is the same step as a [`ProcessModel`](crate::ProcessModel)
//! with its exact Jacobian, the planner's true-model baseline.

use std::f64::consts::PI;

use nalgebra::{DMatrix, DVector};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::analytic::FnModel;
use crate::check::{Interval, all_positive, at_least, in_range};
use crate::error::{Error, Result, check_dim, check_finite};
use crate::task::{ActionBounds, Reward, Step, StepTask};

/// The constants of the pendulum; `Default` is Gymnasium's `Pendulum-v1`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PendulumConfig {
    /// Gravity (Gymnasium's default `g = 10.0`).
    pub gravity: f64,
    /// Mass (1.0).
    pub mass: f64,
    /// Length (1.0).
    pub length: f64,
    /// Step (0.05 s).
    pub dt: f64,
    /// Speed limit (8 rad/s).
    pub max_speed: f64,
    /// Torque limit (2.0).
    pub max_torque: f64,
    /// Steps per episode (the `TimeLimit` of 200).
    pub steps: usize,
}

impl Default for PendulumConfig {
    fn default() -> Self {
        PendulumConfig {
            gravity: 10.0,
            mass: 1.0,
            length: 1.0,
            dt: 0.05,
            max_speed: 8.0,
            max_torque: 2.0,
            steps: 200,
        }
    }
}

impl PendulumConfig {
    /// Checks every constant.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a non-positive or non-finite constant, or no steps.
    pub fn validate(&self) -> Result<()> {
        all_positive(&[
            ("pendulum.gravity", self.gravity),
            ("pendulum.mass", self.mass),
            ("pendulum.length", self.length),
            ("pendulum.dt", self.dt),
            ("pendulum.max_speed", self.max_speed),
            ("pendulum.max_torque", self.max_torque),
        ])?;
        at_least("pendulum.steps", self.steps, 1)
    }

    /// One step from `(θ, θ̇)` with torque `u` (already clipped): `(θ', θ̇')` and whether
    /// the speed was clipped.
    fn step(&self, theta: f64, theta_dot: f64, u: f64) -> (f64, f64, bool) {
        let (g, m, l, dt) = (self.gravity, self.mass, self.length, self.dt);
        let free = theta_dot + (3.0 * g / (2.0 * l) * theta.sin() + 3.0 / (m * l * l) * u) * dt;
        let new_dot = free.clamp(-self.max_speed, self.max_speed);
        (theta + new_dot * dt, new_dot, free.abs() > self.max_speed)
    }
}

/// Gymnasium's `angle_normalize`: `((θ + π) mod 2π) − π`, in `[−π, π)`.
pub fn angle_normalize(theta: f64) -> f64 {
    (theta + PI).rem_euclid(2.0 * PI) - PI
}

/// The pendulum task (module docs).
#[derive(Debug, Clone)]
pub struct Pendulum {
    config: PendulumConfig,
    bounds: ActionBounds,
    reward: PendulumReward,
    theta: f64,
    theta_dot: f64,
    step: usize,
    cost: f64,
    upright: usize,
    started: bool,
}

/// `|norm(θ)|` below which a step counts as upright in [`StepTask::outcome`] (0.2 rad).
pub const UPRIGHT_ANGLE: f64 = 0.2;

impl Pendulum {
    /// A pendulum with `config`.
    ///
    /// # Errors
    /// As [`PendulumConfig::validate`].
    pub fn new(config: PendulumConfig) -> Result<Self> {
        config.validate()?;
        let t = config.max_torque;
        Ok(Pendulum {
            bounds: ActionBounds::from_pairs(&[(-t, t)])?,
            reward: PendulumReward,
            config,
            theta: 0.0,
            theta_dot: 0.0,
            step: 0,
            cost: 0.0,
            upright: 0,
            started: false,
        })
    }

    /// Gymnasium's `Pendulum-v1`.
    pub fn gymnasium() -> Self {
        Self::new(PendulumConfig::default()).expect("the default constants are valid")
    }

    /// The constants.
    pub fn config(&self) -> &PendulumConfig {
        &self.config
    }

    /// `(θ, θ̇)`, θ not normalised (as Gymnasium keeps it).
    pub fn angle_state(&self) -> (f64, f64) {
        (self.theta, self.theta_dot)
    }

    /// Starts an episode at `(θ, θ̇)` (Gymnasium's `reset` with a given state).
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite state; [`Error::InvalidParameter`] for a speed
    /// beyond `max_speed` (outside Gymnasium's observation space).
    pub fn reset_to(&mut self, theta: f64, theta_dot: f64) -> Result<DVector<f64>> {
        check_finite("pendulum state", [theta, theta_dot].iter())?;
        let max = self.config.max_speed;
        in_range("pendulum speed", theta_dot, Interval::closed(-max, max))?;
        (self.theta, self.theta_dot) = (theta, theta_dot);
        (self.step, self.cost, self.upright, self.started) = (0, 0.0, 0, true);
        Ok(self.observe())
    }

    fn observe(&self) -> DVector<f64> {
        DVector::from_vec(vec![self.theta.cos(), self.theta.sin(), self.theta_dot])
    }

    /// The step as a process model on `[cos θ, sin θ, θ̇, u]` with its exact Jacobian
    /// (`θ = atan2(sin θ, cos θ)`; zero derivative through a clipped speed): what the
    /// planner gets as the true-model baseline.
    pub fn true_model(&self) -> FnModel {
        let (c1, c2) = (self.config, self.config);
        FnModel::new(
            4,
            3,
            move |x| true_step(&c1, x).0,
            move |x| true_step(&c2, x).1,
        )
        .expect("dimensions 4 and 3 are valid")
    }
}

/// The model step and its Jacobian on `[cos θ, sin θ, θ̇, u]`.
fn true_step(c: &PendulumConfig, x: &DVector<f64>) -> (DVector<f64>, DMatrix<f64>) {
    let (co, si, dot, u) = (x[0], x[1], x[2], x[3].clamp(-c.max_torque, c.max_torque));
    let theta = si.atan2(co);
    let (th, new_dot, clipped) = c.step(theta, dot, u);
    let r2 = (co * co + si * si).max(1e-300);
    let dtheta = [-si / r2, co / r2]; // ∂θ/∂(cos, sin)
    let gate = if clipped { 0.0 } else { 1.0 };
    let k = 3.0 * c.gravity / (2.0 * c.length) * c.dt;
    let b = 3.0 / (c.mass * c.length * c.length) * c.dt;
    let u_gate = if x[3].abs() <= c.max_torque { 1.0 } else { 0.0 };
    // ∂θ̇'/∂(θ, θ̇, u) and ∂θ'/∂(θ, θ̇, u).
    let ddot = [gate * k * theta.cos(), gate, gate * b * u_gate];
    let dth = [1.0 + c.dt * ddot[0], c.dt * ddot[1], c.dt * ddot[2]];
    let mut j = DMatrix::zeros(3, 4);
    for (row, d, scale) in [(0, &dth, -th.sin()), (1, &dth, th.cos()), (2, &ddot, 1.0)] {
        j[(row, 0)] = scale * d[0] * dtheta[0];
        j[(row, 1)] = scale * d[0] * dtheta[1];
        j[(row, 2)] = scale * d[1];
        j[(row, 3)] = scale * d[2];
    }
    (DVector::from_vec(vec![th.cos(), th.sin(), new_dot]), j)
}

impl StepTask for Pendulum {
    fn state_dim(&self) -> usize {
        3
    }

    /// `(cos θ, sin θ)` at 0 and 1.
    fn angles(&self) -> &[usize] {
        &[0]
    }

    fn action_bounds(&self) -> &ActionBounds {
        &self.bounds
    }

    fn steps(&self) -> usize {
        self.config.steps
    }

    fn step_reward(&self) -> &dyn Reward {
        &self.reward
    }

    fn reset(&mut self, seed: u64) -> Result<DVector<f64>> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let theta = rng.random_range(-PI..PI);
        let theta_dot = rng.random_range(-1.0..1.0);
        self.reset_to(theta, theta_dot)
    }

    /// One step; the torque is clipped to `±max_torque` first, as Gymnasium does.
    fn step(&mut self, action: &DVector<f64>) -> Result<Step> {
        if !self.started || self.step >= self.config.steps {
            return Err(Error::state(
                "pendulum",
                "step before reset or after the last step",
            ));
        }
        check_dim("pendulum torque", 1, action.len())?;
        check_finite("pendulum torque", action.iter())?;
        let u = action[0].clamp(-self.config.max_torque, self.config.max_torque);
        let norm = angle_normalize(self.theta);
        self.cost += norm * norm + 0.1 * self.theta_dot * self.theta_dot + 0.001 * u * u;
        if norm.abs() < UPRIGHT_ANGLE {
            self.upright += 1;
        }
        let (theta, theta_dot, _) = self.config.step(self.theta, self.theta_dot, u);
        (self.theta, self.theta_dot) = (theta, theta_dot);
        self.step += 1;
        Ok(Step {
            state: self.observe(),
            done: false,
        })
    }

    /// `cost` (the episode's summed cost so far, Gymnasium's scale) and `upright_seconds`
    /// (time with `|norm(θ)| < 0.2` rad before a step).
    fn outcome(&self) -> Vec<(String, f64)> {
        vec![
            ("cost".into(), self.cost),
            (
                "upright_seconds".into(),
                self.upright as f64 * self.config.dt,
            ),
        ]
    }
}

/// `−(θ² + 0.1 θ̇² + 0.001 u²)` on `[cos θ, sin θ, θ̇, u]`, `θ = atan2(sin θ, cos θ)`, with
/// its analytic gradient and Hessian.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PendulumReward;

impl PendulumReward {
    fn check(x: &DVector<f64>) -> Result<()> {
        check_dim("pendulum reward input", 4, x.len())?;
        check_finite("pendulum reward input", x.iter())
    }
}

/// `θ`, `∇θ` and `∇²θ` over `(cos θ, sin θ)` of `θ = atan2(s, c)`.
fn angle_derivatives(c: f64, s: f64) -> (f64, [f64; 2], [[f64; 2]; 2]) {
    let r2 = (c * c + s * s).max(1e-300);
    let r4 = r2 * r2;
    let g = [-s / r2, c / r2];
    let h = [
        [2.0 * c * s / r4, (s * s - c * c) / r4],
        [(s * s - c * c) / r4, -2.0 * c * s / r4],
    ];
    (s.atan2(c), g, h)
}

impl Reward for PendulumReward {
    fn dim(&self) -> usize {
        4
    }

    fn value(&self, x: &DVector<f64>) -> Result<f64> {
        Self::check(x)?;
        let theta = x[1].atan2(x[0]);
        Ok(-(theta * theta + 0.1 * x[2] * x[2] + 0.001 * x[3] * x[3]))
    }

    fn gradient(&self, x: &DVector<f64>) -> Result<DVector<f64>> {
        Self::check(x)?;
        let (theta, g, _) = angle_derivatives(x[0], x[1]);
        Ok(DVector::from_vec(vec![
            -2.0 * theta * g[0],
            -2.0 * theta * g[1],
            -0.2 * x[2],
            -0.002 * x[3],
        ]))
    }

    fn hessian(&self, x: &DVector<f64>) -> Result<DMatrix<f64>> {
        Self::check(x)?;
        let (theta, g, h) = angle_derivatives(x[0], x[1]);
        let mut m = DMatrix::zeros(4, 4);
        for i in 0..2 {
            for j in 0..2 {
                m[(i, j)] = -2.0 * (g[i] * g[j] + theta * h[i][j]);
            }
        }
        m[(2, 2)] = -0.2;
        m[(3, 3)] = -0.002;
        Ok(m)
    }
}
