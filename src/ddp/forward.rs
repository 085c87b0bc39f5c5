//! The chain's forward pass (docs/method.md §7): from `x_n ~ N(μ_n, Σ_n)`, each process
//! gets the input `N([μ_k; a_k], blockdiag(Σ_k, 0))` (actions are deterministic) and returns
//! `N(μ_{k+1}, Σ_{k+1})` with the Jacobian `F_k = ∂μ_{k+1}/∂[μ_k; a_k]`; each predicted state
//! and stage input gets its reward's moments. [`Chain::rollout_with_covariances`] holds the
//! predicted covariances at given values: the function [`Chain::gradient`] differentiates.

use nalgebra::{DMatrix, DVector};

use crate::ddp::chain::{Chain, Rollout};
use crate::error::{Result, check_dim, check_finite};
use crate::gaussian::{CovStructure, Gaussian};
use crate::model::ProcessModel;
use crate::model::contract::Expected;
use crate::task::RewardMoments;

impl Chain<'_> {
    /// The forward pass from stage `n`, state `x` and actions `a_n … a_{N−1}`.
    ///
    /// # Errors
    /// As [`Chain::check_request`], and any model or reward error.
    pub fn rollout(
        &self,
        n: usize,
        x: &Gaussian,
        actions: &[DVector<f64>],
        with_jacobians: bool,
    ) -> Result<Rollout> {
        self.check_request(n, x, actions)?;
        self.propagate(n, x, actions, with_jacobians, None)
    }

    /// The forward pass with the covariance of each predicted state `k = n+1 … N` replaced by
    /// `covs[k − n − 1]` (in its reward and as the next model's input): the function that
    /// [`Chain::gradient`] differentiates exactly.
    ///
    /// # Errors
    /// As [`Chain::rollout`], and `covs` of the wrong number or shape.
    pub fn rollout_with_covariances(
        &self,
        n: usize,
        x: &Gaussian,
        actions: &[DVector<f64>],
        covs: &[DMatrix<f64>],
    ) -> Result<Rollout> {
        self.check_request(n, x, actions)?;
        check_dim("frozen covariances", self.len() - n, covs.len())?;
        for (i, c) in covs.iter().enumerate() {
            let d = self.state_dims[n + 1 + i];
            check_dim("frozen covariance rows", d, c.nrows())?;
            check_dim("frozen covariance columns", d, c.ncols())?;
            check_finite("frozen covariance", c.iter())?;
        }
        self.propagate(n, x, actions, false, Some(covs))
    }

    pub(crate) fn propagate(
        &self,
        n: usize,
        x: &Gaussian,
        actions: &[DVector<f64>],
        with_jacobians: bool,
        frozen: Option<&[DMatrix<f64>]>,
    ) -> Result<Rollout> {
        let mut states = Vec::with_capacity(self.len() - n + 1);
        let mut jacobians = Vec::new();
        let mut rewards = Vec::with_capacity(self.len() - n);
        let mut stage_rewards = Vec::with_capacity(self.len() - n);
        states.push(x.clone());
        for (i, a) in actions.iter().enumerate() {
            let k = n + i;
            let current = states.last().expect("the start state is pushed first");
            let input = stage_input(current.mean(), current.cov(), a);
            stage_rewards.push(self.stage_reward_moments(k, &input)?);
            let (next, reward, jacobian) =
                self.step(k, &input, with_jacobians, frozen.map(|c| &c[i]))?;
            jacobians.extend(jacobian);
            rewards.push(reward);
            states.push(next);
        }
        Ok(Rollout {
            start: n,
            states,
            jacobians,
            actions: actions.to_vec(),
            rewards,
            stage_rewards,
        })
    }

    /// The moments of process `k`'s stage reward on its input, if it has one.
    pub(crate) fn stage_reward_moments(
        &self,
        k: usize,
        input: &Gaussian,
    ) -> Result<Option<RewardMoments>> {
        self.stage_rewards[k].map(|r| r.expected(input)).transpose()
    }

    /// Process `k` from `input`: the next state and its reward ([`Self::next_state`]) and,
    /// when asked, the model's Jacobian, the prediction checked against the model contract
    /// (`crate::model::contract`). Under mean propagation a point input goes through
    /// [`ProcessModel::predict_point`](crate::ProcessModel::predict_point): the covariance
    /// would be dropped, so it is not computed.
    pub(crate) fn step(
        &self,
        k: usize,
        input: &Gaussian,
        with_jacobian: bool,
        frozen: Option<&DMatrix<f64>>,
    ) -> Result<(Gaussian, Option<RewardMoments>, Option<DMatrix<f64>>)> {
        let model = &self.processes[k].model;
        let expected = Expected {
            with_jacobian,
            ..self.output_of(k)
        };
        if self.mean_only && frozen.is_none() && input.structure() == CovStructure::Zero {
            let p = model.predict_point(input.mean(), with_jacobian)?;
            expected.jacobian(p.jacobian.as_ref())?;
            let (next, reward) = self.next_point_state(k, p.mean)?;
            return Ok((next, reward, p.jacobian));
        }
        let mut p = model.predict(input, with_jacobian)?;
        expected.jacobian(p.jacobian.as_ref())?;
        let jacobian = p.jacobian.take();
        let (next, reward) = self.next_state(k, p, frozen)?;
        Ok((next, reward, jacobian))
    }

    /// The contract of process `k`'s outputs (`crate::model::contract`), its Jacobian not
    /// asked for.
    fn output_of(&self, k: usize) -> Expected {
        Expected {
            process: k,
            input_dim: self.state_dims[k] + self.processes[k].bounds.dim(),
            output_dim: self.state_dims[k + 1],
            with_jacobian: false,
        }
    }

    /// Checks process `k`'s predicted mean against the model contract.
    pub(crate) fn check_mean(&self, k: usize, mean: &DVector<f64>) -> Result<()> {
        self.output_of(k).mean(mean)
    }

    /// State `k + 1` at process `k`'s predicted `mean` (checked against the model contract),
    /// a point, and the moments of its reward.
    pub(crate) fn next_point_state(
        &self,
        k: usize,
        mean: DVector<f64>,
    ) -> Result<(Gaussian, Option<RewardMoments>)> {
        self.check_mean(k, &mean)?;
        let next = Gaussian::trusted_point(mean);
        let reward = self.rewards[k + 1].map(|r| r.expected(&next)).transpose()?;
        Ok((next, reward))
    }

    /// State `k + 1` from process `k`'s prediction (checked against the model contract; its
    /// covariance replaced by `frozen`, or dropped under mean propagation) and the moments of
    /// its reward.
    pub(crate) fn next_state(
        &self,
        k: usize,
        p: crate::model::Prediction,
        frozen: Option<&DMatrix<f64>>,
    ) -> Result<(Gaussian, Option<RewardMoments>)> {
        let cov = match frozen {
            Some(c) => c.clone(),
            None if self.mean_only => return self.next_point_state(k, p.mean),
            None => p.cov,
        };
        let expected = self.output_of(k);
        match frozen {
            // A frozen covariance was checked where it was given.
            Some(_) => expected.mean(&p.mean)?,
            None => expected.moments(&p.mean, &cov)?,
        }
        let next = Gaussian::trusted(p.mean, cov);
        let reward = self.rewards[k + 1].map(|r| r.expected(&next)).transpose()?;
        Ok((next, reward))
    }
}

/// `N([μ; a], blockdiag(Σ, 0))`.
pub(crate) fn stage_input(mean: &DVector<f64>, cov: &DMatrix<f64>, a: &DVector<f64>) -> Gaussian {
    let (dx, da) = (mean.len(), a.len());
    let mut m = DVector::zeros(dx + da);
    m.rows_mut(0, dx).copy_from(mean);
    m.rows_mut(dx, da).copy_from(a);
    if cov.iter().all(|&v| v == 0.0) {
        return Gaussian::trusted_point(m);
    }
    let mut c = DMatrix::zeros(dx + da, dx + da);
    c.view_mut((0, 0), (dx, dx)).copy_from(cov);
    Gaussian::trusted(m, c)
}
