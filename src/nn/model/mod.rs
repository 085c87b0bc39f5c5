//! The combined probabilistic model: mean network `F`, error network `ΔF` and their data.

use std::path::Path;

use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_dim, check_finite};
use crate::gaussian::Gaussian;
use crate::model::{MomentAdjoint, PointPrediction, Prediction, ProcessModel};
use crate::nn::affine::Affine;
use crate::nn::crossfit::{FoldNet, fold_copies};
use crate::nn::mlp::Mlp;
use crate::nn::params::{NnConfig, Normalization};
use crate::nn::propagate::{MeanGradient, Propagation};
pub use crate::nn::scaling::Scaling;
use repr::NnModelRepr;

mod epistemic;
mod fit;
mod moment_adjoint;
mod point;
mod predict_many;
mod repr;
use crate::nn::scaling::{scale_gaussian, scale_vector};
use crate::nn::train::OptimizerState;

/// A learned process model `y = F(x) + ξ`, `ξ ~ N(0, diag(s ΔF(x))²)` (Section II; `s` is
/// the noise scale, 1 unless calibrated: [`NnModel::set_noise_scale`]).
///
/// Implements [`ProcessModel`] (moment propagation of
/// [`Mlp::propagate`](crate::nn::Mlp::propagate) plus the model error
/// `Q(μ) = diag(s ΔF(μ))²`) and [`LearningModel`](crate::LearningModel) (warm-started
/// re-training on a growing data set: first `F` on squared error, then `ΔF` on
/// `|y − F(x)|` computed without dropout, cross-fitted when
/// [`NnConfig::error_folds`] ≥ 2, with the asymmetric loss of Eq. 23).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "NnModelRepr", into = "NnModelRepr")]
pub struct NnModel {
    params: NnConfig,
    mean_net: Mlp,
    error_net: Mlp,
    mean_opt: OptimizerState,
    error_opt: OptimizerState,
    /// The cross-fitting copies of `F`, one per fold (empty without cross-fitting).
    folds: Vec<FoldNet>,
    /// The affine part of `F` (normalised units), when [`NnConfig::linear_ridge`] is set.
    affine: Option<Affine>,
    inputs: Vec<DVector<f64>>,
    outputs: Vec<DVector<f64>>,
    input_scaling: Scaling,
    output_scaling: Scaling,
    fits: u64,
    ready: bool,
    /// The factor `s` on `ΔF` in the predicted covariance ([`NnModel::set_noise_scale`]).
    noise_scale: f64,
    /// Why the last fit failed (it was rolled back), until one succeeds (not saved).
    fit_failure: Option<String>,
    /// The epistemic spread over the samples ([`NnModel::epistemic_point`]; not saved).
    spread: crate::density::SpreadCache,
}

/// The `format` tag of saved models.
pub const MODEL_FORMAT: &str = "nnddp.nn-model.v1";

impl NnModel {
    /// A fresh model for `D_x → D_y` with random networks of `params.hidden` widths.
    ///
    /// # Errors
    /// Invalid parameters or zero dimensions.
    pub fn new(input_dim: usize, output_dim: usize, params: NnConfig) -> Result<Self> {
        params.validate()?;
        let mut sizes = vec![input_dim];
        sizes.extend(&params.hidden);
        sizes.push(output_dim);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(params.seed);
        let mean_net = Mlp::random(&sizes, params.mean_init, &mut rng)?;
        let error_net = Mlp::random(&sizes, params.error_init, &mut rng)?;
        let mean_net = residual_start(mean_net, &params);
        Ok(Self::assemble(params, mean_net, error_net, false))
    }

    /// A model with no samples around the given networks (fresh optimiser states, identity
    /// scalings, cross-fitting copies of `mean_net`).
    fn assemble(params: NnConfig, mean_net: Mlp, error_net: Mlp, ready: bool) -> Self {
        let (dx, dy) = (mean_net.input_dim(), mean_net.output_dim());
        NnModel {
            folds: fold_copies(&mean_net, params.cross_fit_folds()),
            affine: params.linear_ridge.map(|_| Affine::zero(dx, dy)),
            mean_net,
            error_net,
            mean_opt: OptimizerState::default(),
            error_opt: OptimizerState::default(),
            inputs: Vec::new(),
            outputs: Vec::new(),
            input_scaling: Scaling::identity(dx),
            output_scaling: Scaling::identity(dy),
            fits: 0,
            ready,
            noise_scale: 1.0,
            fit_failure: None,
            spread: Default::default(),
            params,
        }
    }

    /// A model from networks trained elsewhere (raw units, no normalisation); it predicts
    /// at once and can be trained further.
    ///
    /// # Errors
    /// The two networks' input or output widths differ, or the parameters are invalid.
    pub fn from_networks(mean_net: Mlp, error_net: Mlp, params: NnConfig) -> Result<Self> {
        params.validate()?;
        check_dim(
            "error network input width",
            mean_net.input_dim(),
            error_net.input_dim(),
        )?;
        check_dim(
            "error network output width",
            mean_net.output_dim(),
            error_net.output_dim(),
        )?;
        let params = NnConfig {
            hidden: mean_net.hidden_sizes(),
            normalization: Normalization::None,
            ..params
        };
        Ok(Self::assemble(params, mean_net, error_net, true))
    }

    /// The settings.
    pub fn params(&self) -> &NnConfig {
        &self.params
    }

    /// The mean network `F` (in normalised units when normalisation is on).
    pub fn mean_net(&self) -> &Mlp {
        &self.mean_net
    }

    /// The error network `ΔF` (in normalised units when normalisation is on).
    pub fn error_net(&self) -> &Mlp {
        &self.error_net
    }

    /// Current input and output scalings (identity without normalisation).
    pub fn scalings(&self) -> (&Scaling, &Scaling) {
        (&self.input_scaling, &self.output_scaling)
    }

    /// The factor `s` on the error network in the predicted covariance,
    /// `Q(μ) = diag(s ΔF(μ))²` (1 unless set by [`NnModel::set_noise_scale`]).
    pub fn noise_scale(&self) -> f64 {
        self.noise_scale
    }

    /// Sets the factor `s` on `ΔF` in the predicted covariance: a calibration of the error
    /// envelope against held-out observations (such as [`crate::rl::Calibration`]); the
    /// mean, the networks and their training are unchanged. Only the model-error part of
    /// the covariance is scaled, not the propagated input uncertainty.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] unless `s` is finite and positive.
    pub fn set_noise_scale(&mut self, s: f64) -> Result<()> {
        crate::check::positive("noise_scale", s)?;
        self.noise_scale = s;
        Ok(())
    }

    /// The stored samples `(x, y)`.
    pub fn samples(&self) -> impl Iterator<Item = (&DVector<f64>, &DVector<f64>)> {
        self.inputs.iter().zip(&self.outputs)
    }

    /// Predicts with an explicit propagation mode and gradient kind (overriding the params).
    ///
    /// # Errors
    /// As [`ProcessModel::predict`].
    pub fn predict_with(
        &self,
        x: &Gaussian,
        mode: Propagation,
        gradient: Option<MeanGradient>,
    ) -> Result<Prediction> {
        self.check_query(x)?;
        let sx = &self.input_scaling;
        let normalised = scale_gaussian(x, sx)?;
        let uncertain = normalised.cov().iter().any(|&v| v != 0.0);
        // The affine part's cross-covariance holds the gradient of the network's mean
        // (Stein's lemma): always the same one for a mode, whatever Jacobian was asked for,
        // so that the covariance does not depend on the request.
        let cross_kind = cross_gradient(mode);
        let net_gradient = match (&self.affine, gradient) {
            (Some(_), _) if uncertain => Some(cross_kind),
            _ => gradient,
        };
        let mut m = self.mean_net.propagate(&normalised, mode, net_gradient)?;
        if let Some(affine) = &self.affine {
            let cross = m.jacobian.take();
            m.jacobian = match gradient {
                Some(kind) if uncertain && kind != cross_kind => {
                    self.mean_net
                        .propagate(&normalised, mode, Some(kind))?
                        .jacobian
                }
                Some(_) => cross.clone(),
                None => None,
            };
            affine.add_to_moments(normalised.mean(), normalised.cov(), &mut m, cross.as_ref());
        }
        let err = self.error_net.forward(normalised.mean())?;
        self.raw_prediction(m, &err)
    }

    /// The prediction in raw units from the standardised moments `m` (the affine part
    /// included) and the error network's output `ΔF(μ̃)` (before the noise scale).
    pub(crate) fn raw_prediction(
        &self,
        m: crate::nn::Moments,
        err: &DVector<f64>,
    ) -> Result<Prediction> {
        let sy = &self.output_scaling;
        let err = err * self.noise_scale;
        let dy = self.output_dim();
        let mean = self.raw_mean(&m.mean);
        let cov = DMatrix::from_fn(dy, dy, |i, j| {
            let q = if i == j { err[i] * err[i] } else { 0.0 };
            (m.cov[(i, j)] + q) * sy.scale[i] * sy.scale[j]
        });
        let jacobian = m.jacobian.map(|j| self.raw_jacobian(&j));
        let jac = jacobian.iter().flat_map(|j| j.iter());
        check_finite(
            "prediction (the input is too large for this model)",
            mean.iter().chain(cov.iter()).chain(jac),
        )?;
        Ok(Prediction {
            mean,
            cov,
            jacobian,
        })
    }

    /// The mean `m` (standardised units) in raw units.
    pub(crate) fn raw_mean(&self, m: &DVector<f64>) -> DVector<f64> {
        let sy = &self.output_scaling;
        DVector::from_fn(m.len(), |i, _| m[i] * sy.scale[i] + sy.shift[i])
    }

    /// The Jacobian `j` (standardised units) in raw units.
    pub(crate) fn raw_jacobian(&self, j: &DMatrix<f64>) -> DMatrix<f64> {
        let (sx, sy) = (&self.input_scaling, &self.output_scaling);
        DMatrix::from_fn(j.nrows(), j.ncols(), |r, c| {
            j[(r, c)] * sy.scale[r] / sx.scale[c]
        })
    }

    /// The checks of a prediction: the input's dimension and magnitude, and a model that
    /// can predict.
    pub(crate) fn check_query(&self, x: &Gaussian) -> Result<()> {
        check_dim("model input", self.input_dim(), x.dim())?;
        crate::gaussian::check_input("network model input", x)?;
        self.check_ready()
    }

    /// A model that can predict (typed errors saying why not).
    pub(crate) fn check_ready(&self) -> Result<()> {
        if !self.can_predict() {
            if self.inputs.len() >= self.params.min_samples {
                // Enough samples, but no fit that succeeded.
                let why = match &self.fit_failure {
                    Some(f) => format!("its last fit failed ({f})"),
                    None => "it has not been fitted yet".into(),
                };
                return Err(Error::state(
                    "network model",
                    format!("{} samples but no usable fit: {why}", self.inputs.len()),
                ));
            }
            return Err(Error::NotEnoughSamples {
                what: "prediction".into(),
                needed: self.params.min_samples,
                got: self.inputs.len(),
            });
        }
        Ok(())
    }

    /// `F(x)` in raw units (deterministic, no dropout).
    ///
    /// # Errors
    /// Wrong dimension or non-finite input.
    pub fn predict_mean(&self, x: &DVector<f64>) -> Result<DVector<f64>> {
        Ok(self.predict_mean_point(x, false)?.mean)
    }

    /// `s ΔF(x)` in raw units: the predicted std-dev of the model error, `Q(x) = diag(s ΔF(x))²`
    /// (`s` is [`NnModel::noise_scale`], 1 unless calibrated).
    ///
    /// # Errors
    /// Wrong dimension or non-finite input.
    pub fn predict_error(&self, x: &DVector<f64>) -> Result<DVector<f64>> {
        check_dim("model input", self.input_dim(), x.len())?;
        let xn = scale_vector(x, &self.input_scaling);
        let e = self.error_net.forward(&xn)?;
        Ok(DVector::from_fn(e.len(), |i, _| {
            e[i] * self.noise_scale * self.output_scaling.scale[i]
        }))
    }

    /// The model without its training state: the cross-fitting copies and the optimiser
    /// accumulators dropped (about a tenth of the saved size for the on-line preset). It
    /// predicts exactly as `self`; training it further starts from fresh accumulators and
    /// fresh copies of the mean network, so it is not the same run as training `self`.
    pub fn without_training_state(&self) -> NnModel {
        let mut m = self.clone();
        m.folds.clear();
        m.mean_opt = OptimizerState::default();
        m.error_opt = OptimizerState::default();
        m
    }

    /// Serialises the whole model (settings, both networks, optimiser state, data) as JSON,
    /// with a checksum that makes a file changed after it was written an error on load.
    ///
    /// # Errors
    /// Serialisation failure (not expected for a valid model).
    pub fn to_json(&self) -> Result<String> {
        crate::checksum::to_checked_json(self)
    }

    /// Loads a model saved by [`NnModel::to_json`], validating shapes and values (and the
    /// checksum, when the text has one).
    ///
    /// # Errors
    /// [`Error::Serialization`] for malformed JSON, a checksum that does not match, or any
    /// inconsistency.
    pub fn from_json(json: &str) -> Result<Self> {
        crate::checksum::from_checked_json(json)
    }

    /// Writes [`NnModel::to_json`] to a file.
    ///
    /// # Errors
    /// I/O failure.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        crate::fsio::write_atomic(path, self.to_json()?.as_bytes())
    }

    /// Reads a model from a file written by [`NnModel::save`].
    ///
    /// # Errors
    /// I/O failure or an invalid file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        Self::from_json(&crate::fsio::read_bounded(
            path,
            crate::fsio::MAX_FILE_BYTES,
        )?)
    }
}

/// The gradient of the network's mean that the affine part's cross-covariance uses: the
/// exact one in the diagonal mode, the `W A_n` chain in the correlated mode (its only one).
fn cross_gradient(mode: Propagation) -> MeanGradient {
    match mode {
        Propagation::Diagonal => MeanGradient::Exact,
        Propagation::Correlated => MeanGradient::Paper,
    }
}

/// With an affine part, the network starts as the zero function (its output layer zeroed):
/// it models what the affine part leaves, and for an affine process that is nothing.
fn residual_start(mut net: Mlp, params: &NnConfig) -> Mlp {
    if params.linear_ridge.is_some() {
        let last = net.layers_mut().len() - 1;
        let layer = &mut net.layers_mut()[last];
        layer.w.fill(0.0);
        layer.b.fill(0.0);
        layer.refresh();
    }
    net
}

impl ProcessModel for NnModel {
    fn input_dim(&self) -> usize {
        self.mean_net.input_dim()
    }

    fn output_dim(&self) -> usize {
        self.mean_net.output_dim()
    }

    fn can_predict(&self) -> bool {
        self.ready
    }

    fn predict(&self, x: &Gaussian, with_jacobian: bool) -> Result<Prediction> {
        self.predict_with(
            x,
            self.params.propagation,
            with_jacobian.then_some(self.params.gradient),
        )
    }

    /// The mean network alone, one pass for the mean and the Jacobian
    /// ([`NnModel::predict_mean_point`]).
    fn predict_point(&self, x: &DVector<f64>, with_jacobian: bool) -> Result<PointPrediction> {
        self.predict_mean_point(x, with_jacobian)
    }

    /// The mean network's batch ([`NnModel::predict_mean_points`]).
    fn predict_points(&self, inputs: &[DVector<f64>]) -> Result<Vec<DVector<f64>>> {
        self.predict_mean_points(inputs)
    }

    /// Through the batch kernels ([`NnModel::predict_many`]).
    fn predict_batch(&self, inputs: &[Gaussian]) -> Result<Vec<Prediction>> {
        self.predict_many(inputs)
    }

    /// In the diagonal mode (the default); see [`NnModel::moment_adjoint`].
    fn has_adjoint(&self) -> bool {
        self.params.propagation == Propagation::Diagonal
    }

    fn adjoint(&self, x: &Gaussian, output: &MomentAdjoint) -> Result<MomentAdjoint> {
        self.moment_adjoint(x, output)
    }

    /// The default, when the reported Jacobian is [`MeanGradient::Exact`] (the derivative
    /// of the mean); an error for the paper's gradient.
    fn jacobian_adjoint(&self, x: &Gaussian, weight: &DMatrix<f64>) -> Result<MomentAdjoint> {
        self.checked_jacobian_adjoint(x, weight)
    }
}
