//! The contract of a [`ProcessModel`](crate::ProcessModel)'s outputs, checked where the
//! library consumes a prediction (a user's model may break it): for an input of dimension
//! `D_x` and an output of dimension `D_y`, a finite mean of length `D_y`, a finite
//! `D_y × D_y` covariance with a non-negative diagonal, and, when it was asked for, a finite
//! `D_y × D_x` Jacobian. The checks run at every step of every rollout, so the name of what
//! broke it is formatted only on failure.

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result};
use crate::model::Prediction;

/// The shapes a prediction must have: `D_x`, `D_y` and whether the Jacobian was asked for.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Expected {
    pub input_dim: usize,
    pub output_dim: usize,
    pub with_jacobian: bool,
}

impl Expected {
    /// Checks a prediction for a Gaussian input; `what` names the model in an error.
    pub(crate) fn prediction(&self, what: impl Fn() -> String, p: &Prediction) -> Result<()> {
        self.moments(&what, &p.mean, &p.cov)?;
        self.jacobian(&what, p.jacobian.as_ref())
    }

    /// Checks a predicted mean and covariance.
    pub(crate) fn moments(
        &self,
        what: &impl Fn() -> String,
        mean: &DVector<f64>,
        c: &DMatrix<f64>,
    ) -> Result<()> {
        self.mean(what, mean)?;
        let n = self.output_dim;
        if (c.nrows(), c.ncols()) != (n, n) {
            return Err(Error::invalid(
                "prediction",
                format!(
                    "{}: a {} × {} covariance, not {n} × {n}",
                    what(),
                    c.nrows(),
                    c.ncols()
                ),
            ));
        }
        if !c.iter().all(|v| v.is_finite()) {
            return Err(Error::NonFinite {
                what: format!("{} covariance", what()),
            });
        }
        if let Some(d) = (0..n).find(|&d| c[(d, d)] < 0.0) {
            return Err(Error::invalid(
                "prediction",
                format!("{}: a negative variance {} at {d}", what(), c[(d, d)]),
            ));
        }
        Ok(())
    }

    /// Checks a predicted mean.
    pub(crate) fn mean(&self, what: &impl Fn() -> String, mean: &DVector<f64>) -> Result<()> {
        if mean.len() != self.output_dim {
            return Err(mismatch(
                format!("{} mean", what()),
                self.output_dim,
                mean.len(),
            ));
        }
        if !mean.iter().all(|v| v.is_finite()) {
            return Err(Error::NonFinite { what: what() });
        }
        Ok(())
    }

    /// Checks the Jacobian, when it was asked for.
    pub(crate) fn jacobian(
        &self,
        what: &impl Fn() -> String,
        j: Option<&DMatrix<f64>>,
    ) -> Result<()> {
        if !self.with_jacobian {
            return Ok(());
        }
        let Some(j) = j else {
            return Err(Error::invalid(
                "prediction",
                format!("{}: no Jacobian, though it was asked for", what()),
            ));
        };
        let (rows, cols) = (self.output_dim, self.input_dim);
        if (j.nrows(), j.ncols()) != (rows, cols) {
            return Err(Error::invalid(
                "prediction",
                format!(
                    "{}: a {} × {} Jacobian, not {rows} × {cols}",
                    what(),
                    j.nrows(),
                    j.ncols()
                ),
            ));
        }
        if !j.iter().all(|v| v.is_finite()) {
            return Err(Error::NonFinite {
                what: format!("{} Jacobian", what()),
            });
        }
        Ok(())
    }
}

fn mismatch(what: String, expected: usize, got: usize) -> Error {
    Error::DimensionMismatch {
        what,
        expected,
        got,
    }
}
