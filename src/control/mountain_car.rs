//! Gymnasium's `MountainCarContinuous-v0`, exactly
//! (gymnasium/envs/classic_control/continuous_mountain_car.py, Gymnasium 1.x): an
//! under-powered car in a valley must swing back and forth to climb to the flag.
//!
//! ```text
//! f   = clip(u, −1, 1)
//! v'  = clip(v + 0.0015 f − 0.0025 cos 3p, −0.07, 0.07)
//! p'  = clip(p + v', −1.2, 0.6),   v' = 0 if p' = −1.2 and v' < 0   (the left wall)
//! terminated = p' ≥ 0.45 and v' ≥ 0
//! reward = −0.1 u² + 100 [terminated]
//! ```
//!
//! with `(p', v')` stored in single precision after each step, as Gymnasium stores its
//! state (`np.float32`), each operation in the precision NumPy 2 gives it (a clipped
//! force is a Python float and keeps the update in single precision), and the reward on the action as given (Gymnasium squares
//! `action[0]` before its clip; the planner's actions are inside the bounds). An episode
//! starts at `p ~ U[−0.6, −0.4]`, `v = 0` and lasts at most 999 steps (the `TimeLimit`).
//!
//! The reward is [`StepTask::step_reward`] `−0.1 u²` on `[p, v, u]` plus
//! [`StepTask::arrival_reward`] `100 [p ≥ 0.45, v ≥ 0]` on the state a step arrives at
//! ([`GoalReward`]; a step function, flat wherever it is differentiable): the planner is
//! given the task's reward and nothing else. [`MountainCar::true_model`] is the step in
//! double precision as a [`ProcessModel`](crate::ProcessModel) with its exact Jacobian
//! (zero through a clip), the planner's true-model baseline.

use nalgebra::{DMatrix, DVector};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

use crate::analytic::FnModel;
use crate::check::{Interval, in_range};
use crate::error::{Error, Result, check_dim, check_finite};
use crate::gaussian::Gaussian;
use crate::task::{ActionBounds, QuadraticReward, Reward, RewardMoments, Step, StepTask};

/// The left end of the track.
pub const MIN_POSITION: f64 = -1.2;
/// The right end of the track.
pub const MAX_POSITION: f64 = 0.6;
/// The speed limit.
pub const MAX_SPEED: f64 = 0.07;
/// Where the flag stands.
pub const GOAL_POSITION: f64 = 0.45;
/// The engine's power per unit of action.
pub const POWER: f64 = 0.0015;
/// The reward for reaching the goal.
pub const GOAL_REWARD: f64 = 100.0;
/// Steps per episode (the `TimeLimit`).
pub const STEPS: usize = 999;

/// One step in double precision from `(p, v)` with force `f` (already clipped), the true
/// model: `(p', v')` and the derivatives `∂(p', v')/∂(p, v, f)` as rows.
fn physics(p: f64, v: f64, f: f64) -> ([f64; 2], [[f64; 3]; 2]) {
    let free = v + f * POWER - 0.0025 * (3.0 * p).cos();
    let speed_gate = if free.abs() > MAX_SPEED { 0.0 } else { 1.0 };
    let v1 = free.clamp(-MAX_SPEED, MAX_SPEED);
    let dv = [
        speed_gate * 0.0075 * (3.0 * p).sin(),
        speed_gate,
        speed_gate * POWER,
    ];
    let free_p = p + v1;
    let p1 = free_p.clamp(MIN_POSITION, MAX_POSITION);
    let pos_gate = if p1 == free_p { 1.0 } else { 0.0 };
    let dp = [pos_gate * (1.0 + dv[0]), pos_gate * dv[1], pos_gate * dv[2]];
    if p1 == MIN_POSITION && v1 < 0.0 {
        return ([p1, 0.0], [dp, [0.0; 3]]);
    }
    ([p1, v1], [dp, dv])
}

/// The precision NumPy 2 computes a value in (NEP 50): a `float32` or `float64` scalar,
/// or a Python float, which takes the other operand's precision.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    F32,
    F64,
    Weak,
}

/// A value with the precision NumPy holds it in.
#[derive(Debug, Clone, Copy)]
struct Num(f64, Kind);

impl Num {
    /// `self ∘ other` in the precision NumPy 2 uses for the pair.
    fn op(self, other: Num, f: impl Fn(f64, f64) -> f64, f32_op: impl Fn(f32, f32) -> f32) -> Num {
        match (self.1, other.1) {
            (Kind::F64, _) | (_, Kind::F64) => Num(f(self.0, other.0), Kind::F64),
            (Kind::F32, _) | (_, Kind::F32) => {
                Num(f64::from(f32_op(self.0 as f32, other.0 as f32)), Kind::F32)
            }
            _ => Num(f(self.0, other.0), Kind::Weak),
        }
    }
    fn add(self, other: Num) -> Num {
        self.op(other, |a, b| a + b, |a, b| a + b)
    }
    fn mul(self, other: Num) -> Num {
        self.op(other, |a, b| a * b, |a, b| a * b)
    }
}

/// Gymnasium's `step` as NumPy 2 computes it: the state a `float64` array after `reset`
/// and `float32` after a step (`stored`), the force a `float64` unless clipped (then a
/// Python float), the limits Python floats. Returns `(p', v')` before they are stored.
fn numpy_step(p: f64, v: f64, u: f64, stored: bool) -> (f64, f64) {
    let state = if stored { Kind::F32 } else { Kind::F64 };
    let (p, v) = (Num(p, state), Num(v, state));
    let force = if u < -1.0 {
        Num(-1.0, Kind::Weak)
    } else if u > 1.0 {
        Num(1.0, Kind::Weak)
    } else {
        Num(u, Kind::F64)
    };
    let slope = Num(-0.0025 * Num(3.0, Kind::Weak).mul(p).0.cos(), Kind::Weak);
    let mut v = v.add(force.mul(Num(POWER, Kind::Weak)).add(slope));
    if v.0 > MAX_SPEED {
        v = Num(MAX_SPEED, Kind::Weak);
    }
    if v.0 < -MAX_SPEED {
        v = Num(-MAX_SPEED, Kind::Weak);
    }
    let mut p = p.add(v);
    if p.0 > MAX_POSITION {
        p = Num(MAX_POSITION, Kind::Weak);
    }
    if p.0 < MIN_POSITION {
        p = Num(MIN_POSITION, Kind::Weak);
    }
    if p.0 == MIN_POSITION && v.0 < 0.0 {
        v = Num(0.0, Kind::Weak);
    }
    (p.0, v.0)
}

/// Whether `(p, v)` is at the goal.
fn at_goal(p: f64, v: f64) -> bool {
    p >= GOAL_POSITION && v >= 0.0
}

/// The mountain car (module docs).
#[derive(Debug, Clone)]
pub struct MountainCar {
    bounds: ActionBounds,
    action_cost: QuadraticReward,
    goal: GoalReward,
    position: f64,
    velocity: f64,
    step: usize,
    done: bool,
    started: bool,
    reached: Option<usize>,
    episode_return: f64,
}

impl MountainCar {
    /// Gymnasium's `MountainCarContinuous-v0`.
    pub fn gymnasium() -> Self {
        let weights = DVector::from_vec(vec![0.0, 0.0, 0.1]);
        MountainCar {
            bounds: ActionBounds::from_pairs(&[(-1.0, 1.0)]).expect("valid bounds"),
            action_cost: QuadraticReward::target(DVector::zeros(3), &weights)
                .expect("valid weights"),
            goal: GoalReward,
            position: 0.0,
            velocity: 0.0,
            step: 0,
            done: false,
            started: false,
            reached: None,
            episode_return: 0.0,
        }
    }

    /// Starts an episode at `(p, v)` (Gymnasium's `reset` with a given state).
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite state; [`Error::InvalidParameter`] for one
    /// outside Gymnasium's observation space (`p ∈ [−1.2, 0.6]`, `|v| ≤ 0.07`).
    pub fn reset_to(&mut self, position: f64, velocity: f64) -> Result<DVector<f64>> {
        check_finite("mountain car state", [position, velocity].iter())?;
        in_range(
            "mountain car position",
            position,
            Interval::closed(MIN_POSITION, MAX_POSITION),
        )?;
        in_range(
            "mountain car velocity",
            velocity,
            Interval::closed(-MAX_SPEED, MAX_SPEED),
        )?;
        (self.position, self.velocity) = (position, velocity);
        (self.step, self.done, self.started) = (0, false, true);
        (self.reached, self.episode_return) = (None, 0.0);
        Ok(self.observe())
    }

    /// The internal state `(p, v)` (Gymnasium's float32 state, as `f64`).
    pub fn state(&self) -> (f64, f64) {
        (self.position, self.velocity)
    }

    fn observe(&self) -> DVector<f64> {
        DVector::from_vec(vec![self.position, self.velocity])
    }

    /// The step in double precision as a process model on `[p, v, u]` with its exact
    /// Jacobian: what the planner gets as the true-model baseline.
    pub fn true_model() -> FnModel {
        let step = |x: &DVector<f64>| physics(x[0], x[1], x[2].clamp(-1.0, 1.0));
        FnModel::new(
            3,
            2,
            move |x| DVector::from_row_slice(&step(x).0),
            move |x| {
                let (_, d) = step(x);
                let gate = if x[2].abs() <= 1.0 { 1.0 } else { 0.0 };
                DMatrix::from_row_slice(
                    2,
                    3,
                    &[
                        d[0][0],
                        d[0][1],
                        gate * d[0][2],
                        d[1][0],
                        d[1][1],
                        gate * d[1][2],
                    ],
                )
            },
        )
        .expect("dimensions 3 and 2 are valid")
    }
}

impl StepTask for MountainCar {
    fn state_dim(&self) -> usize {
        2
    }

    fn action_bounds(&self) -> &ActionBounds {
        &self.bounds
    }

    fn steps(&self) -> usize {
        STEPS
    }

    /// `−0.1 u²` on `[p, v, u]`.
    fn step_reward(&self) -> &dyn Reward {
        &self.action_cost
    }

    /// `100 [p ≥ 0.45, v ≥ 0]` on the state reached.
    fn arrival_reward(&self) -> Option<&dyn Reward> {
        Some(&self.goal)
    }

    fn reset(&mut self, seed: u64) -> Result<DVector<f64>> {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let p = rng.random_range(-0.6..-0.4);
        self.reset_to(p, 0.0)
    }

    /// One step (module docs); the episode ends at the goal.
    fn step(&mut self, action: &DVector<f64>) -> Result<Step> {
        if !self.started || self.done || self.step >= STEPS {
            return Err(Error::state(
                "mountain car",
                "step before reset or after the episode ended",
            ));
        }
        check_dim("mountain car action", 1, action.len())?;
        check_finite("mountain car action", action.iter())?;
        let u = action[0];
        // Gymnasium charges the action before its clipping: one so large that −0.1 u²
        // overflows would make the return −∞ there; here it is refused.
        check_finite("mountain car action cost", [0.1 * u * u].iter())?;
        let (p, v) = numpy_step(self.position, self.velocity, u, self.step > 0);
        let goal = at_goal(p, v);
        self.position = f64::from(p as f32);
        self.velocity = f64::from(v as f32);
        self.step += 1;
        self.done = goal;
        self.episode_return += -0.1 * u * u + if goal { GOAL_REWARD } else { 0.0 };
        if goal {
            self.reached = Some(self.step);
        }
        Ok(Step {
            state: self.observe(),
            done: goal,
        })
    }

    /// `return` (Gymnasium's episode return so far), `reached_goal` (1 or 0) and
    /// `steps_to_goal` (the episode's length when it reached the goal, else 999).
    fn outcome(&self) -> Vec<(String, f64)> {
        vec![
            ("return".into(), self.episode_return),
            (
                "reached_goal".into(),
                f64::from(u8::from(self.reached.is_some())),
            ),
            ("steps_to_goal".into(), self.reached.unwrap_or(STEPS) as f64),
        ]
    }
}

/// `100 [p ≥ 0.45, v ≥ 0]` on `[p, v]`: Gymnasium's goal reward, a step function (zero
/// gradient and Hessian wherever it is differentiable). For a Gaussian state its
/// expectation is exact, `100 P(p ≥ 0.45, v ≥ 0)` ([`goal_probability`]), smooth in the
/// state's moments: what the planner's `ESum`, `Ucb` and `Lcb` criteria see.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GoalReward;

impl Reward for GoalReward {
    fn dim(&self) -> usize {
        2
    }

    fn value(&self, x: &DVector<f64>) -> Result<f64> {
        check_dim("mountain car goal reward input", 2, x.len())?;
        check_finite("mountain car goal reward input", x.iter())?;
        Ok(if at_goal(x[0], x[1]) {
            GOAL_REWARD
        } else {
            0.0
        })
    }

    fn gradient(&self, x: &DVector<f64>) -> Result<DVector<f64>> {
        self.value(x)?;
        Ok(DVector::zeros(2))
    }

    fn hessian(&self, x: &DVector<f64>) -> Result<DMatrix<f64>> {
        self.value(x)?;
        Ok(DMatrix::zeros(2, 2))
    }

    /// `E = 100 P`, `var = 100² P (1 − P)` with `P` = [`goal_probability`].
    fn expected(&self, x: &Gaussian) -> Result<RewardMoments> {
        check_dim("mountain car goal reward input", 2, x.dim())?;
        let at_mean = self.value(x.mean())?;
        let p = goal_probability(x.mean(), x.cov());
        Ok(RewardMoments {
            at_mean,
            mean: GOAL_REWARD * p,
            variance: GOAL_REWARD * GOAL_REWARD * p * (1.0 - p),
        })
    }
}

/// The 10-point Gauss-Legendre rule on `[−1, 1]`: nodes and weights of its positive half.
const GAUSS_LEGENDRE_10: [(f64, f64); 5] = [
    (0.148_874_338_981_631_22, 0.295_524_224_714_752_87),
    (0.433_395_394_129_247_2, 0.269_266_719_309_996_35),
    (0.679_409_568_299_024_4, 0.219_086_362_515_982_04),
    (0.865_063_366_688_984_5, 0.149_451_349_150_580_6),
    (0.973_906_528_517_171_7, 0.066_671_344_308_688_14),
];

/// `∫_lo^hi f` by the 10-point Gauss-Legendre rule.
fn gauss_legendre(lo: f64, hi: f64, f: &impl Fn(f64) -> f64) -> f64 {
    let (c, h) = (0.5 * (lo + hi), 0.5 * (hi - lo));
    h * GAUSS_LEGENDRE_10
        .iter()
        .map(|&(x, w)| w * (f(c - h * x) + f(c + h * x)))
        .sum::<f64>()
}

/// Beyond this many standard deviations the normal density is below `1e-19`.
const TAIL: f64 = 9.0;

/// `P(p ≥ 0.45, v ≥ 0)` for `[p, v] ~ N(mean, cov)`: with `p = μ_p + σ_p z`,
/// `∫_{z ≥ a} φ(z) Q(−(μ_v + ρ σ_v z) / (σ_v √(1 − ρ²))) dz`, `a = (0.45 − μ_p)/σ_p`, by
/// composite Gauss-Legendre on panels that close in geometrically on the inner
/// function's step (at `z* = −μ_v/(ρ σ_v)`, width `√(1 − ρ²)/|ρ|`); the degenerate cases
/// (a zero variance, `|ρ| = 1`) in closed form.
pub fn goal_probability(mean: &DVector<f64>, cov: &DMatrix<f64>) -> f64 {
    use crate::rectified::normal_upper_tail as q;
    let (mp, mv) = (mean[0], mean[1]);
    let (sp, sv) = (cov[(0, 0)].max(0.0).sqrt(), cov[(1, 1)].max(0.0).sqrt());
    let above = |m: f64, t: f64| if m >= t { 1.0 } else { 0.0 };
    match (sp > 0.0, sv > 0.0) {
        (false, false) => return above(mp, GOAL_POSITION) * above(mv, 0.0),
        (false, true) => return above(mp, GOAL_POSITION) * q(-mv / sv),
        (true, false) => return above(mv, 0.0) * q((GOAL_POSITION - mp) / sp),
        (true, true) => {}
    }
    let rho = (cov[(0, 1)] / (sp * sv)).clamp(-1.0, 1.0);
    let a = (GOAL_POSITION - mp) / sp;
    let rest = 1.0 - rho * rho;
    if rest < 1e-14 {
        // v = μ_v + ρ σ_v z: the z with v ≥ 0 form a half-line.
        let z_star = -mv / (rho * sv);
        return if rho > 0.0 {
            q(a.max(z_star))
        } else if z_star > a {
            q(a) - q(z_star)
        } else {
            0.0
        };
    }
    let (lo, hi) = (a.max(-TAIL), TAIL);
    if lo >= hi {
        return 0.0;
    }
    let inner_scale = sv * rest.sqrt();
    let f = |z: f64| {
        let phi = (-0.5 * z * z).exp() * 0.398_942_280_401_432_7;
        phi * q(-(mv + rho * sv * z) / inner_scale)
    };
    let mut cuts = vec![lo, hi];
    cuts.extend((lo.ceil() as i64..=hi.floor() as i64).map(|k| k as f64));
    if rho != 0.0 {
        let (z_star, width) = (-mv / (rho * sv), rest.sqrt() / rho.abs());
        let mut d = width / 16.0;
        while d < hi - lo {
            cuts.extend([z_star - d, z_star + d]);
            d *= 4.0;
        }
        cuts.push(z_star);
    }
    cuts.retain(|&c| (lo..=hi).contains(&c));
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();
    cuts.windows(2)
        .map(|w| gauss_legendre(w[0], w[1], &f))
        .sum()
}
