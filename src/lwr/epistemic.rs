//! What an LWR model does not know: the posterior spread of its local mean
//! ([`crate::density`]: the local effective number of samples under a density-estimate
//! kernel, against the targets' variance and the noise from nearest-neighbour differences).
//!
//! The prediction's own kernels (module docs of [`crate::lwr`]) would not do for the
//! count: each is 0.7 of its sample's distance to the nearest neighbour, so they shrink as
//! the data fill in and sum to about 1 to 2 wherever there are data, however many.
//!
//! The spread is the model's epistemic part for exploration
//! ([`crate::rl::Optimism`]) and the episode log; [`Lwr`]'s predicted covariance stays the
//! authors' (docs/method.md §6).

use nalgebra::DVector;

use crate::density::{self, DensitySpread};
use crate::error::Result;
use crate::lwr::Lwr;
use crate::model::{Epistemic, EpistemicPoint, MeanAndSpread};

/// The mean and the posterior spread of the local mean `σ` ([`crate::density`]).
impl Epistemic for Lwr {
    fn epistemic_point(&self, x: &DVector<f64>, with_jacobian: bool) -> Result<EpistemicPoint> {
        density::epistemic_point(self, self.density_spread(), x, with_jacobian)
    }

    fn epistemic_points(&self, inputs: &[DVector<f64>]) -> Result<Vec<MeanAndSpread>> {
        density::epistemic_points(self, self.density_spread(), inputs)
    }
}

impl Lwr {
    /// The spread over the stored samples (computed once per data set).
    fn density_spread(&self) -> &DensitySpread {
        self.spread.get_or_build(|| {
            let inputs = self.design.rows(0, self.input_dim).into_owned();
            DensitySpread::new(inputs, &self.targets)
        })
    }
}
