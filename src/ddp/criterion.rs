//! Evaluation criteria over a rollout (docs/method.md §7, Eq. 24).
//!
//! Each criterion is a sum of stage terms `c_k` over the predicted states
//! `x_k ~ N(μ_k, Σ_k)`, `k = n+1 … N`:
//!
//! | criterion | `c_k` |
//! |---|---|
//! | [`Criterion::Sum`] (the paper's Sum/Grad) | `R_k(μ_k)` |
//! | [`Criterion::ESum`] | `E[R_k] ≈ R_k(μ_k) + ½ tr(H_k Σ_k)` |
//! | [`Criterion::Ucb`] | `E[R_k] + κ · std[R_k]` |
//! | [`Criterion::Lcb`] | `E[R_k] − κ · std[R_k]` |
//!
//! with the moments of [`Reward::expected`]. Each term's gradient is split into its part
//! w.r.t. `μ_k` (with `Σ_k` held) and w.r.t. `Σ_k` (with `μ_k` held): the mean-path
//! gradient uses the first, the total derivative both (see [`crate::ddp::chain`]). Where
//! `std[R_k] = 0` the bound terms are not differentiable; their gradient there is taken as
//! that of `E[R_k]`.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::check::{join, non_negative};
use crate::error::Result;
use crate::gaussian::Gaussian;
use crate::task::{Reward, RewardMoments};

/// What the planner maximises.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub enum Criterion {
    /// `Σ_k R_k(μ_k)`: the paper's criterion (and the default).
    #[default]
    Sum,
    /// `Σ_k E[R_k(x_k)]`, second-order in `Σ_k`.
    ESum,
    /// `Σ_k (E[R_k] + κ std[R_k])`: optimism under uncertainty.
    Ucb {
        /// `κ ≥ 0`.
        kappa: f64,
    },
    /// `Σ_k (E[R_k] − κ std[R_k])`: caution under uncertainty.
    Lcb {
        /// `κ ≥ 0`.
        kappa: f64,
    },
}

impl Criterion {
    /// Checks `κ`.
    ///
    /// # Errors
    /// A negative or non-finite `κ`.
    pub fn validate(&self) -> Result<()> {
        self.validate_at("criterion")
    }

    /// [`Self::validate`], naming `κ` under `path`.
    pub(crate) fn validate_at(&self, path: &str) -> Result<()> {
        match *self {
            Criterion::Ucb { kappa } | Criterion::Lcb { kappa } => {
                non_negative(&join(path, "kappa"), kappa)
            }
            _ => Ok(()),
        }
    }

    /// The signed weight of the reward's standard deviation.
    fn std_weight(&self) -> f64 {
        match *self {
            Criterion::Ucb { kappa } => kappa,
            Criterion::Lcb { kappa } => -kappa,
            _ => 0.0,
        }
    }

    /// `∂c_k/∂var[R_k] = ±κ / (2 std[R_k])` for the bounds; `None` for `ESum` and where
    /// the std is 0 (the bound's gradient is then taken as that of `E[R_k]`).
    fn variance_weight(&self, moments: Option<&RewardMoments>) -> Option<f64> {
        let std = moments.map_or(0.0, |m| m.variance.sqrt());
        let w = self.std_weight();
        (w != 0.0 && std > 1e-300).then(|| w / (2.0 * std))
    }

    /// `c_k` from the stage's reward moments.
    pub(crate) fn stage_value(&self, m: &RewardMoments) -> f64 {
        match self {
            Criterion::Sum => m.at_mean,
            Criterion::ESum => m.mean,
            _ => m.mean + self.std_weight() * m.variance.sqrt(),
        }
    }

    /// `∂c_k/∂μ_k` with `Σ_k` fixed.
    pub(crate) fn stage_gradient(
        &self,
        reward: &dyn Reward,
        x: &Gaussian,
        moments: Option<&RewardMoments>,
    ) -> Result<DVector<f64>> {
        if *self == Criterion::Sum {
            return reward.gradient(x.mean());
        }
        let (d_mean, d_var) = reward.expected_gradient(x)?;
        Ok(match self.variance_weight(moments) {
            Some(k) => d_mean + d_var * k,
            None => d_mean,
        })
    }

    /// `∂c_k/∂Σ_k` with `μ_k` fixed (zero for [`Criterion::Sum`]).
    pub(crate) fn stage_cov_gradient(
        &self,
        reward: &dyn Reward,
        x: &Gaussian,
        moments: Option<&RewardMoments>,
    ) -> Result<DMatrix<f64>> {
        if *self == Criterion::Sum {
            return Ok(DMatrix::zeros(x.dim(), x.dim()));
        }
        let (d_mean, d_var) = reward.expected_cov_gradient(x)?;
        Ok(match self.variance_weight(moments) {
            Some(k) => d_mean + d_var * k,
            None => d_mean,
        })
    }
}
