//! The backward pass of a [`Chain`]: the gradient of a criterion w.r.t. every action,
//! through the model Jacobians ([`Chain::gradient`], the paper's mean path, Eq. 24 with the
//! covariances held) or by central differences of the full forward pass
//! ([`Chain::differenced_gradient`], the total derivative for any model; the models'
//! adjoints give it in one backward pass, [`Chain::total_gradient`]).
//!
//! With `c_k` the criterion's term on state `k` and `s_k` its term on the stage reward of
//! process `k` (on `[x_k; a_k]`):
//!
//! ```text
//! λ_N = ∂c_N/∂μ_N
//! λ_k = ∂c_k/∂μ_k + ∂s_k/∂μ_k + F_{k,x}ᵀ λ_{k+1}
//! ∂J/∂a_k = ∂s_k/∂a_k + F_{k,a}ᵀ λ_{k+1}
//! ```

use nalgebra::DVector;

use crate::ddp::chain::{Actions, Chain, Rollout};
use crate::ddp::criterion::Criterion;
use crate::ddp::forward::stage_input;
use crate::ddp::pull::Pull;
use crate::error::Result;
use crate::gaussian::Gaussian;

impl Chain<'_> {
    /// The total derivative of [`Chain::pulled_value`] w.r.t. every action, covariance
    /// paths included, by central differences of the full forward pass (step
    /// `step · range_i` per component, no clipping: the models are evaluated up to one step
    /// outside the bounds). Costs two forward passes per action component; returns the
    /// gradient and the number of forward passes.
    ///
    /// # Errors
    /// As [`Chain::rollout`]; a non-positive step.
    pub fn differenced_gradient(
        &self,
        criterion: Criterion,
        n: usize,
        x: &Gaussian,
        actions: &[DVector<f64>],
        pull: Option<&Pull<'_>>,
        step: f64,
    ) -> Result<(Actions, usize)> {
        crate::check::positive("difference step", step)?;
        self.check_request(n, x, actions)?;
        if let Some(pull) = pull {
            pull.check_start(n)?;
        }
        let mut a = actions.to_vec();
        let mut passes = 0;
        let mut grads = Vec::with_capacity(a.len());
        for k in 0..a.len() {
            let range = self.processes()[n + k].bounds.range();
            let mut g = DVector::zeros(a[k].len());
            for i in 0..a[k].len() {
                let h = step * range[i];
                if h == 0.0 {
                    continue;
                }
                let centre = a[k][i];
                let at = |v: f64, a: &mut Actions| -> Result<f64> {
                    a[k][i] = v;
                    let r = self.propagate(n, x, a, false, None)?;
                    self.pulled_value(criterion, &r, pull)
                };
                let plus = at(centre + h, &mut a)?;
                let minus = at(centre - h, &mut a)?;
                a[k][i] = centre;
                passes += 2;
                g[i] = (plus - minus) / (2.0 * h);
            }
            grads.push(g);
        }
        Ok((grads, passes))
    }

    /// The gradient of `criterion − w Σ_k ‖μ_k − r_k‖²` w.r.t. every action of a rollout made
    /// with Jacobians, with a [`Pull`] toward reference means of states `n+1 … N`.
    /// A stage reward on `[x_k; a_k]` adds its gradient's action part to `∂J/∂a_k` and its
    /// state part to `λ_k`.
    ///
    /// # Errors
    /// A rollout without Jacobians, and reward errors.
    pub fn gradient(
        &self,
        criterion: Criterion,
        rollout: &Rollout,
        pull: Option<&Pull<'_>>,
    ) -> Result<Actions> {
        let steps = self.check_rollout(rollout, true, pull)?;
        let n = rollout.start;
        let mut grads = vec![DVector::zeros(0); steps];
        // ∂J/∂μ_{p+1} of the terms after state p+1 (its stage reward and the dynamics).
        let mut carry: Option<DVector<f64>> = None;
        for i in (0..steps).rev() {
            let p = n + i; // the process of this step
            let state = &rollout.states[i + 1];
            let mut dk = match self.reward(p + 1) {
                Some(r) => criterion.stage_gradient(r, state, rollout.rewards[i].as_ref())?,
                None => DVector::zeros(state.dim()),
            };
            if let Some(pull) = pull {
                dk -= (state.mean() - &pull.references()[i]) * (2.0 * pull.weight());
            }
            if let Some(c) = carry.take() {
                dk += c;
            }
            let j = &rollout.jacobians[i];
            let (dx, da) = (self.state_dims()[p], self.processes()[p].bounds.dim());
            let mut ga = j.columns(dx, da).transpose() * &dk;
            let mut gx = j.columns(0, dx).transpose() * &dk;
            if let Some(r) = self.stage_reward(p) {
                let prev = &rollout.states[i];
                let input = stage_input(prev.mean(), prev.cov(), &rollout.actions[i]);
                let g = criterion.stage_gradient(r, &input, rollout.stage_rewards[i].as_ref())?;
                gx += g.rows(0, dx);
                ga += g.rows(dx, da);
            }
            grads[i] = ga;
            carry = Some(gx);
        }
        Ok(grads)
    }
}
