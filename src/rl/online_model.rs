//! The learned model of one process in the on-line loop: the network model, the LWR
//! baseline, or any user's [`LearningModel`], behind one type that can also be saved.

use std::path::Path;

use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use crate::ensemble::{Bootstrap, Ensemble, Prior};
use crate::error::{Error, Result};
use crate::gaussian::Gaussian;
use crate::lwr::{Lwr, LwrConfig};
use crate::model::{Epistemic, FitReport, LearningModel, Prediction, ProcessModel};
use crate::nn::{NnConfig, NnModel};

/// Which model learns each process.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ModelKind {
    /// The network model `F + ΔF` (the paper's DNN).
    Nn(Box<NnConfig>),
    /// Locally weighted regression (the paper's LWR baseline).
    Lwr(LwrConfig),
    /// An ensemble of `members` network models ([`Ensemble`]), each with its own seed and
    /// on-line bootstrap: the networks with what they do not know apart from the noise.
    Ensemble {
        /// The number of members `K` (at least 2).
        members: usize,
        /// Every member's settings (the seeds differ).
        params: Box<NnConfig>,
        /// The scale of each member's randomised prior function ([`Prior`]), in standard
        /// deviations of the targets (0: none).
        #[serde(default)]
        prior: f64,
    },
}

impl ModelKind {
    /// The network model with the settings that learn on-line ([`NnConfig::default`]).
    pub fn nn() -> Self {
        ModelKind::Nn(Box::default())
    }

    /// The LWR baseline with its default settings ([`LwrConfig::default`]).
    pub fn lwr() -> Self {
        ModelKind::Lwr(LwrConfig::default())
    }

    /// An ensemble of `members` networks with the settings that learn on-line.
    pub fn ensemble(members: usize) -> Self {
        ModelKind::Ensemble {
            members,
            params: Box::default(),
            prior: 0.0,
        }
    }

    /// A fresh model `D_x → D_y`; the network's seed is mixed with `seed`.
    ///
    /// # Errors
    /// Invalid parameters.
    pub fn build(&self, input_dim: usize, output_dim: usize, seed: u64) -> Result<OnlineModel> {
        Ok(match self {
            ModelKind::Nn(p) => {
                let params = (**p).clone().with_seed(p.seed ^ seed);
                OnlineModel::Nn(Box::new(NnModel::new(input_dim, output_dim, params)?))
            }
            ModelKind::Lwr(p) => OnlineModel::Lwr(Box::new(Lwr::new(input_dim, output_dim, *p)?)),
            ModelKind::Ensemble {
                members,
                params,
                prior,
            } => {
                let nets = (0..*members as u64)
                    .map(|k| {
                        let seed = params.seed ^ seed ^ k.wrapping_mul(0x2545_F491_4F6C_DD1D);
                        let net = NnModel::new(
                            input_dim,
                            output_dim,
                            (**params).clone().with_seed(seed),
                        )?;
                        Prior::new(net, &params.hidden, *prior, seed.wrapping_add(1))
                    })
                    .collect::<Result<Vec<_>>>()?;
                OnlineModel::Ensemble(Box::new(Ensemble::new(nets, Bootstrap::Poisson, seed)?))
            }
        })
    }
}

/// A process model of the on-line loop.
pub enum OnlineModel {
    /// A network model.
    Nn(Box<NnModel>),
    /// An LWR model.
    Lwr(Box<Lwr>),
    /// An ensemble of network models.
    Ensemble(Box<Ensemble<Prior<NnModel>>>),
    /// A user's model: calibrated, checkpointed and copied (for episodes that fail) as far
    /// as its [`UserModel`] implementation allows (not saved by [`OnlineModel::save`]).
    Custom(Box<dyn UserModel>),
}

impl std::fmt::Debug for OnlineModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            OnlineModel::Nn(_) => f.write_str("OnlineModel::Nn"),
            OnlineModel::Lwr(_) => f.write_str("OnlineModel::Lwr"),
            OnlineModel::Ensemble(_) => f.write_str("OnlineModel::Ensemble"),
            OnlineModel::Custom(_) => f.write_str("OnlineModel::Custom"),
        }
    }
}

impl OnlineModel {
    fn inner(&self) -> &dyn LearningModel {
        match self {
            OnlineModel::Nn(m) => m.as_ref(),
            OnlineModel::Lwr(m) => m.as_ref(),
            OnlineModel::Ensemble(m) => m.as_ref(),
            OnlineModel::Custom(m) => m.as_ref() as &dyn LearningModel,
        }
    }

    fn inner_mut(&mut self) -> &mut dyn LearningModel {
        match self {
            OnlineModel::Nn(m) => m.as_mut(),
            OnlineModel::Lwr(m) => m.as_mut(),
            OnlineModel::Ensemble(m) => m.as_mut(),
            OnlineModel::Custom(m) => m.as_mut() as &mut dyn LearningModel,
        }
    }

    /// A copy of the model; `None` for a custom model, which cannot be copied.
    pub fn try_clone(&self) -> Option<OnlineModel> {
        match self {
            OnlineModel::Nn(m) => Some(OnlineModel::Nn(m.clone())),
            OnlineModel::Lwr(m) => Some(OnlineModel::Lwr(m.clone())),
            OnlineModel::Ensemble(m) => Some(OnlineModel::Ensemble(m.clone())),
            OnlineModel::Custom(m) => m.try_clone().map(OnlineModel::Custom),
        }
    }

    /// What the model does not know ([`Epistemic`]): an ensemble's members'
    /// disagreement, the spread of a local mean of the samples for LWR and a single
    /// network, a user's model's if it offers one ([`UserModel::epistemic`]); `None` for a
    /// model that does not know what it does not know.
    pub fn epistemic(&self) -> Option<&dyn Epistemic> {
        match self {
            OnlineModel::Ensemble(m) => Some(m.as_ref()),
            OnlineModel::Lwr(m) => Some(m.as_ref()),
            OnlineModel::Nn(m) => Some(m.as_ref()),
            OnlineModel::Custom(m) => m.epistemic(),
        }
    }

    /// The factor on the model's error std-dev ([`NnModel::noise_scale`],
    /// [`Lwr::noise_scale`]; 1 for a custom model).
    pub fn noise_scale(&self) -> f64 {
        match self {
            OnlineModel::Nn(m) => m.noise_scale(),
            OnlineModel::Lwr(m) => m.noise_scale(),
            OnlineModel::Ensemble(m) => m.members()[0].model().noise_scale(),
            OnlineModel::Custom(m) => m.noise_scale().unwrap_or(1.0),
        }
    }

    /// Sets the factor on the model's error std-dev ([`NnModel::set_noise_scale`],
    /// [`Lwr::set_noise_scale`]); returns `false`, changing nothing, for a custom model,
    /// whose covariance the learner cannot split into its parts.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] unless `s` is finite and positive.
    pub fn set_noise_scale(&mut self, s: f64) -> Result<bool> {
        match self {
            OnlineModel::Nn(m) => m.set_noise_scale(s).map(|()| true),
            OnlineModel::Lwr(m) => m.set_noise_scale(s).map(|()| true),
            OnlineModel::Ensemble(m) => {
                for member in m.members_mut() {
                    member.model_mut().set_noise_scale(s)?;
                }
                Ok(true)
            }
            OnlineModel::Custom(m) => {
                crate::check::positive("noise_scale", s)?;
                m.set_noise_scale(s)
            }
        }
    }

    /// Saves the model as JSON without its training state
    /// ([`NnModel::without_training_state`]; LWR models have none): what predicts, at a
    /// tenth of the size of [`OnlineModel::save`] for the network models.
    ///
    /// # Errors
    /// I/O errors; [`Error::InvalidParameter`] for a custom model.
    pub fn save_predictor(&self, path: impl AsRef<Path>) -> Result<()> {
        match self {
            OnlineModel::Nn(m) => m.without_training_state().save(path),
            other => other.save(path),
        }
    }

    /// Saves the model as JSON.
    ///
    /// # Errors
    /// I/O errors; [`Error::InvalidParameter`] for a custom model.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        match self {
            OnlineModel::Nn(m) => m.save(path),
            OnlineModel::Lwr(m) => m.save(path),
            OnlineModel::Ensemble(m) => {
                let json = crate::checksum::to_checked_json(m.as_ref())
                    .map_err(|e| Error::Serialization(format!("ensemble: {e}")))?;
                crate::fsio::write_atomic(path, json.as_bytes())
            }
            OnlineModel::Custom(_) => Err(Error::invalid(
                "model",
                "custom models are saved by their owner",
            )),
        }
    }
}

impl ProcessModel for OnlineModel {
    fn input_dim(&self) -> usize {
        self.inner().input_dim()
    }
    fn output_dim(&self) -> usize {
        self.inner().output_dim()
    }
    fn can_predict(&self) -> bool {
        self.inner().can_predict()
    }
    fn predict(&self, x: &Gaussian, with_jacobian: bool) -> Result<Prediction> {
        self.inner().predict(x, with_jacobian)
    }
    crate::model::forward_adjoint!(self => self.inner());
}

impl LearningModel for OnlineModel {
    fn add_sample(&mut self, x: &DVector<f64>, y: &DVector<f64>) -> Result<()> {
        self.inner_mut().add_sample(x, y)
    }
    fn fit(&mut self) -> Result<FitReport> {
        self.inner_mut().fit()
    }
    fn num_samples(&self) -> usize {
        self.inner().num_samples()
    }
}

/// What the on-line loop can do with a user's model ([`OnlineModel::Custom`]) beyond
/// [`LearningModel`]: each capability is optional, with a default that declines it.
///
/// * calibration ([`crate::rl::Calibration`]): [`UserModel::noise_scale`] and
///   [`UserModel::set_noise_scale`], the factor on the model's own error std-dev;
/// * checkpoints ([`crate::rl::checkpoint`]): [`UserModel::save_state`] and
///   [`UserModel::load_state`], the whole state as bytes (a learner with a model that
///   declines is not checkpointed, and resuming replays the log);
/// * all-or-nothing episodes: [`UserModel::try_clone`], a copy restored when an episode's
///   fit fails.
///
/// `impl UserModel for MyModel {}` takes every default.
pub trait UserModel: LearningModel + Send {
    /// The factor on the model's error std-dev, `None` (the default) when the model has no
    /// error part the learner may scale (it is then not calibrated).
    fn noise_scale(&self) -> Option<f64> {
        None
    }

    /// Sets that factor; returns whether the model took it (`false` by default).
    ///
    /// # Errors
    /// The model's own refusal of `s` (the learner only passes finite positive values).
    fn set_noise_scale(&mut self, s: f64) -> Result<bool> {
        let _ = s;
        Ok(false)
    }

    /// The model's whole state (what [`UserModel::load_state`] restores, samples and
    /// training state included), or `None` (the default) for a model that cannot be
    /// checkpointed.
    fn save_state(&self) -> Option<Result<Vec<u8>>> {
        None
    }

    /// Restores a state from [`UserModel::save_state`] into this (fresh) model.
    ///
    /// # Errors
    /// Bytes that are not such a state; by default every call, as nothing is saved.
    fn load_state(&mut self, bytes: &[u8]) -> Result<()> {
        let _ = bytes;
        Err(Error::invalid(
            "user model",
            "this model does not restore checkpoints",
        ))
    }

    /// A copy of the model, or `None` (the default) when it cannot be copied.
    fn try_clone(&self) -> Option<Box<dyn UserModel>> {
        None
    }

    /// What the model does not know ([`Epistemic`]), for optimism and the log; `None` (the
    /// default) for a model without it.
    fn epistemic(&self) -> Option<&dyn Epistemic> {
        None
    }
}

/// A model that is given rather than learned (e.g. a task's true dynamics), as a
/// [`LearningModel`] that ignores its samples: the on-line loop with it runs the same
/// planner on the exact model, the baseline of a learned one.
#[derive(Debug, Clone)]
pub struct FixedModel<M> {
    model: M,
    samples: usize,
}

impl<M: ProcessModel> FixedModel<M> {
    /// Wraps `model`.
    pub fn new(model: M) -> Self {
        FixedModel { model, samples: 0 }
    }
}

impl<M: ProcessModel> ProcessModel for FixedModel<M> {
    fn input_dim(&self) -> usize {
        self.model.input_dim()
    }
    fn output_dim(&self) -> usize {
        self.model.output_dim()
    }
    fn can_predict(&self) -> bool {
        self.model.can_predict()
    }
    fn predict(&self, x: &Gaussian, with_jacobian: bool) -> Result<Prediction> {
        self.model.predict(x, with_jacobian)
    }
    crate::model::forward_adjoint!(self => self.model);
}

impl<M: ProcessModel> LearningModel for FixedModel<M> {
    /// Checks the sample's dimensions and counts it; the model does not change.
    fn add_sample(&mut self, x: &DVector<f64>, y: &DVector<f64>) -> Result<()> {
        crate::error::check_sample(self.input_dim(), self.output_dim(), x, y)?;
        self.samples += 1;
        Ok(())
    }

    fn fit(&mut self) -> Result<FitReport> {
        Ok(FitReport {
            samples: self.samples,
            updates: 0,
            final_loss: 0.0,
            stop: crate::model::FitStopReason::ClosedForm,
            seconds: 0.0,
            error_loss: None,
        })
    }

    fn num_samples(&self) -> usize {
        self.samples
    }
}

/// The true model of a baseline: nothing to calibrate, an empty state (it only counts its
/// samples), copied freely.
impl<M: ProcessModel + Clone + Send + 'static> UserModel for FixedModel<M> {
    fn save_state(&self) -> Option<Result<Vec<u8>>> {
        Some(Ok((self.samples as u64).to_le_bytes().to_vec()))
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<()> {
        let count: [u8; 8] = bytes.try_into().map_err(|_| {
            Error::Serialization(format!(
                "a fixed model's state is 8 bytes, not {}",
                bytes.len()
            ))
        })?;
        self.samples = u64::from_le_bytes(count) as usize;
        Ok(())
    }

    fn try_clone(&self) -> Option<Box<dyn UserModel>> {
        Some(Box::new(self.clone()))
    }
}
