//! The total derivative of a criterion through the propagated moments (reverse mode):
//! [`Chain::total_gradient`].
//!
//! Each state carries the sensitivity of the criterion to its mean and covariance,
//! `(λ_k, Λ_k) = (∂J/∂μ_k, ∂J/∂Σ_k)`. With `c_k` the criterion's term on state `k`, `s_k`
//! that on the stage reward of process `k` (on `z_k = N([μ_k; a_k], blockdiag(Σ_k, 0))`)
//! and `F_k*` the model's adjoint ([`ProcessModel::adjoint`](crate::ProcessModel::adjoint)):
//!
//! ```text
//! (λ_N, Λ_N) = (∂c_N/∂μ_N, ∂c_N/∂Σ_N)
//! (λ_z, Λ_z) = F_k*(λ_{k+1}, Λ_{k+1}) + (∂s_k/∂z, ∂s_k/∂Σ_z)
//! λ_k = ∂c_k/∂μ_k + [λ_z]_x,   Λ_k = ∂c_k/∂Σ_k + [Λ_z]_xx,   ∂J/∂a_k = [λ_z]_a
//! ```
//!
//! Unlike [`Chain::gradient`] (the paper's mean path, Eq. 24 with the covariances held),
//! this is the derivative of the value the planner reports, for every criterion: it matches
//! central differences of [`Chain::pulled_value`] to rounding (tests). A chain with
//! [`Chain::with_mean_propagation`] drops the predicted covariances, so nothing flows back
//! through them.

use nalgebra::{DMatrix, DVector};

use crate::adjoint::split_stage_input;
use crate::ddp::chain::{Actions, Chain, Rollout};
use crate::ddp::criterion::Criterion;
use crate::ddp::forward::stage_input;
use crate::error::Result;
use crate::gaussian::Gaussian;
use crate::model::{MomentAdjoint, no_adjoint};
use crate::task::{Reward, RewardMoments};

impl Chain<'_> {
    /// Whether every model from stage `n` on reports the sensitivities of its moments
    /// ([`ProcessModel::has_adjoint`](crate::ProcessModel::has_adjoint)), so that
    /// [`Self::total_gradient`] can run.
    pub fn has_adjoints_from(&self, n: usize) -> bool {
        self.processes()
            .get(n..)
            .is_some_and(|p| p.iter().all(|p| p.model.has_adjoint()))
    }

    /// The total derivative of `criterion − w Σ_k ‖μ_k − r_k‖²` w.r.t. every action of a
    /// rollout (with or without Jacobians), covariance paths included (module docs);
    /// with a [`Pull`](crate::ddp::Pull) toward reference means of states `n+1 … N`.
    ///
    /// ```
    /// use nalgebra::{dmatrix, dvector};
    /// use nnddp::analytic::FnModel;
    /// use nnddp::ddp::{Chain, Criterion, Process};
    /// use nnddp::task::{ActionBounds, QuadraticReward};
    /// use nnddp::Gaussian;
    ///
    /// # fn main() -> nnddp::Result<()> {
    /// // x1 = a + x0 a from x0 ~ N(0, 1): μ1 = a, Σ1 = a²; ESum = −(a − 1)² − a².
    /// let model = FnModel::new(2, 1, |z| dvector![z[1] + z[0] * z[1]], |z| dmatrix![z[1], 1.0 + z[0]])?;
    /// let bounds = ActionBounds::from_pairs(&[(-2.0, 2.0)])?;
    /// let reward = QuadraticReward::target(dvector![1.0], &dvector![1.0])?;
    /// let chain = Chain::from_processes(vec![Process { model: &model, bounds: &bounds }])?
    ///     .with_reward(1, &reward)?;
    /// let x0 = Gaussian::new(dvector![0.0], dmatrix![1.0])?;
    /// let a = 0.3;
    /// let rollout = chain.rollout(0, &x0, &[dvector![a]], false)?;
    /// let total = chain.total_gradient(Criterion::ESum, &rollout, None)?;
    /// assert!((total[0][0] - (-2.0 * (a - 1.0) - 2.0 * a)).abs() < 1e-8);
    /// // The mean path holds Σ1 and misses the −2a.
    /// let with_jacobians = chain.rollout(0, &x0, &[dvector![a]], true)?;
    /// let mean_path = chain.gradient(Criterion::ESum, &with_jacobians, None)?;
    /// assert!((mean_path[0][0] - (-2.0 * (a - 1.0))).abs() < 1e-8);
    /// # Ok(())
    /// # }
    /// ```
    ///
    /// # Errors
    /// A model without [`ProcessModel::adjoint`](crate::ProcessModel::adjoint), a rollout
    /// or references of the wrong length, and model or reward errors.
    pub fn total_gradient(
        &self,
        criterion: Criterion,
        rollout: &Rollout,
        pull: Option<&crate::ddp::Pull<'_>>,
    ) -> Result<Actions> {
        let steps = self.check_rollout(rollout, false, pull)?;
        let n = rollout.start;
        if let Some(k) = (n..n + steps).find(|&k| !self.processes()[k].model.has_adjoint()) {
            return Err(no_adjoint(&format!("the model of process {k}")));
        }
        let mut grads = vec![DVector::zeros(0); steps];
        let mut carry: Option<MomentAdjoint> = None;
        for i in (0..steps).rev() {
            let p = n + i;
            let state = &rollout.states[i + 1];
            let mut seed = carry
                .take()
                .unwrap_or_else(|| MomentAdjoint::zeros(state.dim()));
            if let Some(r) = self.reward(p + 1) {
                add_term(&mut seed, criterion, r, state, rollout.rewards[i].as_ref())?;
            }
            if let Some(pull) = pull {
                seed.mean -= (state.mean() - &pull.references()[i]) * (2.0 * pull.weight());
            }
            if self.mean_propagation() {
                seed.cov.fill(0.0);
            }
            let prev = &rollout.states[i];
            let input = stage_input(prev.mean(), prev.cov(), &rollout.actions[i]);
            let mut back = self.processes()[p].model.adjoint(&input, &seed)?;
            back.check(&format!("adjoint of process {p}"), input.dim())?;
            if let Some(r) = self.stage_reward(p) {
                let moments = rollout.stage_rewards[i].as_ref();
                add_term(&mut back, criterion, r, &input, moments)?;
            }
            let (state_adjoint, action) = split_stage_input(&back, self.state_dims()[p]);
            grads[i] = action;
            carry = Some(state_adjoint);
        }
        Ok(grads)
    }
}

/// Adds the criterion term's sensitivities on a Gaussian to `adjoint`.
fn add_term(
    adjoint: &mut MomentAdjoint,
    criterion: Criterion,
    reward: &dyn Reward,
    x: &Gaussian,
    moments: Option<&RewardMoments>,
) -> Result<()> {
    adjoint.mean += criterion.stage_gradient(reward, x, moments)?;
    let d_cov: DMatrix<f64> = criterion.stage_cov_gradient(reward, x, moments)?;
    adjoint.cov += d_cov;
    Ok(())
}
