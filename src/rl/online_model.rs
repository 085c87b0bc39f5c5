//! The learned model of one process in the on-line loop: the network model, the LWR
//! baseline, an ensemble, or any user's model, behind one type ([`OnlineModel`]) whose
//! on-line abilities (calibration, checkpoints, copies, what it does not know) are those of
//! [`OnlineCapabilities`], for the built-in models as for a user's.

use std::path::Path;

use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use crate::ensemble::{Bootstrap, Ensemble, Prior};
use crate::error::{Error, Result};
use crate::gaussian::Gaussian;
use crate::lwr::{Lwr, LwrConfig};
use crate::model::{Epistemic, FitReport, LearningModel, Prediction, ProcessModel};
use crate::nn::{NnConfig, NnModel};
use crate::rl::capabilities::OnlineCapabilities;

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
                OnlineModel::new(NnModel::new(input_dim, output_dim, params)?)
            }
            ModelKind::Lwr(p) => OnlineModel::new(Lwr::new(input_dim, output_dim, *p)?),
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
                OnlineModel::new(Ensemble::new(nets, Bootstrap::Poisson, seed)?)
            }
        })
    }
}

/// A process model of the on-line loop: any model with the on-line capabilities
/// ([`OnlineCapabilities`]), built-in ([`ModelKind::build`]) or a user's
/// ([`OnlineModel::new`]).
pub struct OnlineModel(Box<dyn OnlineCapabilities>);

impl std::fmt::Debug for OnlineModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "OnlineModel({} → {}, {} samples)",
            self.0.input_dim(),
            self.0.output_dim(),
            self.0.num_samples()
        )
    }
}

impl OnlineModel {
    /// Wraps a model (a user's, or a built-in one made by hand).
    pub fn new(model: impl OnlineCapabilities + 'static) -> Self {
        OnlineModel(Box::new(model))
    }

    /// Wraps a boxed model.
    pub fn from_boxed(model: Box<dyn OnlineCapabilities>) -> Self {
        OnlineModel(model)
    }

    /// The model.
    pub fn model(&self) -> &dyn OnlineCapabilities {
        self.0.as_ref()
    }

    /// The model, mutably.
    pub fn model_mut(&mut self) -> &mut dyn OnlineCapabilities {
        self.0.as_mut()
    }

    /// A copy of the model; `None` for a model that cannot be copied
    /// ([`OnlineCapabilities::try_clone`]).
    pub fn try_clone(&self) -> Option<OnlineModel> {
        self.0.try_clone().map(OnlineModel)
    }

    /// What the model does not know ([`Epistemic`]): an ensemble's members'
    /// disagreement, the spread of a local mean of the samples for LWR and a single
    /// network, a user's model's if it offers one; `None` for a model that does not know
    /// what it does not know.
    pub fn epistemic(&self) -> Option<&dyn Epistemic> {
        self.0.epistemic()
    }

    /// The factor on the model's error std-dev (1 for a model that has none,
    /// [`OnlineCapabilities::noise_scale`]).
    pub fn noise_scale(&self) -> f64 {
        self.0.noise_scale().unwrap_or(1.0)
    }

    /// Sets the factor on the model's error std-dev; returns `false`, changing nothing,
    /// for a model whose covariance the learner cannot split into its parts.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] unless `s` is finite and positive.
    pub fn set_noise_scale(&mut self, s: f64) -> Result<bool> {
        crate::check::positive("noise_scale", s)?;
        self.0.set_noise_scale(s)
    }

    /// Whether the model's state can be checkpointed
    /// ([`OnlineCapabilities::can_save_state`]).
    pub fn can_save_state(&self) -> bool {
        self.0.can_save_state()
    }

    /// The model's whole state ([`OnlineCapabilities::save_state`]).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a model that declines; its own serialisation errors.
    pub fn save_state(&self) -> Result<Vec<u8>> {
        self.0.save_state().unwrap_or_else(|| {
            Err(Error::invalid(
                "model",
                "this model does not save its state",
            ))
        })
    }

    /// Saves what predicts as JSON ([`OnlineCapabilities::save_predictor`]): a network
    /// without its training state ([`NnModel::without_training_state`]), at a tenth of
    /// its whole size; LWR models and ensembles whole.
    ///
    /// # Errors
    /// I/O errors; [`Error::InvalidParameter`] for a user's model.
    pub fn save_predictor(&self, path: impl AsRef<Path>) -> Result<()> {
        self.0.save_predictor(path.as_ref())
    }
}

impl ProcessModel for OnlineModel {
    fn input_dim(&self) -> usize {
        self.0.input_dim()
    }
    fn output_dim(&self) -> usize {
        self.0.output_dim()
    }
    fn can_predict(&self) -> bool {
        self.0.can_predict()
    }
    fn predict(&self, x: &Gaussian, with_jacobian: bool) -> Result<Prediction> {
        self.0.predict(x, with_jacobian)
    }
    crate::model::forward_adjoint!(self => self.0);
}

impl LearningModel for OnlineModel {
    fn add_sample(&mut self, x: &DVector<f64>, y: &DVector<f64>) -> Result<()> {
        self.0.add_sample(x, y)
    }
    fn fit(&mut self) -> Result<FitReport> {
        self.0.fit()
    }
    fn num_samples(&self) -> usize {
        self.0.num_samples()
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
impl<M: ProcessModel + Clone + Send + 'static> OnlineCapabilities for FixedModel<M> {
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

    fn try_clone(&self) -> Option<Box<dyn OnlineCapabilities>> {
        Some(Box::new(self.clone()))
    }
}
