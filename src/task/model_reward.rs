//! [`ModelReward`]: a learned reward, a process model with one output used as `R(x)`.

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result, check_dim};
use crate::gaussian::Gaussian;
use crate::task::reward::{Reward, RewardMoments, check_state, differenced_moments_gradient};

/// A learned reward: a [`ProcessModel`](crate::ProcessModel) with one output used as
/// `R(x)`. The value and gradient are the model's mean and Jacobian at a point; the
/// expected value and variance for a Gaussian state are the model's own prediction (its
/// propagated mean and variance, the model error included), so `ESum`, `Ucb` and `Lcb` see
/// the model's uncertainty.
pub struct ModelReward<M> {
    model: M,
}

impl<M: crate::ProcessModel + Send + Sync> ModelReward<M> {
    /// Wraps a model with one output.
    ///
    /// # Errors
    /// A model whose output dimension is not 1.
    pub fn new(model: M) -> Result<Self> {
        check_dim("reward model output", 1, model.output_dim())?;
        Ok(ModelReward { model })
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The model's adjoints of `E[y]` and of `var[y]` at `x`.
    fn moment_adjoints(
        &self,
        x: &Gaussian,
    ) -> Result<(crate::MomentAdjoint, crate::MomentAdjoint)> {
        check_dim("reward state", self.dim(), x.dim())?;
        let seed = |mean: f64, var: f64| crate::MomentAdjoint {
            mean: DVector::from_element(1, mean),
            cov: DMatrix::from_element(1, 1, var),
        };
        let of_mean = self.model.adjoint(x, &seed(1.0, 0.0))?;
        let of_var = self.model.adjoint(x, &seed(0.0, 1.0))?;
        Ok((of_mean, of_var))
    }

    fn at_point(&self, x: &DVector<f64>, jacobian: bool) -> Result<crate::Prediction> {
        check_state(self.model.input_dim(), x)?;
        self.model.predict(&Gaussian::point(x.clone())?, jacobian)
    }
}

impl<M: crate::ProcessModel + Send + Sync> Reward for ModelReward<M> {
    fn dim(&self) -> usize {
        self.model.input_dim()
    }

    fn value(&self, x: &DVector<f64>) -> Result<f64> {
        Ok(self.at_point(x, false)?.mean[0])
    }

    fn gradient(&self, x: &DVector<f64>) -> Result<DVector<f64>> {
        let j = self
            .at_point(x, true)?
            .jacobian
            .ok_or_else(|| Error::invalid("reward model", "returned no Jacobian"))?;
        Ok(j.row(0).transpose())
    }

    /// Through the model's [`adjoint`](crate::ProcessModel::adjoint) when it has one,
    /// otherwise central differences of [`Reward::expected`] (step `1e-5 · max(1, |μ_i|)`).
    fn expected_gradient(&self, x: &Gaussian) -> Result<(DVector<f64>, DVector<f64>)> {
        if !self.model.has_adjoint() {
            return differenced_moments_gradient(self, x);
        }
        let (mean, var) = self.moment_adjoints(x)?;
        Ok((mean.mean, var.mean))
    }

    /// The model's [`adjoint`](crate::ProcessModel::adjoint) of its output's mean and
    /// variance; an error for a model without one.
    fn expected_cov_gradient(&self, x: &Gaussian) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
        if !self.model.has_adjoint() {
            return Err(crate::model::no_adjoint("the reward model"));
        }
        let (mean, var) = self.moment_adjoints(x)?;
        Ok((mean.cov, var.cov))
    }

    fn expected(&self, x: &Gaussian) -> Result<RewardMoments> {
        check_dim("reward state", self.dim(), x.dim())?;
        let at_mean = self.value(x.mean())?;
        let p = self.model.predict(x, false)?;
        Ok(RewardMoments {
            at_mean,
            mean: p.mean[0],
            variance: p.cov[(0, 0)].max(0.0),
        })
    }
}
