//! The JSON layout of a saved [`Lwr`] model and its validation on load (samples are
//! re-added, so the nearest-neighbour widths are recomputed, not trusted).

use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use super::{LWR_FORMAT, Lwr, LwrConfig};
use crate::error::{Error, Result, check_dim, check_format};
use crate::model::LearningModel;

/// The JSON layout: `{"format", "params", "input_dim", "output_dim", "inputs", "outputs",
/// "noise_scale"}` (`noise_scale` optional, 1 by default).
#[derive(Serialize, Deserialize)]
pub(super) struct LwrRepr {
    format: String,
    params: LwrConfig,
    input_dim: usize,
    output_dim: usize,
    inputs: Vec<Vec<f64>>,
    outputs: Vec<Vec<f64>>,
    #[serde(default = "crate::model::unit_noise_scale")]
    noise_scale: f64,
}

impl From<Lwr> for LwrRepr {
    fn from(m: Lwr) -> Self {
        let d = m.input_dim;
        LwrRepr {
            format: LWR_FORMAT.to_string(),
            params: m.params,
            input_dim: d,
            output_dim: m.output_dim,
            inputs: m
                .design
                .column_iter()
                .map(|c| c.rows(0, d).iter().copied().collect())
                .collect(),
            outputs: m
                .targets
                .column_iter()
                .map(|c| c.iter().copied().collect())
                .collect(),
            noise_scale: m.noise_scale,
        }
    }
}

impl TryFrom<LwrRepr> for Lwr {
    type Error = Error;
    fn try_from(r: LwrRepr) -> Result<Self> {
        check_format(&r.format, LWR_FORMAT)?;
        check_dim("stored output count", r.inputs.len(), r.outputs.len())?;
        let mut model = Lwr::new(r.input_dim, r.output_dim, r.params)?;
        for (x, y) in r.inputs.into_iter().zip(r.outputs) {
            model.add_sample(&DVector::from_vec(x), &DVector::from_vec(y))?;
        }
        model
            .set_noise_scale(r.noise_scale)
            .map_err(|e| Error::Serialization(e.to_string()))?;
        Ok(model)
    }
}
