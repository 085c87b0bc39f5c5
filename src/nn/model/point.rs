//! [`NnModel::predict_mean_point`]: the mean and the Jacobian of a prediction at a point
//! input without its covariance, for chains on the models' means
//! ([`ProcessModel::predict_point`]).
//!
//! At a point `x` (standardised `x̃`) the mean is `F(x̃)` (Eq. 1-4) plus the affine part
//! `A x̃ + c`, and the Jacobian `∂F/∂x̃ + A` (Eq. 18), both rescaled to raw units; the
//! error network `ΔF`, which only enters the covariance, is not evaluated. The hidden
//! layers are computed once for both. The arithmetic is that of
//! [`NnModel::predict_with`], so both give the same mean and Jacobian bit for bit.

use nalgebra::{DMatrix, DVector};

use crate::error::{Result, check_dim, check_finite};
use crate::model::{PointPrediction, ProcessModel};
use crate::nn::model::NnModel;
use crate::nn::propagate::Propagation;
use crate::nn::scaling::scale_point;

impl NnModel {
    /// `E[y]` at the point `x` and, when asked, `∂E[y]/∂x` (module docs).
    ///
    /// # Errors
    /// As [`ProcessModel::predict`]: a wrong dimension, a non-finite or too large
    /// input, a model that cannot predict yet, or an overflow of the network.
    pub fn predict_mean_point(
        &self,
        x: &DVector<f64>,
        with_jacobian: bool,
    ) -> Result<PointPrediction> {
        check_dim("model input", self.input_dim(), x.len())?;
        crate::gaussian::check_point("network model input", x)?;
        self.check_ready()?;
        let normalised = scale_point(x, &self.input_scaling)?;
        let (mut mean, mut jacobian) = self.mean_net.point_forward(&normalised, with_jacobian);
        let jac = jacobian.iter().flat_map(|j| j.iter());
        check_finite(
            "propagated moments (the input is too large for this network)",
            mean.iter().chain(jac),
        )?;
        if let Some(affine) = &self.affine {
            mean += &affine.a * &normalised + &affine.c;
            if let Some(j) = jacobian.as_mut() {
                *j += &affine.a;
            }
        }
        let mean = self.raw_mean(&mean);
        let jacobian = jacobian.map(|j| self.raw_jacobian(&j));
        let jac = jacobian.iter().flat_map(|j| j.iter());
        check_finite(
            "prediction (the input is too large for this model)",
            mean.iter().chain(jac),
        )?;
        Ok(PointPrediction { mean, jacobian })
    }

    /// The means at several points ([`ProcessModel::predict_points`]): the hidden layers'
    /// products for all of them at once, as [`NnModel::predict_many`] computes them (and
    /// for fewer than two points, or the correlated mode, one
    /// [`Self::predict_mean_point`] each, as it does), so the means are its own bit for
    /// bit.
    ///
    /// # Errors
    /// As [`Self::predict_mean_point`]: the error of the first point that fails.
    pub fn predict_mean_points(&self, inputs: &[DVector<f64>]) -> Result<Vec<DVector<f64>>> {
        let one_at_a_time = || {
            inputs
                .iter()
                .map(|x| Ok(self.predict_mean_point(x, false)?.mean))
                .collect()
        };
        if self.params.propagation != Propagation::Diagonal || inputs.len() < 2 {
            return one_at_a_time();
        }
        let normalised = inputs
            .iter()
            .map(|x| {
                check_dim("model input", self.input_dim(), x.len())?;
                crate::gaussian::check_point("network model input", x)?;
                scale_point(x, &self.input_scaling)
            })
            .collect::<Result<Vec<_>>>()?;
        self.check_ready()?;
        let means = DMatrix::from_fn(self.input_dim(), inputs.len(), |i, k| normalised[k][i]);
        let batch = self.mean_net.forward_unchecked(&means);
        let mut out = Vec::with_capacity(inputs.len());
        for (k, x) in normalised.iter().enumerate() {
            let mut mean = batch.column(k).into_owned();
            if let Some(affine) = &self.affine {
                mean += &affine.a * x + &affine.c;
            }
            let mean = self.raw_mean(&mean);
            if !mean.iter().all(|v| v.is_finite()) {
                // Overflow: the single prediction names the input's error exactly.
                return one_at_a_time();
            }
            out.push(mean);
        }
        Ok(out)
    }
}
