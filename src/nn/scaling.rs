//! Standardisation of a model's inputs and outputs, and folding a change of it into a
//! network so that the network computes the same function in the new units.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_dim, check_finite};
use crate::gaussian::Gaussian;
use crate::nn::mlp::Mlp;

/// Per-dimension affine scaling `ṽ = (v − shift) / scale`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scaling {
    /// Subtracted first.
    pub shift: Vec<f64>,
    /// Divided by next (positive).
    pub scale: Vec<f64>,
}

impl Scaling {
    pub(crate) fn identity(n: usize) -> Self {
        Scaling {
            shift: vec![0.0; n],
            scale: vec![1.0; n],
        }
    }

    /// Mean and std-dev of each row of `data` (`D × N`), std floored at `min_std`.
    pub(crate) fn of_rows(data: &DMatrix<f64>, min_std: f64) -> Self {
        let n = data.ncols() as f64;
        let (shift, scale) = data
            .row_iter()
            .map(|row| {
                let mean = row.sum() / n;
                let var = row.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
                let std = var.sqrt();
                (mean, std.max(min_std))
            })
            .unzip();
        Scaling { shift, scale }
    }

    pub(crate) fn is_identity(&self) -> bool {
        self.shift.iter().all(|&v| v == 0.0) && self.scale.iter().all(|&v| v == 1.0)
    }

    pub(crate) fn validate(&self, what: &str, n: usize) -> Result<()> {
        check_dim(&format!("{what} shift"), n, self.shift.len())?;
        check_dim(&format!("{what} scale"), n, self.scale.len())?;
        check_finite(what, self.shift.iter().chain(&self.scale))?;
        if self.scale.iter().any(|&s| s <= 0.0) {
            return Err(Error::invalid(what, "scales must be positive"));
        }
        Ok(())
    }
}

/// Makes the first layer accept the new scaling while computing the same function.
pub(crate) fn fold_input_change(net: &mut Mlp, old: &Scaling, new: &Scaling) {
    let layer = &mut net.layers_mut()[0];
    let offset = DVector::from_fn(old.shift.len(), |c, _| {
        (new.shift[c] - old.shift[c]) / old.scale[c]
    });
    layer.b += &layer.w * offset;
    for (c, mut col) in layer.w.column_iter_mut().enumerate() {
        col *= new.scale[c] / old.scale[c];
    }
    layer.refresh();
}

/// Makes the last layer emit in the new scaling; `shifted` is false for the error network,
/// whose output is a magnitude (scaled, never shifted).
pub(crate) fn fold_output_change(net: &mut Mlp, old: &Scaling, new: &Scaling, shifted: bool) {
    let last = net.layers_mut().len() - 1;
    let layer = &mut net.layers_mut()[last];
    for r in 0..layer.w.nrows() {
        let ratio = old.scale[r] / new.scale[r];
        layer.w.row_mut(r).scale_mut(ratio);
        let shift = if shifted {
            (old.shift[r] - new.shift[r]) / new.scale[r]
        } else {
            0.0
        };
        layer.b[r] = layer.b[r] * ratio + shift;
    }
    layer.refresh();
}

pub(crate) fn scale_vector(x: &DVector<f64>, s: &Scaling) -> DVector<f64> {
    DVector::from_fn(x.len(), |i, _| (x[i] - s.shift[i]) / s.scale[i])
}

/// [`scale_vector`] of a point input, with the checks [`scale_gaussian`] makes of the
/// scaled mean (finite, within [`crate::MAX_MAGNITUDE`]).
pub(crate) fn scale_point(x: &DVector<f64>, s: &Scaling) -> Result<DVector<f64>> {
    if s.shift.iter().all(|&v| v == 0.0) && s.scale.iter().all(|&v| v == 1.0) {
        return Ok(x.clone());
    }
    let scaled = scale_vector(x, s);
    crate::gaussian::check_point("Gaussian", &scaled)?;
    Ok(scaled)
}

pub(crate) fn scale_gaussian(x: &Gaussian, s: &Scaling) -> Result<Gaussian> {
    if s.shift.iter().all(|&v| v == 0.0) && s.scale.iter().all(|&v| v == 1.0) {
        return Ok(x.clone());
    }
    let n = x.dim();
    let cov = DMatrix::from_fn(n, n, |i, j| x.cov()[(i, j)] / (s.scale[i] * s.scale[j]));
    // A positive diagonal scaling of a valid covariance: no eigenvalue check needed.
    Gaussian::rescaled(scale_vector(x.mean(), s), cov)
}
