//! The forward passes and criterion values of many candidate plans at once
//! ([`Chain::rollouts`], [`Chain::values`]): every
//! candidate's stage input goes to the model in one
//! [`ProcessModel::predict_batch`](crate::ProcessModel::predict_batch) call per stage
//! ([`ProcessModel::predict_points`](crate::ProcessModel::predict_points) on a chain of the
//! models' means), so
//! the networks run matrix-matrix products instead of one matrix-vector product per
//! candidate. The values are those of [`Chain::rollout`] and [`Chain::value`] per
//! candidate, to rounding.

use crate::ddp::chain::{Actions, Chain, Rollout};
use crate::ddp::criterion::Criterion;
use crate::ddp::forward::stage_input;
use crate::error::{Result, check_dim};
use crate::gaussian::{CovStructure, Gaussian};

impl Chain<'_> {
    /// The value of `criterion` for each candidate action sequence `a_n … a_{N−1}` from
    /// stage `n` and state `x`, in order.
    ///
    /// # Errors
    /// As [`Chain::rollout`]: the error of the first candidate (in order) that fails.
    pub fn values(
        &self,
        criterion: Criterion,
        n: usize,
        x: &Gaussian,
        candidates: &[Actions],
    ) -> Result<Vec<f64>> {
        Ok(self
            .rollouts(n, x, candidates)?
            .iter()
            .map(|r| self.value(criterion, r))
            .collect())
    }

    /// The forward passes (without Jacobians) of every candidate action sequence from stage
    /// `n` and state `x`, in order, each stage's model called once for all of them.
    ///
    /// # Errors
    /// As [`Chain::rollout`]: the error of the first candidate (in order) that fails.
    pub fn rollouts(&self, n: usize, x: &Gaussian, candidates: &[Actions]) -> Result<Vec<Rollout>> {
        for a in candidates {
            self.check_request(n, x, a)?;
        }
        match self.batched_rollouts(n, x, candidates) {
            Ok(rollouts) => Ok(rollouts),
            // One candidate at a time, for the first failing candidate's own error.
            Err(_) => candidates
                .iter()
                .map(|a| self.propagate(n, x, a, false, None))
                .collect(),
        }
    }

    fn batched_rollouts(
        &self,
        n: usize,
        x: &Gaussian,
        candidates: &[Actions],
    ) -> Result<Vec<Rollout>> {
        let mut rollouts: Vec<Rollout> = candidates
            .iter()
            .map(|a| Rollout {
                start: n,
                states: vec![x.clone()],
                jacobians: Vec::new(),
                actions: a.clone(),
                rewards: Vec::with_capacity(self.len() - n),
                stage_rewards: Vec::with_capacity(self.len() - n),
            })
            .collect();
        for k in n..self.len() {
            let inputs: Vec<Gaussian> = rollouts
                .iter()
                .map(|r| {
                    let s = r.states.last().expect("the start state is pushed first");
                    stage_input(s.mean(), s.cov(), &r.actions[k - n])
                })
                .collect();
            for (r, input) in rollouts.iter_mut().zip(&inputs) {
                r.stage_rewards.push(self.stage_reward_moments(k, input)?);
            }
            let model = self.processes()[k].model;
            if self.mean_propagation() && inputs.iter().all(|x| x.structure() == CovStructure::Zero)
            {
                let points: Vec<_> = inputs.iter().map(|x| x.mean().clone()).collect();
                let means = model.predict_points(&points)?;
                check_dim("a batch of point predictions", points.len(), means.len())?;
                for (r, mean) in rollouts.iter_mut().zip(means) {
                    let (next, reward) = self.next_point_state(k, mean)?;
                    r.rewards.push(reward);
                    r.states.push(next);
                }
                continue;
            }
            let predictions = model.predict_batch(&inputs)?;
            check_dim("a batch of predictions", inputs.len(), predictions.len())?;
            for (r, p) in rollouts.iter_mut().zip(predictions) {
                let (next, reward) = self.next_state(k, p, None)?;
                r.rewards.push(reward);
                r.states.push(next);
            }
        }
        Ok(rollouts)
    }
}
