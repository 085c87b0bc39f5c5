//! Hyper-parameters of the combined model, validated in one place before use.

use serde::{Deserialize, Serialize};

use crate::check::{UNIT_OPEN, at_least, at_most, in_range, non_negative, positive};
use crate::error::{Error, Result};
use crate::nn::mlp::Init;
use crate::nn::propagate::{MeanGradient, Propagation};
use crate::nn::train::TrainConfig;

/// Whether inputs and outputs are standardised before they reach the networks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Normalization {
    /// Raw values, as in the authors' code.
    None,
    /// Per-dimension `(v − mean) / max(std, min_std)` from all stored samples, refreshed at
    /// every fit. The change of statistics is folded into the first and last layers, so a
    /// warm start continues from exactly the same function. The floor
    /// [`NnConfig::min_std`] (absolute, in the data's units) keeps a dimension that barely
    /// varies in the data (numerical noise) from being blown up into a large input.
    Standardize,
}

/// All settings of an [`NnModel`](crate::nn::NnModel).
///
/// Three presets: [`NnConfig::paper`], the authors' settings (Section II and their code);
/// [`NnConfig::paper_training`], the same on standardised data; and [`Default`], the
/// settings that learn on-line: standardised data, an affine part, training to convergence
/// and cross-fitted error targets (`docs/model-learning.md` has the measurements).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NnConfig {
    /// Hidden layer widths (paper: `[200, 200, 200]`).
    pub hidden: Vec<usize>,
    /// Training of the mean network `F` (and of `ΔF` unless `error_train` is set).
    pub train: TrainConfig,
    /// Training of the error network `ΔF`, when it should differ from `train` (e.g. to train
    /// the envelope to convergence while `F` keeps the early stop that limits overfitting).
    pub error_train: Option<TrainConfig>,
    /// `β` of the error network's asymmetric loss, Eq. 23 (0.1).
    pub error_beta: f64,
    /// Folds of the cross-fitted residuals the error network is trained on: with `K ≥ 2`,
    /// sample `i` belongs to fold `i mod K`, and `K` copies of `F`, each trained (warm) on
    /// all samples but one fold, give out-of-sample residuals `|y − F_{−k}(x)|` as the
    /// targets of `ΔF`, so that `ΔF` estimates the error at new inputs rather than the
    /// residuals of a network that interpolates its own samples. `0` (the paper) trains
    /// `ΔF` on `F`'s in-sample residuals.
    #[serde(default)]
    pub error_folds: usize,
    /// Ridge penalty of the affine part `A x + c` of `F` ([`Affine`](crate::nn::Affine)); `None`
    /// (the paper) for a pure MLP.
    #[serde(default)]
    pub linear_ridge: Option<f64>,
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

impl NnConfig {
    /// The authors' settings: 3×200 hidden units, AdaDelta, dropout 0.01, β = 0.1, no
    /// normalisation, diagonal propagation with the exact gradient.
    pub fn paper() -> Self {
        NnConfig {
            hidden: vec![200, 200, 200],
            train: TrainConfig::paper(),
            error_train: None,
            error_beta: 0.1,
            error_folds: 0,
            linear_ridge: None,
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

    /// The authors' networks and training ([`NnConfig::paper`]) on standardised data
    /// ([`Normalization::Standardize`]): the paper's learning, made scale-free.
    pub fn paper_training() -> Self {
        NnConfig {
            normalization: Normalization::Standardize,
            ..NnConfig::paper()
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
        in_range("error_beta", self.error_beta, UNIT_OPEN)?;
        positive("min_std", self.min_std)?;
        if let Some(r) = self.linear_ridge {
            non_negative("linear_ridge", r)?;
        }
        at_most("error_folds", self.error_folds, 20)?;
        at_least("min_samples", self.min_samples, 1)?;
        self.mean_init.validate_at("mean_init")?;
        self.error_init.validate_at("error_init")?;
        if let Some(t) = &self.error_train {
            t.validate_at("error_train")?;
        }
        self.train.validate_at("train")
    }

    /// The number of cross-fitting folds in use (0 when `error_folds < 2`).
    pub fn cross_fit_folds(&self) -> usize {
        if self.error_folds >= 2 {
            self.error_folds
        } else {
            0
        }
    }

    /// The training settings of the error network.
    pub fn error_train_params(&self) -> &TrainConfig {
        self.error_train.as_ref().unwrap_or(&self.train)
    }
}

impl Default for NnConfig {
    /// The settings that learn on-line (see `docs/model-learning.md` for the measurements):
    /// the paper's networks with standardised data, [`TrainConfig::default`] (Adam to
    /// convergence with weight decay), and `ΔF` trained on 4-fold cross-fitted residuals.
    fn default() -> Self {
        NnConfig {
            normalization: Normalization::Standardize,
            train: TrainConfig::default(),
            // The envelope is smoother than the mean: ten times the weight decay keeps ΔF
            // from interpolating the residual magnitudes of a few dozen samples.
            error_train: Some(TrainConfig {
                weight_decay: 1e-2,
                ..TrainConfig::default()
            }),
            error_folds: 4,
            error_beta: 0.3,
            linear_ridge: Some(1e-3),
            ..NnConfig::paper()
        }
    }
}
