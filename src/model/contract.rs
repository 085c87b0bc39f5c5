//! The contract of a [`ProcessModel`](crate::ProcessModel)'s outputs, checked where the
//! library consumes a prediction (a user's model may break it): for an input of dimension
//! `D_x` and an output of dimension `D_y`, a finite mean of length `D_y`, a finite
//! `D_y × D_y` covariance with a non-negative diagonal, and, when it was asked for, a finite
//! `D_y × D_x` Jacobian. The checks run at every step of every rollout, so the error's
//! text is formatted only on failure.

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result};
use crate::model::Prediction;

/// The shapes process `process`'s prediction must have: `D_x`, `D_y` and whether the
/// Jacobian was asked for.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Expected {
    pub process: usize,
    pub input_dim: usize,
    pub output_dim: usize,
    pub with_jacobian: bool,
}

impl Expected {
    /// Checks a prediction for a Gaussian input.
    pub(crate) fn prediction(&self, p: &Prediction) -> Result<()> {
        self.moments(&p.mean, &p.cov)?;
        self.jacobian(p.jacobian.as_ref())
    }

    /// Checks a predicted mean and covariance.
    pub(crate) fn moments(&self, mean: &DVector<f64>, c: &DMatrix<f64>) -> Result<()> {
        self.mean(mean)?;
        let n = self.output_dim;
        self.shape("covariance", c, n, n)?;
        if !c.iter().all(|v| v.is_finite()) {
            return Err(Error::NonFinite {
                what: format!("{} covariance", self.what()),
            });
        }
        if let Some(d) = (0..n).find(|&d| c[(d, d)] < 0.0) {
            return Err(Error::invalid(
                "prediction",
                format!("{}: a negative variance {} at {d}", self.what(), c[(d, d)]),
            ));
        }
        Ok(())
    }

    /// Checks a predicted mean.
    pub(crate) fn mean(&self, mean: &DVector<f64>) -> Result<()> {
        if mean.len() != self.output_dim {
            return Err(Error::DimensionMismatch {
                what: format!("{} mean", self.what()),
                expected: self.output_dim,
                got: mean.len(),
            });
        }
        if !mean.iter().all(|v| v.is_finite()) {
            return Err(Error::NonFinite { what: self.what() });
        }
        Ok(())
    }

    /// Checks the Jacobian, when it was asked for.
    pub(crate) fn jacobian(&self, j: Option<&DMatrix<f64>>) -> Result<()> {
        if !self.with_jacobian {
            return Ok(());
        }
        let Some(j) = j else {
            return Err(Error::invalid(
                "prediction",
                format!("{}: no Jacobian, though it was asked for", self.what()),
            ));
        };
        self.shape("Jacobian", j, self.output_dim, self.input_dim)?;
        if !j.iter().all(|v| v.is_finite()) {
            return Err(Error::NonFinite {
                what: format!("{} Jacobian", self.what()),
            });
        }
        Ok(())
    }

    /// `m` is `rows × cols`.
    fn shape(&self, part: &str, m: &DMatrix<f64>, rows: usize, cols: usize) -> Result<()> {
        if (m.nrows(), m.ncols()) == (rows, cols) {
            return Ok(());
        }
        Err(Error::invalid(
            "prediction",
            format!(
                "{}: a {} × {} {part}, not {rows} × {cols}",
                self.what(),
                m.nrows(),
                m.ncols()
            ),
        ))
    }

    /// What the prediction is called in an error.
    fn what(&self) -> String {
        format!("the prediction of process {}", self.process)
    }
}
