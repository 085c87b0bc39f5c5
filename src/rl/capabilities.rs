//! What the on-line loop can do with a process model beyond [`LearningModel`]: one trait,
//! [`OnlineCapabilities`], that the built-in models implement as a user's model does.
//!
//! * calibration ([`crate::rl::Calibration`]): the factor `s` on the model's own error
//!   std-dev, the residual part of its covariance (docs/model-learning.md);
//! * checkpoints ([`crate::rl::checkpoint`]): the whole state as bytes, restored bit for bit;
//! * all-or-nothing episodes: a copy restored when an episode's fit fails;
//! * what the model does not know ([`Epistemic`]), for optimism and the log;
//! * a file with what predicts, for the examples' outputs.
//!
//! The network model, LWR and the ensemble of networks implement every capability; the
//! built-in states are MessagePack (`rmp-serde`, named fields, floats exact) and are read
//! back through the same validation as a model file, into a model of the same settings only.

use std::path::Path;

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::ensemble::{Ensemble, Prior};
use crate::error::{Error, Result, check_dim};
use crate::lwr::Lwr;
use crate::model::{Epistemic, LearningModel, ProcessModel};
use crate::nn::NnModel;

/// What the on-line loop can do with a process model beyond [`LearningModel`]: each
/// capability is optional, with a default that declines it.
///
/// * calibration: [`OnlineCapabilities::noise_scale`] and
///   [`OnlineCapabilities::set_noise_scale`], the factor on the model's own error std-dev;
/// * checkpoints: [`OnlineCapabilities::save_state`] and
///   [`OnlineCapabilities::load_state`], the whole state as bytes (a learner with a model
///   that declines is not checkpointed, and resuming replays the log);
/// * all-or-nothing episodes: [`OnlineCapabilities::try_clone`], a copy restored when an
///   episode's fit fails;
/// * [`OnlineCapabilities::epistemic`], what the model does not know;
/// * [`OnlineCapabilities::save_predictor`], a file with what predicts.
///
/// `impl OnlineCapabilities for MyModel {}` takes every default. [`NnModel`], [`Lwr`] and
/// the ensemble of networks implement all of them.
pub trait OnlineCapabilities: LearningModel + Send {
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

    /// The model's whole state (what [`OnlineCapabilities::load_state`] restores, samples
    /// and training state included), or `None` (the default) for a model that cannot be
    /// checkpointed.
    fn save_state(&self) -> Option<Result<Vec<u8>>> {
        None
    }

    /// Whether [`OnlineCapabilities::save_state`] gives a state, without making one (by
    /// default it makes one and drops it; models with large states answer directly).
    fn can_save_state(&self) -> bool {
        self.save_state().is_some()
    }

    /// Restores a state from [`OnlineCapabilities::save_state`] into this model (a fresh
    /// one of the same settings).
    ///
    /// # Errors
    /// Bytes that are not such a state, or a state of other settings; by default every
    /// call, as nothing is saved.
    fn load_state(&mut self, bytes: &[u8]) -> Result<()> {
        let _ = bytes;
        Err(Error::invalid(
            "model",
            "this model does not restore checkpoints",
        ))
    }

    /// A copy of the model, or `None` (the default) when it cannot be copied.
    fn try_clone(&self) -> Option<Box<dyn OnlineCapabilities>> {
        None
    }

    /// What the model does not know ([`Epistemic`]), for optimism and the log; `None` (the
    /// default) for a model without it.
    fn epistemic(&self) -> Option<&dyn Epistemic> {
        None
    }

    /// Writes what predicts to `path` as JSON (a network without its training state).
    ///
    /// # Errors
    /// I/O errors; by default [`Error::InvalidParameter`]: a user's model is saved by its
    /// owner.
    fn save_predictor(&self, path: &Path) -> Result<()> {
        let _ = path;
        Err(Error::invalid(
            "model",
            "this model is saved by its owner, not by the learner",
        ))
    }
}

/// The MessagePack state of a built-in model.
fn state_of<M: Serialize>(what: &str, model: &M) -> Option<Result<Vec<u8>>> {
    Some(
        rmp_serde::to_vec_named(model)
            .map_err(|e| Error::Serialization(format!("{what} state: {e}"))),
    )
}

/// A built-in model read back from its state (validated as a model file is), if it has the
/// settings and dimensions of `current`.
fn restored<M>(what: &str, bytes: &[u8], current: &M, same: impl Fn(&M, &M) -> bool) -> Result<M>
where
    M: DeserializeOwned + ProcessModel,
{
    let model: M = rmp_serde::from_slice(bytes).map_err(|e| match e {
        rmp_serde::decode::Error::Syntax(msg) => Error::Serialization(format!("{what}: {msg}")),
        other => Error::Malformed {
            what: format!("{what} state"),
            source: Box::new(other),
        },
    })?;
    check_dim(
        &format!("{what} input"),
        current.input_dim(),
        model.input_dim(),
    )?;
    check_dim(
        &format!("{what} output"),
        current.output_dim(),
        model.output_dim(),
    )?;
    if !same(&model, current) {
        return Err(Error::state(
            what,
            "the saved state has other settings than this model",
        ));
    }
    Ok(model)
}

/// The capabilities of a single built-in model with an inherent noise scale and settings
/// (`params()`): all but its predictor file, which `$save` writes.
macro_rules! single_model_capabilities {
    ($model:ty, $what:literal, $save:expr) => {
        impl OnlineCapabilities for $model {
            fn noise_scale(&self) -> Option<f64> {
                Some(<$model>::noise_scale(self))
            }
            fn set_noise_scale(&mut self, s: f64) -> Result<bool> {
                <$model>::set_noise_scale(self, s).map(|()| true)
            }
            fn save_state(&self) -> Option<Result<Vec<u8>>> {
                state_of($what, self)
            }
            fn can_save_state(&self) -> bool {
                true
            }
            fn load_state(&mut self, bytes: &[u8]) -> Result<()> {
                *self = restored($what, bytes, self, |a, b| a.params() == b.params())?;
                Ok(())
            }
            fn try_clone(&self) -> Option<Box<dyn OnlineCapabilities>> {
                Some(Box::new(self.clone()))
            }
            fn epistemic(&self) -> Option<&dyn Epistemic> {
                Some(self)
            }
            fn save_predictor(&self, path: &Path) -> Result<()> {
                let save: fn(&$model, &Path) -> Result<()> = $save;
                save(self, path)
            }
        }
    };
}

single_model_capabilities!(NnModel, "network model", |m, path| {
    m.without_training_state().save(path)
});
single_model_capabilities!(Lwr, "LWR model", |m, path| m.save(path));

/// The ensemble of networks ([`crate::rl::ModelKind::Ensemble`]): one noise scale for
/// every member, each member's whole state (and the bootstrap's) in a checkpoint.
impl OnlineCapabilities for Ensemble<Prior<NnModel>> {
    fn noise_scale(&self) -> Option<f64> {
        self.members().first().map(|m| m.model().noise_scale())
    }
    fn set_noise_scale(&mut self, s: f64) -> Result<bool> {
        for member in self.members_mut() {
            member.model_mut().set_noise_scale(s)?;
        }
        Ok(true)
    }
    fn save_state(&self) -> Option<Result<Vec<u8>>> {
        state_of("ensemble", self)
    }
    fn can_save_state(&self) -> bool {
        true
    }
    fn load_state(&mut self, bytes: &[u8]) -> Result<()> {
        *self = restored("ensemble", bytes, self, |a, b| {
            a.len() == b.len()
                && a.bootstrap() == b.bootstrap()
                && a.members().iter().zip(b.members()).all(|(x, y)| {
                    x.scale() == y.scale() && x.model().params() == y.model().params()
                })
        })?;
        Ok(())
    }
    fn try_clone(&self) -> Option<Box<dyn OnlineCapabilities>> {
        Some(Box::new(self.clone()))
    }
    fn epistemic(&self) -> Option<&dyn Epistemic> {
        Some(self)
    }
    fn save_predictor(&self, path: &Path) -> Result<()> {
        let json = crate::checksum::to_checked_json(self)
            .map_err(|e| Error::Serialization(format!("ensemble: {e}")))?;
        crate::fsio::write_atomic(path, json.as_bytes())
    }
}
