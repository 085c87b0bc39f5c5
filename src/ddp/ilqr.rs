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
//! indefinite). The forward pass applies
//! `u_k = clip(ū_k + α k_k + K_k (μ_k − μ̄_k))` to the models, halving `α` from 1 until the
//! criterion improves; `μ` (Levenberg-Marquardt) grows ×10 when `Q_uu` is not positive
//! definite or no step improves, and shrinks ×10 after a success. It starts from the best
//! of the request's guesses and random ones, and stops when an iteration gains less than
//! the tolerance or after `max_iterations`.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::check::{at_least, non_negative, positive};
use crate::ddp::chain::{Chain, Rollout, stage_input};
use crate::ddp::criterion::Criterion;
use crate::ddp::plan::{
    PhaseKind, PhaseReport, Plan, PlanReport, PlanRequest, Planner, StopReason,
};
use crate::error::{Error, Result};
use crate::gaussian::Gaussian;

/// Settings of [`IlqrPlanner`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IlqrConfig {
    /// Backward/forward iterations at most.
    pub max_iterations: usize,
    /// Stop when an iteration gains less than this.
    pub tolerance: f64,
    /// Starting guesses evaluated (the request's, then random ones); iLQR starts from the
    /// best.
    pub initial_guesses: usize,
    /// The first regularisation `μ`.
    pub regularization: f64,
    /// Halvings of the step `α` tried per iteration.
    pub line_search_steps: usize,
}

impl Default for IlqrConfig {
    /// 10 iterations, tolerance 1e-6, 3 starting guesses, `μ = 1e-6`, 8 halvings.
    fn default() -> Self {
        IlqrConfig {
            max_iterations: 10,
            tolerance: 1e-6,
            initial_guesses: 3,
            regularization: 1e-6,
            line_search_steps: 8,
        }
    }
}

impl IlqrConfig {
    /// Checks every setting.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first bad setting.
    pub fn validate(&self) -> Result<()> {
        at_least("ilqr.max_iterations", self.max_iterations, 1)?;
        at_least("ilqr.initial_guesses", self.initial_guesses, 1)?;
        positive("ilqr.regularization", self.regularization)?;
        non_negative("ilqr.tolerance", self.tolerance)
    }
}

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
struct Gains {
    ff: Vec<DVector<f64>>,
    fb: Vec<DMatrix<f64>>,
}

const MAX_REGULARIZATION: f64 = 1e10;

impl Planner for IlqrPlanner {
    fn name(&self) -> &'static str {
        "ilqr"
    }

    fn criterion(&self) -> Criterion {
        Criterion::Sum
    }

    fn plan(&self, chain: &Chain<'_>, request: &PlanRequest) -> Result<Plan> {
        let c = self.config;
        let mut rng = request.rng();
        let Some(guesses) = request.starting_guesses(chain, c.initial_guesses, &mut rng)? else {
            return Ok(Plan::random(chain, request, self.name()));
        };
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
            return finish(n, value, roll, report).checked();
        }
        let mut phase = PhaseReport {
            kind: PhaseKind::Ilqr,
            values: vec![value],
            converged: false,
        };
        let mut mu = c.regularization;
        while report.iterations < c.max_iterations {
            report.iterations += 1;
            let Some(gains) = backward(chain, &roll, &mut mu)? else {
                break; // Q_uu could not be made positive definite
            };
            let mut improved = None;
            let mut alpha = 1.0;
            for _ in 0..=c.line_search_steps {
                let r = forward(chain, request, &roll, &gains, alpha)?;
                report.evaluations += 1;
                let v = chain.value(Criterion::Sum, &r);
                if v.is_finite() && v > value {
                    improved = Some((v, r));
                    break;
                }
                alpha *= 0.5;
            }
            match improved {
                Some((v, r)) => {
                    let gain = v - value;
                    (value, roll) = (v, r);
                    phase.values.push(value);
                    mu = (mu * 0.1).max(c.regularization);
                    if gain < c.tolerance {
                        phase.converged = true;
                        report.stop = StopReason::Converged;
                        break;
                    }
                }
                None => {
                    mu *= 10.0;
                    if mu > MAX_REGULARIZATION {
                        phase.converged = true;
                        report.stop = StopReason::Converged;
                        break;
                    }
                }
            }
        }
        report.phases.push(phase);
        finish(n, value, roll, report).checked()
    }
}

fn finish(stage: usize, value: f64, roll: Rollout, report: PlanReport) -> Plan {
    Plan {
        stage,
        actions: roll.actions,
        value: Some(value),
        report,
    }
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

/// The backward pass; `None` when `μ` outgrew its bound without a positive definite `Q_uu`.
fn backward(chain: &Chain<'_>, roll: &Rollout, mu: &mut f64) -> Result<Option<Gains>> {
    'retry: loop {
        if *mu > MAX_REGULARIZATION {
            return Ok(None);
        }
        let steps = roll.actions.len();
        let n = roll.start;
        let last = roll.states[steps].mean();
        let (mut vx, mut vxx) = cost_terms(chain.reward(n + steps), last)?;
        let (mut ff, mut fb) = (
            vec![DVector::zeros(0); steps],
            vec![DMatrix::zeros(0, 0); steps],
        );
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
            let reg = &quu + DMatrix::identity(du, du) * *mu;
            let Some(chol) = reg.clone().cholesky() else {
                *mu *= 10.0;
                continue 'retry;
            };
            let kf = -chol.solve(&qu);
            let kb = -chol.solve(&qux);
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
        return Ok(Some(Gains { ff, fb }));
    }
}

/// The forward pass of the feedback law with step `α`, from the request's state: the
/// rollout (with Jacobians) of the actions it applies.
fn forward(
    chain: &Chain<'_>,
    request: &PlanRequest,
    nominal: &Rollout,
    gains: &Gains,
    alpha: f64,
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
        roll.stage_rewards.push(
            chain
                .stage_reward(k)
                .map(|r| r.expected(&input))
                .transpose()?,
        );
        let pred = p.model.predict(&input, true)?;
        crate::error::check_finite(&format!("prediction of process {k}"), pred.mean.iter())?;
        roll.jacobians.push(pred.jacobian.ok_or_else(|| {
            Error::state(format!("model of process {k}"), "returned no Jacobian")
        })?);
        let cov = if chain.mean_propagation() {
            nalgebra::DMatrix::zeros(pred.mean.len(), pred.mean.len())
        } else {
            pred.cov
        };
        let next = Gaussian::trusted(pred.mean, cov);
        roll.rewards
            .push(chain.reward(k + 1).map(|r| r.expected(&next)).transpose()?);
        roll.states.push(next);
        roll.actions.push(u);
    }
    Ok(roll)
}
