//! [`IlqrPlanner`]: differential dynamic programming in its iterative-LQR form (Li &
//! Todorov 2004; Tassa, Erez & Todorov 2012) over the chain's mean path, for the `Sum`
//! criterion: a second-order backward pass where the paper's planner takes gradient steps.
//!
//! With the cost `c = −R` of every reward, the model Jacobians `F_k = [F_x F_u]` of the
//! forward pass and `V' = V_{k+1}` (`V_N` the last state's cost):
//!
//! ```text
//! Q_x  = ℓ_x + F_xᵀ V'_x          Q_u  = ℓ_u + F_uᵀ V'_x
//! Q_xx = ℓ_xx + F_xᵀ V'_xx F_x    Q_uu = ℓ_uu + F_uᵀ V'_xx F_u + μ I    Q_ux = ℓ_ux + F_uᵀ V'_xx F_x
//! k = −Q_uu⁻¹ Q_u,   K = −Q_uu⁻¹ Q_ux
//! V_x  = c_x + Q_x + Kᵀ Q_uu k + Kᵀ Q_u + Q_uxᵀ k
//! V_xx = c_xx + Q_xx + Kᵀ Q_uu K + Kᵀ Q_ux + Q_uxᵀ K
//! ```
//!
//! (`ℓ` the stage reward's cost on `[x_k; u_k]`, `c` state `k`'s own cost; the model's
//! second derivatives are dropped, the Gauss-Newton form, and of each cost's Hessian only
//! its positive semi-definite part is kept, so that a non-convex cost does not make `Q_uu`
//! indefinite). The action bounds enter the backward pass as in Tassa, Mansard & Todorov
//! (2014): `k` minimises `½ kᵀ (Q_uu + μI) k + kᵀ Q_u` over `lo − ū ≤ k ≤ hi − ū` (a small
//! box QP solved by projected Newton), and the rows of `K` of the controls clamped at a
//! bound are zero (a bound holds them whatever the state does); the value update above
//! holds for any `k`, `K`. The forward pass applies
//! `u_k = clip(ū_k + α k_k + K_k (μ_k − μ̄_k))` to the models, halving `α` from 1 until the
//! criterion improves; only the first try computes the models' Jacobians as it goes, a
//! later accepted one gets them in one more pass. `μ` (Levenberg-Marquardt) follows Tassa,
//! Erez & Todorov's (2012) schedule: it grows by a factor that doubles through a run of
//! failures (`Q_uu + μI` not positive definite, or no step improves), and shrinks likewise
//! after successes. It starts from the best of the request's guesses and random ones, and
//! stops when an iteration gains less than the tolerance, when the quadratic model's
//! expected gain `−Σ (kᵀ Q_u + ½ kᵀ Q_uu k)` is below it (a constrained optimum: the line
//! search would only fail), or after `max_iterations`.

use nalgebra::{DMatrix, DVector};
use rand::rngs::Xoshiro256PlusPlus;

use crate::ddp::box_qp::BoxQp;
use crate::ddp::chain::{Actions, Chain, Rollout};
use crate::ddp::criterion::Criterion;
use crate::ddp::feedback::Feedback;
use crate::ddp::forward::stage_input;
pub use crate::ddp::ilqr_config::IlqrConfig;
use crate::ddp::plan::{
    PhaseKind, PhaseReport, Plan, PlanReport, PlanRequest, Planner, StopReason,
};
use crate::error::{Error, Result};

/// Iterative LQR on the chain's mean path (module docs); maximises [`Criterion::Sum`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct IlqrPlanner {
    config: IlqrConfig,
}

impl IlqrPlanner {
    /// A planner with a validated configuration.
    ///
    /// # Errors
    /// As [`IlqrConfig::validate`].
    pub fn new(config: IlqrConfig) -> Result<Self> {
        config.validate()?;
        Ok(IlqrPlanner { config })
    }

    /// The configuration.
    pub fn config(&self) -> &IlqrConfig {
        &self.config
    }
}

/// The feedback law of one backward pass: the feed-forward `k` and the gain `K` per stage.
/// `expected` is the cost decrease the quadratic model predicts for the full step,
/// `−Σ (kᵀ Q_u + ½ kᵀ Q_uu k)`.
struct Gains {
    ff: Vec<DVector<f64>>,
    fb: Vec<DMatrix<f64>>,
    expected: f64,
}

const MAX_REGULARIZATION: f64 = 1e10;

/// The Levenberg-Marquardt term `μ` with Tassa, Erez & Todorov's (2012) schedule: after a
/// failure `Δ ← max(Δ₀, Δ·Δ₀)`, `μ ← max(μ_min, μ·Δ)`; after a success
/// `Δ ← min(1/Δ₀, Δ/Δ₀)`, `μ ← μ·Δ` (0 below `μ_min`), with `Δ₀ = 2`: it grows fast
/// through a run of failures and falls back quickly once steps succeed.
struct Regularization {
    mu: f64,
    delta: f64,
    min: f64,
}

const DELTA0: f64 = 2.0;

impl Regularization {
    fn new(min: f64) -> Self {
        Regularization {
            mu: min,
            delta: 1.0,
            min,
        }
    }

    /// `μ = 0` at first, `min` after the first failure.
    fn unregularized(min: f64) -> Self {
        Regularization {
            mu: 0.0,
            ..Regularization::new(min)
        }
    }

    fn value(&self) -> f64 {
        self.mu
    }

    /// Raises `μ`; false once it is beyond [`MAX_REGULARIZATION`].
    fn increase(&mut self) -> bool {
        self.delta = (self.delta * DELTA0).max(DELTA0);
        self.mu = (self.mu * self.delta).max(self.min);
        self.mu <= MAX_REGULARIZATION
    }

    fn decrease(&mut self) {
        self.delta = (self.delta / DELTA0).min(1.0 / DELTA0);
        let mu = self.mu * self.delta;
        self.mu = if mu > self.min { mu } else { 0.0 };
    }
}

impl Planner for IlqrPlanner {
    fn name(&self) -> &'static str {
        "ilqr"
    }

    fn criterion(&self) -> Criterion {
        Criterion::Sum
    }

    fn initial_guesses(&self) -> usize {
        self.config.initial_guesses
    }

    fn search(
        &self,
        chain: &Chain<'_>,
        request: &PlanRequest,
        guesses: Vec<Actions>,
        _rng: &mut Xoshiro256PlusPlus,
    ) -> Result<Plan> {
        let c = self.config;
        let n = request.stage;
        let mut report = PlanReport::new(self.name(), StopReason::IterationLimit);
        let mut best: Option<(f64, Rollout)> = None;
        for g in &guesses {
            let r = chain.rollout(n, &request.state, g, true)?;
            let v = chain.value(Criterion::Sum, &r);
            report.evaluations += 1;
            report.initial_values.push(v);
            if best.as_ref().is_none_or(|b| v > b.0) {
                best = Some((v, r));
            }
        }
        let (mut value, mut roll) = best.expect("at least one guess");
        if chain.processes()[n..].iter().all(|p| p.bounds.dim() == 0) {
            report.stop = StopReason::NothingToOptimise;
            return Ok(finish(n, value, roll, report));
        }
        let mut phase = PhaseReport {
            kind: PhaseKind::Ilqr,
            values: vec![value],
            converged: false,
        };
        let mut mu = Regularization::new(c.regularization);
        while report.iterations < c.max_iterations {
            report.iterations += 1;
            let Some(gains) = backward(chain, &roll, &mut mu)? else {
                break; // Q_uu could not be made positive definite
            };
            if gains.expected < c.tolerance {
                // The quadratic model sees nothing left to gain: a (constrained) optimum.
                phase.converged = true;
                report.stop = StopReason::Converged;
                break;
            }
            match line_search(chain, request, &roll, &gains, value, c.line_search_steps)? {
                Some((v, r, tried)) => {
                    report.evaluations += tried;
                    let gain = v - value;
                    (value, roll) = (v, r);
                    phase.values.push(value);
                    mu.decrease();
                    if gain < c.tolerance {
                        phase.converged = true;
                        report.stop = StopReason::Converged;
                        break;
                    }
                }
                None => {
                    report.evaluations += c.line_search_steps + 1;
                    if !mu.increase() {
                        phase.converged = true;
                        report.stop = StopReason::Converged;
                        break;
                    }
                }
            }
        }
        report.phases.push(phase);
        let feedback = if c.feedback_law {
            feedback_at(chain, &roll, c.regularization)?
        } else {
            None
        };
        let mut plan = finish(n, value, roll, report);
        plan.feedback = feedback;
        Ok(plan)
    }
}

fn finish(stage: usize, value: f64, roll: Rollout, report: PlanReport) -> Plan {
    Plan {
        stage,
        actions: roll.actions,
        value: Some(value),
        report,
        feedback: None,
    }
}

/// The feedback law around the final rollout, from one more backward pass at it, without
/// regularization unless `Q_uu` needs it (`None` when it cannot be made positive definite).
fn feedback_at(chain: &Chain<'_>, roll: &Rollout, regularization: f64) -> Result<Option<Feedback>> {
    let mut mu = Regularization::unregularized(regularization);
    Ok(backward(chain, roll, &mut mu)?.map(|gains| Feedback {
        states: roll.states[..gains.fb.len()]
            .iter()
            .map(|s| s.mean().clone())
            .collect(),
        gains: gains.fb,
    }))
}

/// The cost's gradient and Hessian of a reward at `x` (zero without one).
fn cost_terms(
    reward: Option<&dyn crate::task::Reward>,
    x: &DVector<f64>,
) -> Result<(DVector<f64>, DMatrix<f64>)> {
    match reward {
        Some(r) => Ok((
            -r.gradient(x)?,
            crate::gaussian::nearest_psd(-r.hessian(x)?),
        )),
        None => Ok((DVector::zeros(x.len()), DMatrix::zeros(x.len(), x.len()))),
    }
}

/// The feedback gain of the box QP's solution: `−H_ff⁻¹ Q_ux,f` on the free controls, zero
/// on the clamped ones (the bound holds them whatever the state does).
fn clamped_gain(
    free: &[bool],
    factor: Option<&nalgebra::Cholesky<f64, nalgebra::Dyn>>,
    qux: &DMatrix<f64>,
) -> DMatrix<f64> {
    let mut gain = DMatrix::zeros(qux.nrows(), qux.ncols());
    let Some(factor) = factor else {
        return gain;
    };
    let rows: Vec<usize> = (0..free.len()).filter(|&i| free[i]).collect();
    let q = DMatrix::from_fn(rows.len(), qux.ncols(), |r, c| qux[(rows[r], c)]);
    let solved = -factor.solve(&q);
    for (r, &row) in rows.iter().enumerate() {
        gain.row_mut(row).copy_from(&solved.row(r));
    }
    gain
}

/// The backward pass; `None` when `μ` outgrew its bound without a positive definite `Q_uu`.
fn backward(chain: &Chain<'_>, roll: &Rollout, mu: &mut Regularization) -> Result<Option<Gains>> {
    'retry: loop {
        let steps = roll.actions.len();
        let n = roll.start;
        let last = roll.states[steps].mean();
        let (mut vx, mut vxx) = cost_terms(chain.reward(n + steps), last)?;
        let (mut ff, mut fb) = (
            vec![DVector::zeros(0); steps],
            vec![DMatrix::zeros(0, 0); steps],
        );
        let mut expected = 0.0;
        for i in (0..steps).rev() {
            let k = n + i;
            let (dx, du) = (chain.state_dims()[k], roll.actions[i].len());
            let j = &roll.jacobians[i];
            let (fx, fu) = (j.columns(0, dx), j.columns(dx, du));
            let s = &roll.states[i];
            let input = stage_input(s.mean(), s.cov(), &roll.actions[i]);
            let (lg, lh) = cost_terms(chain.stage_reward(k), input.mean())?;
            let qx = lg.rows(0, dx) + fx.transpose() * &vx;
            let qu = lg.rows(dx, du) + fu.transpose() * &vx;
            let vf = &vxx * fx;
            let qxx = lh.view((0, 0), (dx, dx)) + fx.transpose() * &vf;
            let qux = lh.view((dx, 0), (du, dx)) + fu.transpose() * &vf;
            let quu = lh.view((dx, dx), (du, du)) + fu.transpose() * (&vxx * fu);
            let reg = &quu + DMatrix::identity(du, du) * mu.value();
            let bounds = chain.processes()[k].bounds;
            let (lo, hi) = (
                bounds.lower() - &roll.actions[i],
                bounds.upper() - &roll.actions[i],
            );
            let qp = BoxQp {
                h: &reg,
                g: &qu,
                lo: &lo,
                hi: &hi,
            };
            let Some(step) = qp.solve(&DVector::zeros(du)) else {
                if !mu.increase() {
                    return Ok(None);
                }
                continue 'retry;
            };
            let kf = step.step;
            let kb = clamped_gain(&step.free, step.free_factor.as_ref(), &qux);
            expected -= kf.dot(&qu) + 0.5 * kf.dot(&(&quu * &kf));
            let (cx, cxx) = if i > 0 {
                cost_terms(chain.reward(k), s.mean())?
            } else {
                (DVector::zeros(dx), DMatrix::zeros(dx, dx))
            };
            vx = cx
                + &qx
                + kb.transpose() * (&quu * &kf)
                + kb.transpose() * &qu
                + qux.transpose() * &kf;
            let v = &qxx
                + kb.transpose() * (&quu * &kb)
                + kb.transpose() * &qux
                + qux.transpose() * &kb;
            vxx = cxx + (&v + v.transpose()) * 0.5;
            ff[i] = kf;
            fb[i] = kb;
        }
        return Ok(Some(Gains { ff, fb, expected }));
    }
}

/// The line search over `α = 1, ½, ¼, …` (`steps` halvings): the first rollout of the
/// feedback law whose value beats `value`, with its Jacobians, and the rollouts tried.
/// Only the first try computes Jacobians as it goes (it is usually accepted); a later one
/// gets them in one more pass once accepted.
fn line_search(
    chain: &Chain<'_>,
    request: &PlanRequest,
    nominal: &Rollout,
    gains: &Gains,
    value: f64,
    steps: usize,
) -> Result<Option<(f64, Rollout, usize)>> {
    let mut alpha = 1.0;
    for tried in 1..=steps + 1 {
        let r = forward(chain, request, nominal, gains, alpha, tried == 1)?;
        let v = chain.value(Criterion::Sum, &r);
        if v.is_finite() && v > value {
            let r = match tried {
                1 => r,
                _ => chain.propagate(r.start, &request.state, &r.actions, true, None)?,
            };
            return Ok(Some((v, r, tried)));
        }
        alpha *= 0.5;
    }
    Ok(None)
}

/// The forward pass of the feedback law with step `α`, from the request's state: the
/// rollout (with Jacobians when asked) of the actions it applies.
fn forward(
    chain: &Chain<'_>,
    request: &PlanRequest,
    nominal: &Rollout,
    gains: &Gains,
    alpha: f64,
    with_jacobians: bool,
) -> Result<Rollout> {
    let n = nominal.start;
    let steps = nominal.actions.len();
    let mut roll = Rollout {
        start: n,
        states: Vec::with_capacity(steps + 1),
        jacobians: Vec::with_capacity(steps),
        actions: Vec::with_capacity(steps),
        rewards: Vec::with_capacity(steps),
        stage_rewards: Vec::with_capacity(steps),
    };
    roll.states.push(request.state.clone());
    for (i, a) in nominal.actions.iter().enumerate() {
        let (k, p) = (n + i, &chain.processes()[n + i]);
        let state = &roll.states[i];
        let mut u =
            a + &gains.ff[i] * alpha + &gains.fb[i] * (state.mean() - nominal.states[i].mean());
        p.bounds.clip_fitted(&mut u);
        let input = stage_input(state.mean(), state.cov(), &u);
        roll.stage_rewards
            .push(chain.stage_reward_moments(k, &input)?);
        let (next, reward, jacobian) = chain.step(k, &input, with_jacobians, None)?;
        if with_jacobians {
            roll.jacobians.push(jacobian.ok_or_else(|| {
                Error::state(format!("model of process {k}"), "returned no Jacobian")
            })?);
        }
        roll.rewards.push(reward);
        roll.states.push(next);
        roll.actions.push(u);
    }
    Ok(roll)
}
