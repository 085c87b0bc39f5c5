//! Diagonal-mode moment propagation of a batch of inputs (Eq. 13-16 for every column at
//! once): the layers' products become matrix-matrix products, much faster per input than
//! single calls.

use nalgebra::DMatrix;

use crate::error::{Result, check_dim};
use crate::nn::mlp::{Layer, Mlp};
use crate::nn::propagate::scaled_gram;
use crate::rectified::{MomentColumns, rectified_moments_batch};

impl Mlp {
    /// Diagonal-mode propagation of a batch: column `k` of `means` with the diagonal input
    /// covariance `diag(variances[:, k])`. Returns `E[y]` as `D_y × B` and one `cov[y]` per
    /// input. Uses matrix-matrix products, so it is much faster per input than single calls.
    ///
    /// # Errors
    /// Mismatched shapes, non-finite values or negative variances.
    pub fn propagate_batch(
        &self,
        means: &DMatrix<f64>,
        variances: &DMatrix<f64>,
    ) -> Result<(DMatrix<f64>, Vec<DMatrix<f64>>)> {
        check_dim("batch input rows", self.input_dim(), means.nrows())?;
        check_dim("batch variance rows", means.nrows(), variances.nrows())?;
        check_dim("batch variance columns", means.ncols(), variances.ncols())?;
        crate::error::check_finite("batch means", means.iter())?;
        crate::error::check_finite("batch variances", variances.iter())?;
        if variances.iter().any(|&v| v < 0.0) {
            return Err(crate::Error::invalid(
                "variances",
                "input variances must be non-negative",
            ));
        }
        let (hidden, out) = self.split();
        let Some(first) = hidden.first() else {
            let mean = out.affine(means);
            let covs = variances
                .column_iter()
                .map(|v| scaled_gram(&out.w, v.as_slice()))
                .collect();
            return Ok((mean, covs));
        };
        let s1 = &first.w_sq * variances;
        let (mu, var) = diagonal_hidden(hidden, means, s1);
        let mean = out.affine(&mu);
        let covs = var
            .column_iter()
            .map(|v| scaled_gram(&out.w, v.as_slice()))
            .collect();
        Ok((mean, covs))
    }
}

/// The diagonal recursion through the hidden layers for a batch of columns: the means and
/// variances of the top hidden layer.
fn diagonal_hidden(
    hidden: &[Layer],
    m0: &DMatrix<f64>,
    s1: DMatrix<f64>,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut p = hidden[0].affine(m0);
    let mut s = s1;
    let mut moments = MomentColumns::default();
    for (i, _) in hidden.iter().enumerate() {
        rectified_moments_batch(p.as_slice(), s.as_slice(), &mut moments);
        let mu = DMatrix::from_column_slice(p.nrows(), p.ncols(), &moments.mean);
        let var = DMatrix::from_column_slice(p.nrows(), p.ncols(), &moments.var);
        match hidden.get(i + 1) {
            Some(next) => (p, s) = (next.affine(&mu), &next.w_sq * &var),
            None => return (mu, var),
        }
    }
    unreachable!("the loop returns at the top hidden layer")
}
