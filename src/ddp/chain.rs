//! The decomposed task as the planner sees it: a chain of process models with action bounds
//! and rewards; its forward pass (moment propagation) is in `forward.rs`, its backward pass
//! (gradients) in `backward.rs`.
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
use crate::error::{Error, Result, check_dim};
use crate::gaussian::Gaussian;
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
    pub(super) state_dims: Vec<usize>,
    pub(super) processes: Vec<Process<'a>>,
    pub(super) rewards: Vec<Option<&'a dyn Reward>>,
    pub(super) stage_rewards: Vec<Option<&'a dyn Reward>>,
    pub(super) mean_only: bool,
}

/// An action sequence `a_n … a_{N−1}` (empty vectors for stages without action).
pub type Actions = Vec<DVector<f64>>;

/// The forward pass of a chain from some stage, made by [`Chain::rollout`] (and the
/// planners): its parts are read-only, so a rollout always holds the states, Jacobians
/// and reward moments of its own actions.
#[derive(Debug, Clone)]
pub struct Rollout {
    pub(crate) start: usize,
    pub(crate) states: Vec<Gaussian>,
    pub(crate) jacobians: Vec<DMatrix<f64>>,
    pub(crate) actions: Actions,
    pub(crate) rewards: Vec<Option<RewardMoments>>,
    pub(crate) stage_rewards: Vec<Option<RewardMoments>>,
}

impl Rollout {
    /// The stage `n` the rollout starts from.
    pub fn start(&self) -> usize {
        self.start
    }

    /// `N(μ_k, Σ_k)` for `k = n … N` (the first is the given start state).
    pub fn states(&self) -> &[Gaussian] {
        &self.states
    }

    /// `∂μ_{k+1}/∂[μ_k; a_k]` for `k = n … N−1`, when requested (else empty).
    pub fn jacobians(&self) -> &[DMatrix<f64>] {
        &self.jacobians
    }

    /// The actions `a_n … a_{N−1}` of the rollout.
    pub fn actions(&self) -> &[DVector<f64>] {
        &self.actions
    }

    /// The reward moments of states `n+1 … N` (index 0 is state `n+1`); `None` without
    /// reward.
    pub fn rewards(&self) -> &[Option<RewardMoments>] {
        &self.rewards
    }

    /// The moments of the stage rewards on `[x_k; a_k]`, `k = n … N−1` (index 0 is stage
    /// `n`); `None` where a stage has none.
    pub fn stage_rewards(&self) -> &[Option<RewardMoments>] {
        &self.stage_rewards
    }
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

    /// `criterion − w Σ_k ‖μ_k − r_k‖²` of a rollout with a [`Pull`](crate::ddp::Pull);
    /// the plain criterion without one.
    ///
    /// # Errors
    /// A pull made for another stage than the rollout's.
    pub fn pulled_value(
        &self,
        criterion: Criterion,
        rollout: &Rollout,
        pull: Option<&crate::ddp::Pull<'_>>,
    ) -> crate::error::Result<f64> {
        let value = self.value(criterion, rollout);
        match pull {
            Some(pull) => Ok(value - pull.penalty(rollout)?),
            None => Ok(value),
        }
    }
}
