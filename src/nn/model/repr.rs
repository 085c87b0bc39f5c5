//! The JSON layout of a saved [`NnModel`] and its validation on load.

use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use super::{FoldNet, MODEL_FORMAT, NnModel};
use crate::error::{Error, Result, check_dim, check_finite, check_format};
use crate::nn::affine::Affine;
use crate::nn::mlp::Mlp;
use crate::nn::params::NnConfig;
use crate::nn::scaling::Scaling;
use crate::nn::train::OptimizerState;

/// The JSON layout of a saved model (documented in [`crate::nn`]).
#[derive(Serialize, Deserialize)]
pub(super) struct NnModelRepr {
    format: String,
    params: NnConfig,
    mean_net: Mlp,
    error_net: Mlp,
    mean_opt: OptimizerState,
    error_opt: OptimizerState,
    #[serde(default)]
    folds: Vec<FoldNet>,
    #[serde(default)]
    affine: Option<Affine>,
    inputs: Vec<Vec<f64>>,
    outputs: Vec<Vec<f64>>,
    input_scaling: Scaling,
    output_scaling: Scaling,
    fits: u64,
    ready: bool,
    #[serde(default = "crate::model::unit_noise_scale")]
    noise_scale: f64,
}

impl From<NnModel> for NnModelRepr {
    fn from(m: NnModel) -> Self {
        let rows =
            |v: Vec<DVector<f64>>| v.into_iter().map(|x| x.iter().copied().collect()).collect();
        NnModelRepr {
            format: MODEL_FORMAT.to_string(),
            params: m.params,
            mean_net: m.mean_net,
            error_net: m.error_net,
            mean_opt: m.mean_opt,
            error_opt: m.error_opt,
            folds: m.folds,
            affine: m.affine,
            inputs: rows(m.inputs),
            outputs: rows(m.outputs),
            input_scaling: m.input_scaling,
            output_scaling: m.output_scaling,
            fits: m.fits,
            ready: m.ready,
            noise_scale: m.noise_scale,
        }
    }
}

impl TryFrom<NnModelRepr> for NnModel {
    type Error = Error;
    fn try_from(r: NnModelRepr) -> Result<Self> {
        r.check()?;
        let (dx, dy) = (r.mean_net.input_dim(), r.mean_net.output_dim());
        let column = |v: Vec<f64>, n: usize, what: &str| -> Result<DVector<f64>> {
            check_dim(what, n, v.len())?;
            check_finite(what, v.iter())?;
            Ok(DVector::from_vec(v))
        };
        let inputs = r
            .inputs
            .into_iter()
            .map(|v| column(v, dx, "stored input"))
            .collect::<Result<_>>()?;
        let outputs = r
            .outputs
            .into_iter()
            .map(|v| column(v, dy, "stored output"))
            .collect::<Result<_>>()?;
        // A model saved without its training state gets fresh cross-fitting copies.
        let folds = if r.folds.is_empty() {
            crate::nn::crossfit::fold_copies(&r.mean_net, r.params.cross_fit_folds())
        } else {
            r.folds
        };
        Ok(NnModel {
            params: r.params,
            mean_net: r.mean_net,
            error_net: r.error_net,
            mean_opt: r.mean_opt,
            error_opt: r.error_opt,
            folds,
            affine: r.affine,
            inputs,
            outputs,
            input_scaling: r.input_scaling,
            output_scaling: r.output_scaling,
            fits: r.fits,
            ready: r.ready,
            noise_scale: r.noise_scale,
            fit_failure: None,
            spread: Default::default(),
        })
    }
}

impl NnModelRepr {
    /// Checks the saved model as a whole: its format and settings, and that its networks,
    /// optimiser states, affine part, cross-fitting copies and scalings fit each other.
    fn check(&self) -> Result<()> {
        let r = self;
        check_format(&r.format, MODEL_FORMAT)?;
        let (dx, dy) = (r.mean_net.input_dim(), r.mean_net.output_dim());
        r.params.validate()?;
        if r.params.hidden != r.mean_net.hidden_sizes() {
            return Err(Error::Serialization(format!(
                "params.hidden {:?} does not match the mean network's hidden widths {:?}",
                r.params.hidden,
                r.mean_net.hidden_sizes()
            )));
        }
        check_dim("error network input width", dx, r.error_net.input_dim())?;
        check_dim("error network output width", dy, r.error_net.output_dim())?;
        check_dim("stored output count", r.inputs.len(), r.outputs.len())?;
        r.mean_opt.validate_for(&r.mean_net, "mean_opt")?;
        r.error_opt.validate_for(&r.error_net, "error_opt")?;
        for (k, f) in r.folds.iter().enumerate() {
            f.opt.validate_for(&f.net, &format!("folds[{k}].opt"))?;
        }
        if let Some(a) = &r.affine {
            if a.a.shape() != (dy, dx) || a.c.len() != dy {
                return Err(Error::Serialization(format!(
                    "the affine part is {:?} with {} offsets for a {dx} → {dy} model",
                    a.a.shape(),
                    a.c.len()
                )));
            }
            check_finite("affine part", a.a.iter().chain(a.c.iter()))?;
        }
        if !r.folds.is_empty() {
            check_dim(
                "cross-fitting copies",
                r.params.cross_fit_folds(),
                r.folds.len(),
            )?;
        }
        for f in &r.folds {
            if f.net.hidden_sizes() != r.params.hidden
                || f.net.input_dim() != dx
                || f.net.output_dim() != dy
            {
                return Err(Error::Serialization(
                    "a cross-fitting copy does not have the mean network's shape".into(),
                ));
            }
        }
        crate::check::positive("noise_scale", r.noise_scale)
            .map_err(|e| Error::Serialization(e.to_string()))?;
        r.input_scaling.validate("input scaling", dx)?;
        r.output_scaling.validate("output scaling", dy)?;
        Ok(())
    }
}
