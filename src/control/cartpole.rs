//! A cart-pole swing-up on Gymnasium's `CartPole-v1` equations of motion and constants
//! (gymnasium/envs/classic_control/cartpole.py; Barto, Sutton & Anderson 1983 as
//! corrected by Florian 2007): cart mass 1.0 kg, pole mass 0.1 kg, pole half-length
//! 0.5 m, gravity 9.8, Euler steps of `τ = 0.02` s,
//!
//! ```text
//! t   = (F + m_p L θ̇² sin θ) / (m_c + m_p)
//! θ̈  = (g sin θ − cos θ t) / (L (4/3 − m_p cos² θ / (m_c + m_p)))
//! ẍ  = t − m_p L θ̈ cos θ / (m_c + m_p)
//! x ← x + τ ẋ,  ẋ ← ẋ + τ ẍ,  θ ← θ + τ θ̇,  θ̇ ← θ̇ + τ θ̈
//! ```
//!
//! with `θ = 0` upright. Unlike `CartPole-v1` (a discrete ±10 N push, the pole starting
//! upright), the force is continuous, `F ∈ [−10, 10]` N, held for
//! [`CartPoleConfig::substeps`] Euler steps per control step (5: 0.1 s, PILCO's control
//! period), the pole starts hanging (`θ = π`, every state variable perturbed by
//! `U[−0.05, 0.05]` as Gymnasium's reset does), an episode lasts 4 s, and it ends when the
//! cart leaves the track, `|x| > 2.4` m (Gymnasium's threshold). The cost is PILCO's
//! saturating one (Deisenroth & Rasmussen 2011) on the distance `d` of the pole's tip from
//! its upright position, `1 − exp(−d² / (2 · 0.25²))`, with the full pole length
//! `l = 2L = 1` m: `d² = (x + l sin θ)² + (l cos θ − l)²`, charged on the state before
//! every step and on the final state (the terminal reward), so at most 41 per episode.
//! The reward folds the track's end into it (by default, [`CartPoleConfig::track_barrier`]):
//! beyond `±2.4` m a step costs 1, as the evaluation charges the steps an episode that
//! left the track does not run; inside, the cost is PILCO's but for the last few
//! centimetres (`1 − e (1 − b)`, `b = 0.12` at 2.3 m). With the pole hanging `e ≈ 0` and
//! PILCO's cost is 1 on the track and off it, so a plan that sees no swing-up is
//! indifferent to leaving the track, and early episodes used to end after 15-20 steps
//! pushed off it, with that little data. The planner's reward therefore adds
//! [`CartPoleConfig::track_penalty`]` · b` (1 by default: a step beyond the track costs 2),
//! which says what the evaluation means, that leaving forfeits the rest of the episode;
//! the episode's cost does not include it.
//! The planner's state is `[x, ẋ, cos θ, sin θ, θ̇]`.

use std::f64::consts::PI;

use nalgebra::{DMatrix, DVector};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::analytic::FnModel;
use crate::check::{all_positive, at_least, non_negative};
use crate::error::{Error, Result, check_dim, check_finite};
use crate::task::{ActionBounds, Reward, Step, StepTask};

pub use super::cartpole_reward::CartPoleReward;

/// The constants of the swing-up; `Default` is `CartPole-v1`'s physics with the swing-up
/// settings of the module docs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CartPoleConfig {
    /// Gravity (9.8).
    pub gravity: f64,
    /// Cart mass (1.0 kg).
    pub cart_mass: f64,
    /// Pole mass (0.1 kg).
    pub pole_mass: f64,
    /// Half the pole's length (Gymnasium's `length`, 0.5 m).
    pub half_length: f64,
    /// Euler step `τ` (0.02 s).
    pub tau: f64,
    /// Force limit (Gymnasium's `force_mag`, 10 N).
    pub max_force: f64,
    /// Euler steps per control step, the force held (5: 0.1 s).
    pub substeps: usize,
    /// Control steps per episode (40: 4 s).
    pub steps: usize,
    /// Track half-width (2.4 m); the episode ends beyond it.
    pub track_limit: f64,
    /// Width `σ_c` of the saturating cost (0.25 m).
    pub cost_width: f64,
    /// Width of the track's end in the cost (0.05 m; 0, with `track_penalty` 0, for
    /// PILCO's cost alone), see [`CartPoleReward::with_track`].
    #[serde(default)]
    pub track_barrier: f64,
    /// The planner's extra cost per step beyond the track (1: such a step costs 2, so
    /// that a plan that sees no swing-up keeps the cart on the track; 0 for the
    /// evaluation's cost alone), see [`CartPoleReward::with_track_penalty`]. The episode's
    /// cost does not include it.
    #[serde(default)]
    pub track_penalty: f64,
}

impl Default for CartPoleConfig {
    fn default() -> Self {
        CartPoleConfig {
            gravity: 9.8,
            cart_mass: 1.0,
            pole_mass: 0.1,
            half_length: 0.5,
            tau: 0.02,
            max_force: 10.0,
            substeps: 5,
            steps: 40,
            track_limit: 2.4,
            cost_width: 0.25,
            track_barrier: 0.05,
            track_penalty: 1.0,
        }
    }
}

impl CartPoleConfig {
    /// Checks every constant.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a non-positive or non-finite constant, or zero
    /// steps or substeps.
    pub fn validate(&self) -> Result<()> {
        all_positive(&[
            ("cartpole.gravity", self.gravity),
            ("cartpole.cart_mass", self.cart_mass),
            ("cartpole.pole_mass", self.pole_mass),
            ("cartpole.half_length", self.half_length),
            ("cartpole.tau", self.tau),
            ("cartpole.max_force", self.max_force),
            ("cartpole.track_limit", self.track_limit),
            ("cartpole.cost_width", self.cost_width),
        ])?;
        non_negative("cartpole.track_barrier", self.track_barrier)?;
        non_negative("cartpole.track_penalty", self.track_penalty)?;
        if self.track_penalty > 0.0 && self.track_barrier == 0.0 {
            return Err(Error::invalid(
                "cartpole.track_penalty",
                "needs the track in the reward (track_barrier > 0)",
            ));
        }
        at_least("cartpole.steps", self.steps, 1)?;
        at_least("cartpole.substeps", self.substeps, 1)
    }

    /// One Euler step of `CartPole-v1` on `[x, ẋ, θ, θ̇]` with force `f`.
    fn euler(&self, s: [f64; 4], f: f64) -> [f64; 4] {
        let [x, x_dot, theta, theta_dot] = s;
        let total = self.cart_mass + self.pole_mass;
        let pml = self.pole_mass * self.half_length;
        let (sin, cos) = theta.sin_cos();
        let temp = (f + pml * theta_dot * theta_dot * sin) / total;
        let theta_acc = (self.gravity * sin - cos * temp)
            / (self.half_length * (4.0 / 3.0 - self.pole_mass * cos * cos / total));
        let x_acc = temp - pml * theta_acc * cos / total;
        [
            x + self.tau * x_dot,
            x_dot + self.tau * x_acc,
            theta + self.tau * theta_dot,
            theta_dot + self.tau * theta_acc,
        ]
    }

    /// One control step: `substeps` Euler steps with the force held.
    fn control_step(&self, mut s: [f64; 4], f: f64) -> [f64; 4] {
        for _ in 0..self.substeps {
            s = self.euler(s, f);
        }
        s
    }

    /// The control period in seconds.
    pub fn control_period(&self) -> f64 {
        self.tau * self.substeps as f64
    }
}

/// The cart-pole swing-up task (module docs).
#[derive(Debug, Clone)]
pub struct CartPoleSwingUp {
    config: CartPoleConfig,
    bounds: ActionBounds,
    /// The evaluation's step and terminal rewards, and the planner's (with the track
    /// penalty).
    reward: CartPoleReward,
    terminal: CartPoleReward,
    planned: CartPoleReward,
    planned_terminal: CartPoleReward,
    state: [f64; 4],
    step: usize,
    cost: f64,
    upright: Vec<bool>,
    started: bool,
    done: bool,
}

/// `|θ|` (normalised) below which the pole counts as upright in the outcome (0.2 rad).
const UPRIGHT: f64 = 0.2;

fn observe(s: &[f64; 4]) -> DVector<f64> {
    DVector::from_vec(vec![s[0], s[1], s[2].cos(), s[2].sin(), s[3]])
}

impl CartPoleSwingUp {
    /// A swing-up with `config`.
    ///
    /// # Errors
    /// As [`CartPoleConfig::validate`].
    pub fn new(config: CartPoleConfig) -> Result<Self> {
        config.validate()?;
        let f = config.max_force;
        let mut reward = CartPoleReward::new(2.0 * config.half_length, config.cost_width)?;
        if config.track_barrier > 0.0 {
            reward = reward.with_track(config.track_limit, config.track_barrier)?;
        }
        let planned = reward.with_track_penalty(config.track_penalty)?;
        Ok(CartPoleSwingUp {
            bounds: ActionBounds::from_pairs(&[(-f, f)])?,
            reward,
            terminal: reward.on_state(),
            planned,
            planned_terminal: planned.on_state(),
            config,
            state: [0.0; 4],
            step: 0,
            cost: 0.0,
            upright: Vec::new(),
            started: false,
            done: false,
        })
    }

    /// The constants.
    pub fn config(&self) -> &CartPoleConfig {
        &self.config
    }

    /// The planner's step reward on `[x; u]` and terminal reward on `x` (PILCO's cost with
    /// the track's penalty folded in): what a learner of this task run elsewhere (a
    /// Gymnasium environment of it, from Python) plans on.
    pub fn planning_rewards(&self) -> (CartPoleReward, CartPoleReward) {
        (self.planned, self.planned_terminal)
    }

    /// `[x, ẋ, θ, θ̇]`.
    pub fn physical_state(&self) -> [f64; 4] {
        self.state
    }

    /// Starts an episode at `[x, ẋ, θ, θ̇]`.
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite state.
    pub fn reset_to(&mut self, state: [f64; 4]) -> Result<DVector<f64>> {
        check_finite("cart-pole state", state.iter())?;
        self.state = state;
        (self.step, self.cost, self.started, self.done) = (0, 0.0, true, false);
        self.upright.clear();
        Ok(observe(&self.state))
    }

    /// The control step as a process model on `[x, ẋ, cos θ, sin θ, θ̇, F]`
    /// (`θ = atan2(sin θ, cos θ)`), its Jacobian by central differences (step 1e-6,
    /// accurate to about 1e-9): the true-model baseline.
    pub fn true_model(&self) -> FnModel {
        let c = self.config;
        let f = move |x: &DVector<f64>| {
            let s = [x[0], x[1], x[3].atan2(x[2]), x[4]];
            observe(&c.control_step(s, x[5].clamp(-c.max_force, c.max_force)))
        };
        let jac = move |x: &DVector<f64>| {
            let mut j = DMatrix::zeros(5, 6);
            for i in 0..6 {
                let (mut p, mut m) = (x.clone(), x.clone());
                p[i] += 1e-6;
                m[i] -= 1e-6;
                j.set_column(i, &((f(&p) - f(&m)) / 2e-6));
            }
            j
        };
        FnModel::new(6, 5, f, jac).expect("dimensions 6 and 5 are valid")
    }
}

impl StepTask for CartPoleSwingUp {
    fn state_dim(&self) -> usize {
        5
    }

    /// `(cos θ, sin θ)` at 2 and 3.
    fn angles(&self) -> &[usize] {
        &[2]
    }

    fn action_bounds(&self) -> &ActionBounds {
        &self.bounds
    }

    fn steps(&self) -> usize {
        self.config.steps
    }

    fn step_reward(&self) -> &dyn Reward {
        &self.planned
    }

    fn terminal_reward(&self) -> Option<&dyn Reward> {
        Some(&self.planned_terminal)
    }

    fn reset(&mut self, seed: u64) -> Result<DVector<f64>> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut noise = || rng.random_range(-0.05..0.05);
        let state = [noise(), noise(), PI + noise(), noise()];
        self.reset_to(state)
    }

    /// One control step; the force is clipped to `±max_force`. A step whose integration
    /// overflows (from a start set far outside the physical range) is an error, and the
    /// task stays where it was.
    fn step(&mut self, action: &DVector<f64>) -> Result<Step> {
        if !self.started || self.done || self.step >= self.config.steps {
            return Err(Error::state(
                "cart-pole",
                "step before reset or after the episode ended",
            ));
        }
        check_dim("cart-pole force", 1, action.len())?;
        check_finite("cart-pole force", action.iter())?;
        let f = action[0].clamp(-self.config.max_force, self.config.max_force);
        let mut input = observe(&self.state).as_slice().to_vec();
        input.push(f);
        let reward = self.reward.value(&DVector::from_vec(input))?;
        let next = self.config.control_step(self.state, f);
        // A start far outside the physical range can overflow the integration.
        check_finite("cart-pole state after the step", next.iter())?;
        self.cost -= reward;
        let theta = (self.state[2] + PI).rem_euclid(2.0 * PI) - PI;
        self.upright.push(theta.abs() < UPRIGHT);
        self.state = next;
        self.step += 1;
        self.done = self.state[0].abs() > self.config.track_limit;
        if self.done {
            // The steps not run are charged the largest cost, so leaving the track never pays.
            self.cost += (self.config.steps - self.step) as f64;
        } else if self.step == self.config.steps {
            self.cost -= self.terminal.value(&observe(&self.state))?;
        }
        Ok(Step {
            state: observe(&self.state),
            done: self.done,
        })
    }

    /// `cost` (summed over the states before each step and the final state, the steps
    /// after leaving the track at 1 each), `upright_seconds`,
    /// `held` (1 when the pole was upright, `|θ| < 0.2` rad, at every step of the last
    /// second and the cart stayed on the track) and `left_track` (1 or 0).
    fn outcome(&self) -> Vec<(String, f64)> {
        let dt = self.config.control_period();
        let last = (1.0 / dt).round() as usize;
        let held = !self.done
            && self.upright.len() >= last
            && self.upright[self.upright.len() - last..].iter().all(|&u| u);
        vec![
            ("cost".into(), self.cost),
            (
                "upright_seconds".into(),
                self.upright.iter().filter(|&&u| u).count() as f64 * dt,
            ),
            ("held".into(), f64::from(u8::from(held))),
            ("left_track".into(), f64::from(u8::from(self.done))),
        ]
    }
}
