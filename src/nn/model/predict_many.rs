//! [`NnModel::predict_many`]: the predictions of many inputs at once, through the batch
//! kernels of the diagonal mode ([`Mlp::propagate_many`](crate::nn::Mlp)): the hidden
//! layers' products become matrix-matrix products, the affine part's exact gradients one
//! product per layer for all inputs. The same function as one [`ProcessModel::predict`]
//! per input, to rounding (the tests compare them to 1e-12).

use nalgebra::DMatrix;

use crate::error::Result;
use crate::gaussian::Gaussian;
use crate::model::{Prediction, ProcessModel};
use crate::nn::Moments;
use crate::nn::model::NnModel;
use crate::nn::model::scale_gaussian;
use crate::nn::propagate::Propagation;

impl NnModel {
    /// The predictions (without Jacobians) of every input, in order
    /// ([`ProcessModel::predict_batch`]). The correlated mode predicts one input at a time.
    ///
    /// # Errors
    /// As [`ProcessModel::predict`]: the error of the first input that fails.
    pub fn predict_many(&self, inputs: &[Gaussian]) -> Result<Vec<Prediction>> {
        if self.params.propagation != Propagation::Diagonal || inputs.len() < 2 {
            return inputs.iter().map(|x| self.predict(x, false)).collect();
        }
        for x in inputs {
            self.check_query(x)?;
        }
        let normalised: Vec<Gaussian> = inputs
            .iter()
            .map(|x| scale_gaussian(x, &self.input_scaling))
            .collect::<Result<_>>()?;
        // The affine part's cross-covariance needs the exact gradients of uncertain inputs.
        let uncertain = normalised.iter().any(|x| x.cov().iter().any(|&v| v != 0.0));
        let batch = self
            .mean_net
            .propagate_many(&normalised, self.affine.is_some() && uncertain);
        let means = DMatrix::from_fn(self.input_dim(), inputs.len(), |i, k| {
            normalised[k].mean()[i]
        });
        let errors = self.error_net.forward_batch(&means)?;
        let mut jacobians = batch.jacobians.map(|j| j.into_iter());
        let mut out = Vec::with_capacity(inputs.len());
        for (k, (x, cov)) in normalised.iter().zip(batch.covs).enumerate() {
            let mut m = Moments {
                mean: batch.mean.column(k).into_owned(),
                cov,
                jacobian: None,
            };
            let cross = jacobians.as_mut().and_then(|j| j.next());
            if let Some(affine) = &self.affine {
                affine.add_to_moments(x.mean(), x.cov(), &mut m, cross.as_ref());
            }
            match self.raw_prediction(m, &errors.column(k).into_owned()) {
                Ok(p) => out.push(p),
                // Overflow: the single prediction names the input's error exactly.
                Err(_) => return inputs.iter().map(|x| self.predict(x, false)).collect(),
            }
        }
        Ok(out)
    }
}
