//! [`OnlineLearner`]: the on-line model-based loop of the paper's Section IV.

use std::path::Path;

use crate::ddp::Planner;
use crate::error::{Error, Result};
use crate::rl::checkpoint;
use crate::rl::config::LearnerConfig;
use crate::rl::log::EpisodeRecord;
use crate::rl::model_set::{self, ModelSet};
use crate::rl::online_model::{ModelKind, OnlineModel};
use crate::task::ActionBounds;
use crate::task::DecomposedTask;

/// Per-state or per-stage reward values of an episode (`None` where there is no reward).
pub(crate) type Rewards = Vec<Option<f64>>;

/// A stream of seeds derived from the run's seed (splitmix64 of `seed`, tag and index).
pub(crate) fn derive_seed(seed: u64, tag: u64, index: u64) -> u64 {
    let mut z =
        seed ^ tag.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The on-line learner: a model per process (or one shared by the processes of the same
/// [`DecomposedTask::model_index`]), trained after every episode, and a planner that
/// chooses each action from the current models (receding horizon).
pub struct OnlineLearner {
    pub(crate) config: LearnerConfig,
    pub(crate) state_dims: Vec<usize>,
    pub(crate) bounds: Vec<ActionBounds>,
    pub(crate) models: ModelSet,
    pub(crate) history: Vec<EpisodeRecord>,
}

impl OnlineLearner {
    /// A learner for `task` with a model of `kind` per distinct
    /// [`DecomposedTask::model_index`] (by default one per process).
    ///
    /// # Errors
    /// Invalid model parameters or model indices.
    pub fn new(task: &dyn DecomposedTask, kind: &ModelKind, config: LearnerConfig) -> Result<Self> {
        let state_dims = task.state_dims();
        let bounds = task.action_bounds();
        let (model_of, count) = model_set::model_indices(task)?;
        let models = (0..count)
            .map(|m| {
                let k = model_of.iter().position(|&i| i == m).ok_or_else(|| {
                    Error::state("learner", format!("model {m} is used by no process"))
                })?;
                let seed = derive_seed(config.seed, 1, m as u64);
                kind.build(state_dims[k] + bounds[k].dim(), state_dims[k + 1], seed)
            })
            .collect::<Result<Vec<_>>>()?;
        Self::with_models(task, models, config)
    }

    /// A learner with models given by the caller (e.g. a user's, [`OnlineModel::new`]), one per
    /// distinct [`DecomposedTask::model_index`].
    ///
    /// # Errors
    /// A model count or dimension that does not fit the task.
    pub fn with_models(
        task: &dyn DecomposedTask,
        models: Vec<OnlineModel>,
        config: LearnerConfig,
    ) -> Result<Self> {
        config.validate()?;
        Ok(OnlineLearner {
            config,
            state_dims: task.state_dims().to_vec(),
            bounds: task.action_bounds().to_vec(),
            models: ModelSet::new(task, models, config.predict_change, config.project_angles)?,
            history: Vec::new(),
        })
    }

    /// The models, one per distinct model index (by default one per process).
    pub fn models(&self) -> &[OnlineModel] {
        self.models.models()
    }

    /// The index in [`Self::models`] of process `n`'s model (`None` beyond the last
    /// process).
    pub fn model_of(&self, n: usize) -> Option<usize> {
        (n < self.bounds.len()).then(|| self.models.model_of(n))
    }

    /// The processes model `m` learns.
    pub fn processes_of(&self, m: usize) -> Vec<usize> {
        self.models.processes_of(m)
    }

    /// The settings.
    pub fn config(&self) -> &LearnerConfig {
        &self.config
    }

    /// The episodes so far.
    pub fn history(&self) -> &[EpisodeRecord] {
        &self.history
    }

    /// Sets every model's noise scale from the history ([`Calibration::noise_scale_of`],
    /// over the processes each model learns).
    pub(crate) fn recalibrate(&mut self) -> Result<()> {
        let scales = self.noise_scales();
        self.set_noise_scales(scales)
    }

    /// Every model's noise scale after the history, without calibration `None`.
    pub(crate) fn noise_scales(&self) -> Option<Vec<f64>> {
        let c = self.config.calibration?;
        let models = self.models.models().len();
        Some(
            (0..models)
                .map(|m| c.noise_scale_of(&self.history, &self.models.processes_of(m)))
                .collect(),
        )
    }

    pub(crate) fn set_noise_scales(&mut self, scales: Option<Vec<f64>>) -> Result<()> {
        for (model, s) in self
            .models
            .models_mut()
            .iter_mut()
            .zip(scales.unwrap_or_default())
        {
            model.set_noise_scale(s)?;
        }
        Ok(())
    }

    /// Whether every model can be checkpointed (a user's model whose
    /// [`OnlineCapabilities::save_state`](crate::rl::OnlineCapabilities::save_state)
    /// declines cannot).
    pub fn can_checkpoint(&self) -> bool {
        self.models.models().iter().all(OnlineModel::can_save_state)
    }

    /// Saves every model with its whole training state, and the keys of the episodes it
    /// has learnt from, to `path` (atomically; see [`crate::rl::checkpoint`]).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for custom models; serialisation and I/O errors.
    pub fn save_checkpoint(&self, path: impl AsRef<Path>) -> Result<()> {
        checkpoint::save(
            path.as_ref(),
            &self.config,
            &self.history,
            self.models.models(),
        )
    }

    /// Runs one episode: plan (or act randomly) and execute at every stage until the last
    /// or until the task says the episode [`ended`](DecomposedTask::ended), then add the
    /// episode's samples and re-train every model that got one. On an error the learner
    /// is left as it was before the episode (its history, calibration and models; a
    /// custom model, which cannot be copied, keeps the samples it was given up to the
    /// error).
    ///
    /// # Errors
    /// A task of other dimensions than the learner's; task, model and planner errors.
    pub fn run_episode(
        &mut self,
        task: &mut dyn DecomposedTask,
        planner: &dyn Planner,
    ) -> Result<EpisodeRecord> {
        crate::error::check_dim("task stages", self.bounds.len(), task.num_processes())?;
        if task.state_dims() != self.state_dims.as_slice() {
            return Err(Error::invalid(
                "task",
                format!(
                    "state dimensions {:?}, the learner's are {:?}",
                    task.state_dims(),
                    self.state_dims
                ),
            ));
        }
        // With fits during the episode, the models are copied first so that a failure at
        // any point puts them back; otherwise the fit after the episode does it itself.
        let backup = self.config.refit_every.map(|_| self.models.backup());
        let result = self.episode(task, planner);
        if let (Err(_), Some(b)) = (&result, backup) {
            self.models.restore(b);
        }
        result
    }
}
