//! The networks' training objectives: the squared error and the paper's asymmetric loss
//! (Eq. 23), under which an under-prediction of the error costs `1/β` times more.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::check::{UNIT_OPEN, in_range};
use crate::error::Result;

/// The training objective.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Loss {
    /// Mean squared error.
    Squared,
    /// Eq. 23 with the given `β ∈ (0, 1)`: under-prediction costs `1/β` times more.
    Asymmetric {
        /// Weight of over-prediction.
        beta: f64,
    },
}

impl Loss {
    /// Loss value and `∂L/∂prediction` for predictions `f` and targets `y` (`D × N`).
    #[cfg(test)]
    pub(crate) fn value_and_grad(&self, f: &DMatrix<f64>, y: &DMatrix<f64>) -> (f64, DMatrix<f64>) {
        let mut grad = DMatrix::zeros(f.nrows(), f.ncols());
        let l = self.value_and_grad_into(f, y, &mut grad);
        (l, grad)
    }

    /// Loss value, with `∂L/∂prediction` written into `grad` (same shape as `f`).
    pub(crate) fn value_and_grad_into(
        &self,
        f: &DMatrix<f64>,
        y: &DMatrix<f64>,
        grad: &mut DMatrix<f64>,
    ) -> f64 {
        let scale = 1.0 / (f.len() as f64);
        let mut total = 0.0;
        for ((g, &fv), &yv) in grad.iter_mut().zip(f.iter()).zip(y.iter()) {
            let e = yv - fv;
            let (l, dl_de) = match *self {
                Loss::Squared => (e * e, 2.0 * e),
                Loss::Asymmetric { .. } if e >= 0.0 => (e * e, 2.0 * e),
                Loss::Asymmetric { beta } => (beta * e * e, 2.0 * beta * e),
            };
            total += l;
            *g = -dl_de * scale;
        }
        total * scale
    }

    pub(crate) fn validate(&self) -> Result<()> {
        match *self {
            Loss::Asymmetric { beta } => in_range("beta", beta, UNIT_OPEN),
            Loss::Squared => Ok(()),
        }
    }
}
