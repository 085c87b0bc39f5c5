//! [`ActionBounds`]: the box `lower ≤ a ≤ upper` of one process's action, which the tasks
//! state, the planners search and the random episodes sample.

use nalgebra::DVector;
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_dim, check_finite};

/// Box bounds `lower ≤ a ≤ upper` on one process's action.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActionBounds {
    lower: DVector<f64>,
    upper: DVector<f64>,
}

/// The largest magnitude an action bound may have (1e100).
pub const MAX_ACTION_MAGNITUDE: f64 = 1e100;

impl ActionBounds {
    /// Bounds from their lower and upper corners.
    ///
    /// # Errors
    /// Different lengths, non-finite values, `lower_i > upper_i`, or a bound beyond
    /// [`MAX_ACTION_MAGNITUDE`] (rescale such actions: the planners' steps, jumps and
    /// sampling variances are computed from the ranges and would overflow).
    pub fn new(lower: DVector<f64>, upper: DVector<f64>) -> Result<Self> {
        check_dim("upper action bound", lower.len(), upper.len())?;
        check_finite("lower action bound", lower.iter())?;
        check_finite("upper action bound", upper.iter())?;
        if let Some(v) = lower
            .iter()
            .chain(upper.iter())
            .find(|v| v.abs() > MAX_ACTION_MAGNITUDE)
        {
            return Err(Error::invalid(
                "action bounds",
                format!("{v:e} is beyond ±{MAX_ACTION_MAGNITUDE:e}; rescale the action"),
            ));
        }
        if let Some(i) = (0..lower.len()).find(|&i| lower[i] > upper[i]) {
            return Err(Error::invalid(
                "action bounds",
                format!("lower {} > upper {} at index {i}", lower[i], upper[i]),
            ));
        }
        Ok(ActionBounds { lower, upper })
    }

    /// Bounds from `(lower, upper)` pairs, one per action dimension.
    ///
    /// # Errors
    /// As [`ActionBounds::new`].
    pub fn from_pairs(pairs: &[(f64, f64)]) -> Result<Self> {
        Self::new(
            DVector::from_iterator(pairs.len(), pairs.iter().map(|p| p.0)),
            DVector::from_iterator(pairs.len(), pairs.iter().map(|p| p.1)),
        )
    }

    /// No action (a zero-dimensional stage).
    pub fn none() -> Self {
        ActionBounds {
            lower: DVector::zeros(0),
            upper: DVector::zeros(0),
        }
    }

    /// The action dimension.
    pub fn dim(&self) -> usize {
        self.lower.len()
    }

    /// The lower corner.
    pub fn lower(&self) -> &DVector<f64> {
        &self.lower
    }

    /// The upper corner.
    pub fn upper(&self) -> &DVector<f64> {
        &self.upper
    }

    /// `upper − lower`.
    pub fn range(&self) -> DVector<f64> {
        &self.upper - &self.lower
    }

    /// The centre of the box.
    pub fn centre(&self) -> DVector<f64> {
        (&self.upper + &self.lower) * 0.5
    }

    /// Clips `a` into the box in place.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] if `a` is not of the bounds' dimension.
    pub fn clip(&self, a: &mut DVector<f64>) -> Result<()> {
        check_dim("clipped action", self.dim(), a.len())?;
        self.clip_fitted(a);
        Ok(())
    }

    /// [`Self::clip`] for an action the caller knows to be of the right dimension (extra
    /// components of a longer one are left alone).
    pub(crate) fn clip_fitted(&self, a: &mut DVector<f64>) {
        for ((a, lo), hi) in a.iter_mut().zip(self.lower.iter()).zip(self.upper.iter()) {
            *a = a.clamp(*lo, *hi);
        }
    }

    /// Whether `a` has the right dimension and lies in the box.
    pub fn contains(&self, a: &DVector<f64>) -> bool {
        a.len() == self.dim()
            && (0..a.len()).all(|i| a[i] >= self.lower[i] && a[i] <= self.upper[i])
    }

    /// A uniform draw from the box.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> DVector<f64> {
        DVector::from_fn(self.dim(), |i, _| {
            let (lo, hi) = (self.lower[i], self.upper[i]);
            if hi > lo {
                rng.random_range(lo..=hi)
            } else {
                lo
            }
        })
    }
}
