//! What a single network does not know, as far as its data tell: the posterior spread of a
//! local mean of its samples ([`crate::density`]), beside the network's own mean.
//!
//! One network has no spread of its own (its error network `ΔF`, Eq. 23, is the size of
//! its error where there are data, the aleatoric part). The density spread is what any
//! model that interpolates the same samples could claim: `√V_d` far from them, falling as
//! `√(v_d / n)` among them. It is cheap (no extra training) and bounded by the outputs'
//! observed spread; an [`crate::Ensemble`]'s disagreement is the network-specific
//! alternative.

use nalgebra::DVector;

use crate::density::{self, DensitySpread};
use crate::error::Result;
use crate::model::ProcessModel;
use crate::model::{Epistemic, EpistemicPoint, MeanAndSpread};
use crate::nn::model::NnModel;

/// The network's mean and the density spread `σ` of its samples.
impl Epistemic for NnModel {
    fn epistemic_point(&self, x: &DVector<f64>, with_jacobian: bool) -> Result<EpistemicPoint> {
        density::epistemic_point(self, self.density_spread(), x, with_jacobian)
    }

    fn epistemic_points(&self, inputs: &[DVector<f64>]) -> Result<Vec<MeanAndSpread>> {
        density::epistemic_points(self, self.density_spread(), inputs)
    }
}

impl NnModel {
    /// The spread over the stored samples (computed once per data set).
    fn density_spread(&self) -> &DensitySpread {
        self.spread.get_or_build(|| {
            DensitySpread::from_samples(
                &self.inputs,
                &self.outputs,
                (self.input_dim(), self.output_dim()),
            )
        })
    }
}
