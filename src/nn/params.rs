//! Hyper-parameters of the combined model, validated in one place before use.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::nn::mlp::Init;
use crate::nn::propagate::{MeanGradient, Propagation};
use crate::nn::train::TrainParams;

/// Whether inputs and outputs are standardised before they reach the networks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Normalization {
    /// Raw values, as in the authors' code.
    None,
    /// Per-dimension `(v − mean) / max(std, min_std)` from all stored samples, refreshed at
    /// every fit. The change of statistics is folded into the first and last layers, so a
    /// warm start continues from exactly the same function. The floor
    /// [`NnParams::min_std`] (absolute, in the data's units) keeps a dimension that barely
    /// varies in the data (numerical noise) from being blown up into a large input.
    Standardize,
}

/// All settings of an [`NnModel`](crate::nn::NnModel).
///
/// [`NnParams::paper`] gives the authors' settings (METHOD.md 1); [`Default`] is the same
/// but with [`Normalization::Standardize`], which makes the early-stopping threshold
/// scale-free and is what we recommend for new problems.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NnParams {
    /// Hidden layer widths (paper: `[200, 200, 200]`).
    pub hidden: Vec<usize>,
    /// Training of the mean network `F` (and of `ΔF` unless `error_train` is set).
    pub train: TrainParams,
    /// Training of the error network `ΔF`, when it should differ from `train` (e.g. to train
    /// the envelope to convergence while `F` keeps the early stop that limits overfitting).
    pub error_train: Option<TrainParams>,
    /// `β` of the error network's asymmetric loss, Eq. 23 (0.1).
    pub error_beta: f64,
    /// Samples needed before the model predicts (3).
    pub min_samples: usize,
    /// Input/output standardisation.
    pub normalization: Normalization,
    /// The smallest std-dev used by [`Normalization::Standardize`] (1e-3, absolute).
    #[serde(default = "default_min_std")]
    pub min_std: f64,
    /// Default propagation mode of [`ProcessModel::predict`](crate::ProcessModel::predict).
    pub propagation: Propagation,
    /// Default gradient of `E[y]` returned with the prediction.
    pub gradient: MeanGradient,
    /// Initialisation of the mean network `F`.
    pub mean_init: Init,
    /// Initialisation of the error network `ΔF`.
    pub error_init: Init,
    /// Seed of initialisation, minibatch order and dropout.
    pub seed: u64,
}

fn default_min_std() -> f64 {
    1e-3
}

impl NnParams {
    /// The authors' settings: 3×200 hidden units, AdaDelta, dropout 0.01, β = 0.1, no
    /// normalisation, diagonal propagation with the exact gradient.
    pub fn paper() -> Self {
        NnParams {
            hidden: vec![200, 200, 200],
            train: TrainParams::default(),
            error_train: None,
            error_beta: 0.1,
            min_samples: 3,
            normalization: Normalization::None,
            min_std: default_min_std(),
            propagation: Propagation::Diagonal,
            gradient: MeanGradient::Exact,
            mean_init: Init::MEAN_NET,
            error_init: Init::ERROR_NET,
            seed: 0,
        }
    }

    /// Same settings with other hidden widths.
    pub fn with_hidden(mut self, hidden: &[usize]) -> Self {
        self.hidden = hidden.to_vec();
        self
    }

    /// Same settings with another seed.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Checks every value.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first bad value.
    pub fn validate(&self) -> Result<()> {
        if self.hidden.contains(&0) {
            return Err(Error::invalid(
                "hidden",
                format!("{:?} contains a zero width", self.hidden),
            ));
        }
        if !(self.error_beta > 0.0 && self.error_beta < 1.0) {
            return Err(Error::invalid(
                "error_beta",
                format!("{} is not in (0, 1)", self.error_beta),
            ));
        }
        if !(self.min_std > 0.0 && self.min_std.is_finite()) {
            return Err(Error::invalid(
                "min_std",
                format!("{} is not a positive number", self.min_std),
            ));
        }
        if self.min_samples == 0 {
            return Err(Error::invalid("min_samples", "must be at least 1"));
        }
        self.mean_init.validate()?;
        self.error_init.validate()?;
        if let Some(t) = &self.error_train {
            t.validate()?;
        }
        self.train.validate()
    }

    /// The training settings of the error network.
    pub fn error_train_params(&self) -> &TrainParams {
        self.error_train.as_ref().unwrap_or(&self.train)
    }
}

impl Default for NnParams {
    fn default() -> Self {
        NnParams {
            normalization: Normalization::Standardize,
            ..NnParams::paper()
        }
    }
}
