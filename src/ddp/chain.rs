//! The decomposed task as the planner sees it: a chain of process models with action bounds
//! and rewards, its forward pass (moment propagation) and its backward pass (gradients).
//!
//! Forward (docs/method.md §7): from `x_n ~ N(μ_n, Σ_n)`, each process gets the input
//! `N([μ_k; a_k], blockdiag(Σ_k, 0))` (actions are deterministic) and returns
//! `N(μ_{k+1}, Σ_{k+1})` with the Jacobian `F_k = ∂μ_{k+1}/∂[μ_k; a_k] = [F_{k,x} F_{k,a}]`.
//!
//! Backward, with `c_k` the criterion's term on stage `k` (see [`Criterion`]):
//!
//! ```text
//! λ_N = ∂c_N/∂μ_N,   λ_k = ∂c_k/∂μ_k + F_{k,x}ᵀ λ_{k+1},   ∂J/∂a_k = F_{k,a}ᵀ λ_{k+1}
//! ```
//!
//! This gradient ([`Chain::gradient`]) is exact for the criterion with the stage
//! covariances `Σ_k` held at their current values; [`Chain::rollout_with_covariances`]
//! evaluates exactly that function, so finite differences of it check the backward pass to
//! rounding. The paper's planner uses the same mean-path gradient. The total derivative,
//! with the covariances moving too, is [`Chain::total_gradient`] (reverse mode through the
//! models' adjoints).

use nalgebra::{DMatrix, DVector};
use rand::Rng;

use crate::ddp::criterion::Criterion;
use crate::error::{Error, Result, check_dim, check_finite};
use crate::gaussian::{CovStructure, Gaussian};
use crate::model::ProcessModel;
use crate::task::{ActionBounds, Reward, RewardMoments};

/// One process of the chain: its model and the bounds of its action.
#[derive(Clone, Copy)]
pub struct Process<'a> {
    /// `F_k`: input `[x_k; a_k]`, output `x_{k+1}`.
    pub model: &'a dyn ProcessModel,
    /// Bounds of `a_k` (dimension 0 for a stage without action).
    pub bounds: &'a ActionBounds,
}

/// A chain of `N` processes over states `x_0 … x_N`, with rewards on the states.
#[derive(Clone)]
pub struct Chain<'a> {
    state_dims: Vec<usize>,
    processes: Vec<Process<'a>>,
    rewards: Vec<Option<&'a dyn Reward>>,
    stage_rewards: Vec<Option<&'a dyn Reward>>,
    mean_only: bool,
}

/// An action sequence `a_n … a_{N−1}` (empty vectors for stages without action).
pub type Actions = Vec<DVector<f64>>;

/// The forward pass of a chain from some stage.
#[derive(Debug, Clone)]
pub struct Rollout {
    /// The stage `n` the rollout starts from.
    pub start: usize,
    /// `N(μ_k, Σ_k)` for `k = n … N` (the first is the given start state).
    pub states: Vec<Gaussian>,
    /// `∂μ_{k+1}/∂[μ_k; a_k]` for `k = n … N−1`, when requested.
    pub jacobians: Vec<DMatrix<f64>>,
    /// The actions `a_n … a_{N−1}` of the rollout.
    pub actions: Actions,
    /// The reward moments of states `n+1 … N` (index 0 is state `n+1`); `None` without reward.
    pub rewards: Vec<Option<RewardMoments>>,
    /// The moments of the stage rewards on `[x_k; a_k]`, `k = n … N−1` (index 0 is stage
    /// `n`); `None` where a stage has none.
    pub stage_rewards: Vec<Option<RewardMoments>>,
}

impl<'a> Chain<'a> {
    /// Builds a chain after checking every dimension.
    ///
    /// `state_dims` has `N + 1` entries, `processes` `N`, `rewards` `N + 1` (the reward on
    /// `x_0` is never counted by a plan but may be given).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] naming the process or reward that does not fit;
    /// [`Error::InvalidParameter`] for an empty chain.
    pub fn new(
        state_dims: &[usize],
        processes: Vec<Process<'a>>,
        rewards: Vec<Option<&'a dyn Reward>>,
    ) -> Result<Self> {
        if processes.is_empty() {
            return Err(Error::invalid(
                "processes",
                "a chain needs at least one process",
            ));
        }
        check_dim(
            "state dimensions (N + 1)",
            processes.len() + 1,
            state_dims.len(),
        )?;
        check_dim("rewards (N + 1)", processes.len() + 1, rewards.len())?;
        for (k, p) in processes.iter().enumerate() {
            let input = state_dims[k] + p.bounds.dim();
            check_dim(&format!("input of process {k}"), input, p.model.input_dim())?;
            check_dim(
                &format!("output of process {k}"),
                state_dims[k + 1],
                p.model.output_dim(),
            )?;
        }
        for (k, r) in rewards.iter().enumerate() {
            if let Some(r) = r {
                check_dim(&format!("reward on state {k}"), state_dims[k], r.dim())?;
            }
        }
        Ok(Chain {
            state_dims: state_dims.to_vec(),
            stage_rewards: vec![None; processes.len()],
            mean_only: false,
            processes,
            rewards,
        })
    }

    /// A chain of `processes` without rewards, its state sizes taken from the models:
    /// `dim x_{k+1}` is process `k`'s output and `dim x_0` process 0's input less its
    /// action's dimension. Attach rewards with [`Self::with_reward`].
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for no processes; [`Error::DimensionMismatch`] where a
    /// process's input is not the previous output plus its action, or the first input is
    /// smaller than its action.
    pub fn from_processes(processes: Vec<Process<'a>>) -> Result<Self> {
        let first = processes
            .first()
            .ok_or_else(|| Error::invalid("processes", "a chain needs at least one process"))?;
        let (input, action) = (first.model.input_dim(), first.bounds.dim());
        if input < action {
            return Err(Error::DimensionMismatch {
                what: "input of process 0 (at least its action's dimension)".into(),
                expected: action,
                got: input,
            });
        }
        let mut dims = vec![input - action];
        dims.extend(processes.iter().map(|p| p.model.output_dim()));
        let rewards = vec![None; processes.len() + 1];
        Self::new(&dims, processes, rewards)
    }

    /// Attaches `reward` to state `k` (replacing any earlier one).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for `k > N`; [`Error::DimensionMismatch`] when the
    /// reward's dimension is not state `k`'s.
    pub fn with_reward(mut self, k: usize, reward: &'a dyn Reward) -> Result<Self> {
        let n = self.processes.len();
        if k > n {
            return Err(Error::invalid(
                "reward stage",
                format!("state {k} does not exist in a chain of {n} processes"),
            ));
        }
        check_dim(
            &format!("reward on state {k}"),
            self.state_dims[k],
            reward.dim(),
        )?;
        self.rewards[k] = Some(reward);
        Ok(self)
    }

    /// Attaches a stage reward `R_k(x_k, a_k)` to process `k` (replacing any earlier one):
    /// a reward on the process's input `[x_k; a_k]`, e.g. a control cost `−u_kᵀ R u_k` or a
    /// running cost of a time-stepped task. Its value, gradient and moments enter every
    /// criterion like the rewards on the states (the actions are deterministic, so only
    /// `x_k`'s covariance spreads it).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for `k ≥ N`; [`Error::DimensionMismatch`] when the
    /// reward's dimension is not `dim x_k + dim a_k`.
    pub fn with_stage_reward(mut self, k: usize, reward: &'a dyn Reward) -> Result<Self> {
        let n = self.processes.len();
        if k >= n {
            return Err(Error::invalid(
                "stage reward",
                format!("process {k} does not exist in a chain of {n} processes"),
            ));
        }
        let input = self.state_dims[k] + self.processes[k].bounds.dim();
        check_dim(&format!("stage reward on process {k}"), input, reward.dim())?;
        self.stage_rewards[k] = Some(reward);
        Ok(self)
    }

    /// The number of processes `N`.
    pub fn len(&self) -> usize {
        self.processes.len()
    }

    /// Always `false`: a chain has at least one process.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The dimension of state `k` (`None` beyond `x_N`).
    pub fn state_dim(&self, k: usize) -> Option<usize> {
        self.state_dims.get(k).copied()
    }

    /// `[dim x_0, …, dim x_N]`.
    pub fn state_dims(&self) -> &[usize] {
        &self.state_dims
    }

    /// The processes.
    pub fn processes(&self) -> &[Process<'a>] {
        &self.processes
    }

    /// The reward on state `k`, if any (`None` beyond `x_N` too).
    pub fn reward(&self, k: usize) -> Option<&'a dyn Reward> {
        self.rewards.get(k).copied().flatten()
    }

    /// Certainty equivalence: every predicted state is taken as a point (its covariance
    /// dropped), so each model predicts for a point input — a deterministic rollout of the
    /// models' means, much cheaper through the networks than Gaussian propagation, for
    /// planners that maximise [`Criterion::Sum`] (under the other criteria the rewards then
    /// see no uncertainty).
    pub fn with_mean_propagation(mut self) -> Self {
        self.mean_only = true;
        self
    }

    /// Whether the chain propagates means only ([`Self::with_mean_propagation`]).
    pub fn mean_propagation(&self) -> bool {
        self.mean_only
    }

    /// The stage reward on `[x_k; a_k]` of process `k`, if any.
    pub fn stage_reward(&self, k: usize) -> Option<&'a dyn Reward> {
        self.stage_rewards.get(k).copied().flatten()
    }

    /// Whether every model from stage `n` on can predict (`false` for `n > N`).
    pub fn can_predict_from(&self, n: usize) -> bool {
        self.processes
            .get(n..)
            .is_some_and(|p| p.iter().all(|p| p.model.can_predict()))
    }

    /// Uniformly random actions for stages `n … N−1` (none for `n ≥ N`).
    pub fn random_actions<R: Rng + ?Sized>(&self, n: usize, rng: &mut R) -> Actions {
        self.processes
            .get(n..)
            .unwrap_or(&[])
            .iter()
            .map(|p| p.bounds.sample(rng))
            .collect()
    }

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
    /// when asked, the model's Jacobian. Under mean propagation a point input goes through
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
        if self.mean_only && frozen.is_none() && input.structure() == CovStructure::Zero {
            let p = model.predict_point(input.mean(), with_jacobian)?;
            let (next, reward) = self.next_point_state(k, p.mean)?;
            return Ok((next, reward, p.jacobian));
        }
        let mut p = model.predict(input, with_jacobian)?;
        let jacobian = p.jacobian.take();
        let (next, reward) = self.next_state(k, p, frozen)?;
        Ok((next, reward, jacobian))
    }

    /// State `k + 1` at process `k`'s predicted `mean` (checked finite), a point, and the
    /// moments of its reward.
    pub(crate) fn next_point_state(
        &self,
        k: usize,
        mean: DVector<f64>,
    ) -> Result<(Gaussian, Option<RewardMoments>)> {
        check_prediction(k, &mean)?;
        let next = Gaussian::trusted_point(mean);
        let reward = self.rewards[k + 1].map(|r| r.expected(&next)).transpose()?;
        Ok((next, reward))
    }

    /// State `k + 1` from process `k`'s prediction (checked finite; its covariance replaced
    /// by `frozen`, or dropped under mean propagation) and the moments of its reward.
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
        check_prediction(k, &p.mean)?;
        let next = Gaussian::trusted(p.mean, cov);
        let reward = self.rewards[k + 1].map(|r| r.expected(&next)).transpose()?;
        Ok((next, reward))
    }

    /// The criterion value of a rollout: the sum of the criterion's terms on states
    /// `n+1 … N` and on the stage rewards of processes `n … N−1`.
    pub fn value(&self, criterion: Criterion, rollout: &Rollout) -> f64 {
        rollout
            .rewards
            .iter()
            .chain(&rollout.stage_rewards)
            .flatten()
            .map(|m| criterion.stage_value(m))
            .sum()
    }

    /// `criterion − w Σ_k ‖μ_k − r_k‖²` of a rollout, with `pull = Some((w, r))` and `r` the
    /// reference means of states `n+1 … N`; the plain criterion without a pull.
    pub fn pulled_value(
        &self,
        criterion: Criterion,
        rollout: &Rollout,
        pull: Option<(f64, &[DVector<f64>])>,
    ) -> f64 {
        let value = self.value(criterion, rollout);
        match pull {
            Some((w, refs)) => {
                let d: f64 = rollout.states[1..]
                    .iter()
                    .zip(refs)
                    .map(|(s, r)| (s.mean() - r).norm_squared())
                    .sum();
                value - w * d
            }
            None => value,
        }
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

/// Process `k`'s predicted mean is finite (the message is formatted only on failure: this
/// runs at every step of every rollout).
pub(crate) fn check_prediction(k: usize, mean: &DVector<f64>) -> Result<()> {
    if mean.iter().all(|v| v.is_finite()) {
        return Ok(());
    }
    Err(Error::NonFinite {
        what: format!("prediction of process {k}"),
    })
}
