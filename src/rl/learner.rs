//! [`OnlineLearner`]: the on-line model-based loop of the paper's Section IV.

use std::path::Path;
use std::time::Instant;

use nalgebra::DVector;
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::ddp::{Chain, PlanRequest, Planner, Process};
use crate::error::{Error, Result};
use crate::gaussian::Gaussian;
use crate::model::{FitReport, LearningModel, ProcessModel};
use crate::rl::calibration::Calibration;
use crate::rl::checkpoint;
use crate::rl::log::{EpisodeRecord, PredictionRecord, Timings};
use crate::rl::model::{ModelKind, OnlineModel};
use crate::task::ActionBounds;
use crate::task::DecomposedTask;

/// Settings of the loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LearnerConfig {
    /// Episodes with uniform random actions at the start (paper: 3).
    pub random_episodes: usize,
    /// Past episodes with the highest return whose actions seed the planner's initial
    /// guesses and whose states seed its reference states (paper: 3).
    pub best_episodes: usize,
    /// The run's seed: task resets, random actions, planner calls and model initialisation
    /// all derive from it.
    pub seed: u64,
    /// The calibration of the models' error bars against the run's one-step checks
    /// ([`Calibration`]; paper: none, `ΔF` is used as trained).
    #[serde(default)]
    pub calibration: Option<Calibration>,
}

impl Default for LearnerConfig {
    /// The paper's loop with calibrated error bars ([`Calibration::default`]).
    fn default() -> Self {
        LearnerConfig {
            calibration: Some(Calibration::default()),
            ..LearnerConfig::paper()
        }
    }
}

impl LearnerConfig {
    /// The authors' loop: 3 random episodes, 3 best episodes as seeds, no calibration.
    pub fn paper() -> Self {
        LearnerConfig {
            random_episodes: 3,
            best_episodes: 3,
            seed: 0,
            calibration: None,
        }
    }

    /// Checks the settings.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for invalid calibration settings.
    pub fn validate(&self) -> Result<()> {
        self.calibration
            .as_ref()
            .map_or(Ok(()), Calibration::validate)
    }
}

/// A stream of seeds derived from the run's seed (splitmix64 of `seed`, tag and index).
fn derive_seed(seed: u64, tag: u64, index: u64) -> u64 {
    let mut z =
        seed ^ tag.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The on-line learner: one model per process, trained after every observation, and a
/// planner that chooses each action from the current models (receding horizon).
pub struct OnlineLearner {
    config: LearnerConfig,
    state_dims: Vec<usize>,
    bounds: Vec<ActionBounds>,
    models: Vec<OnlineModel>,
    history: Vec<EpisodeRecord>,
}

impl OnlineLearner {
    /// A learner for `task` with a model of `kind` per process.
    ///
    /// # Errors
    /// Invalid model parameters.
    pub fn new(task: &dyn DecomposedTask, kind: &ModelKind, config: LearnerConfig) -> Result<Self> {
        let state_dims = task.state_dims();
        let bounds = task.action_bounds();
        let models = (0..bounds.len())
            .map(|k| {
                let seed = derive_seed(config.seed, 1, k as u64);
                kind.build(state_dims[k] + bounds[k].dim(), state_dims[k + 1], seed)
            })
            .collect::<Result<Vec<_>>>()?;
        Self::with_models(task, models, config)
    }

    /// A learner with models given by the caller (e.g. [`OnlineModel::Custom`]).
    ///
    /// # Errors
    /// A model count or dimension that does not fit the task.
    pub fn with_models(
        task: &dyn DecomposedTask,
        models: Vec<OnlineModel>,
        config: LearnerConfig,
    ) -> Result<Self> {
        config.validate()?;
        let state_dims = task.state_dims();
        let bounds = task.action_bounds();
        crate::error::check_dim("models", bounds.len(), models.len())?;
        for (k, m) in models.iter().enumerate() {
            crate::error::check_dim(
                &format!("model {k} input"),
                state_dims[k] + bounds[k].dim(),
                m.input_dim(),
            )?;
            crate::error::check_dim(
                &format!("model {k} output"),
                state_dims[k + 1],
                m.output_dim(),
            )?;
        }
        Ok(OnlineLearner {
            config,
            state_dims: state_dims.to_vec(),
            bounds: bounds.to_vec(),
            models,
            history: Vec::new(),
        })
    }

    /// The models, one per process.
    pub fn models(&self) -> &[OnlineModel] {
        &self.models
    }

    /// The episodes so far.
    pub fn history(&self) -> &[EpisodeRecord] {
        &self.history
    }

    /// Replays logged episodes: adds their samples and re-trains exactly as the loop did, so
    /// that continuing gives the same run as one that was never interrupted. Costs one
    /// re-fit per episode; [`Self::resume_from_checkpoint`] skips the episodes a checkpoint
    /// covers.
    ///
    /// # Errors
    /// Records that do not fit the task's dimensions or do not continue the history; model
    /// errors (the learner then holds the episodes replayed before the failing one).
    pub fn resume(&mut self, records: &[EpisodeRecord]) -> Result<()> {
        let replayed = self.replay(records);
        // The noise scales do not enter training, so setting them once from the history
        // replayed so far is the same as after every episode.
        self.recalibrate()?;
        replayed
    }

    fn replay(&mut self, records: &[EpisodeRecord]) -> Result<()> {
        for r in records {
            self.check_record(self.history.len(), r)?;
            for k in 0..self.bounds.len() {
                let x = DVector::from_row_slice(&r.states[k]);
                let a = DVector::from_row_slice(&r.actions[k]);
                let y = DVector::from_row_slice(&r.states[k + 1]);
                self.learn(k, &x, &a, &y)?;
            }
            self.history.push(r.clone());
        }
        Ok(())
    }

    /// Sets every model's noise scale from the history ([`Calibration::noise_scale`]).
    fn recalibrate(&mut self) -> Result<()> {
        if let Some(c) = self.config.calibration {
            for (n, m) in self.models.iter_mut().enumerate() {
                m.set_noise_scale(c.noise_scale(&self.history, n))?;
            }
        }
        Ok(())
    }

    /// Whether every model can be checkpointed (custom models cannot).
    pub fn can_checkpoint(&self) -> bool {
        !self
            .models
            .iter()
            .any(|m| matches!(m, OnlineModel::Custom(_)))
    }

    /// Saves every model with its whole training state, and the keys of the episodes it
    /// has learnt from, to `path` (atomically; see [`crate::rl::checkpoint`]).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for custom models; serialisation and I/O errors.
    pub fn save_checkpoint(&self, path: impl AsRef<Path>) -> Result<()> {
        checkpoint::save(path.as_ref(), &self.config, &self.history, &self.models)
    }

    /// Resumes a fresh learner from the checkpoint at `path` and the run's log `records`:
    /// takes the checkpoint's models for the episodes it covers and replays only the rest
    /// ([`Self::resume`]), so the result equals [`Self::resume`] of all records, and a run
    /// that was never interrupted, in a time that does not grow with the covered episodes.
    /// Returns the number of episodes taken from the checkpoint.
    ///
    /// # Errors
    /// [`Error::InvalidState`] if the learner has already run episodes, or the
    /// checkpoint was taken with another configuration, other model settings or episodes
    /// other than the log's first ones (the learner is then unchanged, and a caller may fall
    /// back to [`Self::resume`]); [`Error::Serialization`] or [`Error::Malformed`] for an
    /// invalid file; I/O errors;
    /// errors of [`Self::resume`] for the remaining records.
    pub fn resume_from_checkpoint(
        &mut self,
        path: impl AsRef<Path>,
        records: &[EpisodeRecord],
    ) -> Result<usize> {
        if !self.history.is_empty() {
            return Err(Error::state(
                "learner",
                "resume_from_checkpoint needs a learner that has not run or replayed episodes",
            ));
        }
        let loaded = checkpoint::load(path.as_ref(), &self.config, &self.models, records)?;
        let covered = &records[..loaded.covered];
        for (i, r) in covered.iter().enumerate() {
            self.check_record(i, r)?;
        }
        self.models = loaded.models;
        self.history = covered.to_vec();
        self.resume(&records[loaded.covered..])?;
        Ok(loaded.covered)
    }

    /// Checks that `r` is episode `expected` and has the task's numbers of stages.
    fn check_record(&self, expected: usize, r: &EpisodeRecord) -> Result<()> {
        if r.episode != expected {
            return Err(Error::state(
                "log",
                format!("a record is episode {}, expected {expected}", r.episode),
            ));
        }
        crate::error::check_dim("logged states", self.state_dims.len(), r.states.len())?;
        crate::error::check_dim("logged actions", self.bounds.len(), r.actions.len())
    }

    fn learn(
        &mut self,
        k: usize,
        x: &DVector<f64>,
        a: &DVector<f64>,
        y: &DVector<f64>,
    ) -> Result<FitReport> {
        let start = Instant::now();
        let input = DVector::from_iterator(x.len() + a.len(), x.iter().chain(a.iter()).copied());
        self.models[k].add_sample(&input, y)?;
        let mut report = self.models[k].fit()?;
        report.seconds = start.elapsed().as_secs_f64();
        Ok(report)
    }

    /// Past episodes' actions and states from stage `n` on, best return first.
    fn seeds_from_history(&self, n: usize) -> (Vec<crate::ddp::Actions>, Vec<Vec<DVector<f64>>>) {
        let mut best: Vec<&EpisodeRecord> = self.history.iter().collect();
        best.sort_by(|a, b| b.total_reward.total_cmp(&a.total_reward));
        best.truncate(self.config.best_episodes);
        let guesses = best
            .iter()
            .map(|r| {
                r.actions[n..]
                    .iter()
                    .map(|a| DVector::from_row_slice(a))
                    .collect()
            })
            .collect();
        let references = best
            .iter()
            .map(|r| {
                r.states[n + 1..]
                    .iter()
                    .map(|x| DVector::from_row_slice(x))
                    .collect()
            })
            .collect();
        (guesses, references)
    }

    /// Chooses the action of stage `n` from state `x`.
    fn choose(
        &self,
        task: &dyn DecomposedTask,
        planner: &dyn Planner,
        n: usize,
        x: &DVector<f64>,
        seed: u64,
    ) -> Result<(DVector<f64>, Option<crate::ddp::PlanReport>)> {
        let episode = self.history.len();
        if episode < self.config.random_episodes {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
            return Ok((self.bounds[n].sample(&mut rng), None));
        }
        let processes = self
            .models
            .iter()
            .zip(&self.bounds)
            .map(|(m, b)| Process {
                model: m as &dyn ProcessModel,
                bounds: b,
            })
            .collect();
        let rewards = (0..self.state_dims.len()).map(|k| task.reward(k)).collect();
        let chain = Chain::new(&self.state_dims, processes, rewards)?;
        let (guesses, references) = self.seeds_from_history(n);
        let request = PlanRequest::new(n, Gaussian::point(x.clone())?)
            .with_seed(seed)
            .with_guesses(guesses)
            .with_references(references);
        let plan = planner.plan(&chain, &request)?;
        let random = plan.value.is_none();
        Ok((plan.actions[0].clone(), (!random).then_some(plan.report)))
    }

    /// Runs one episode: plan (or act randomly) and execute at every stage, then add the
    /// episode's samples and re-train each process's model. On an error the learner is left
    /// as it was before the episode.
    ///
    /// # Errors
    /// Task, model and planner errors.
    pub fn run_episode(
        &mut self,
        task: &mut dyn DecomposedTask,
        planner: &dyn Planner,
    ) -> Result<EpisodeRecord> {
        let episode = self.history.len();
        let seed = derive_seed(self.config.seed, 2, episode as u64);
        let mut timings = Timings::default();
        let start = Instant::now();
        let mut x = task.reset(seed)?;
        timings.task += start.elapsed().as_secs_f64();
        let n_proc = self.bounds.len();
        let (mut states, mut actions, mut predictions, mut plans) =
            (vec![x.as_slice().to_vec()], vec![], vec![], vec![]);
        for n in 0..n_proc {
            let start = Instant::now();
            let (a, report) = self.choose(task, planner, n, &x, derive_seed(seed, 3, n as u64))?;
            timings.plan += start.elapsed().as_secs_f64();
            predictions.push(self.predict(n, &x, &a)?);
            plans.push(report);
            let start = Instant::now();
            let y = task.execute(&a)?;
            timings.task += start.elapsed().as_secs_f64();
            states.push(y.as_slice().to_vec());
            actions.push(a.as_slice().to_vec());
            x = y;
        }
        // Process n's model is not used again in this episode (later stages plan with the
        // models of n+1 … N−1), so training it right after x_{n+1} or here gives the same
        // run; here, a failed episode leaves the models as they were.
        let mut fits = Vec::with_capacity(n_proc);
        for n in 0..n_proc {
            let (x, a, y) = (&states[n], &actions[n], &states[n + 1]);
            let (x, a, y) = (
                DVector::from_row_slice(x),
                DVector::from_row_slice(a),
                DVector::from_row_slice(y),
            );
            let report = self.learn(n, &x, &a, &y)?;
            timings.train += report.seconds;
            fits.push(report);
        }
        let rewards: Vec<Option<f64>> = (0..=n_proc)
            .map(|k| {
                task.reward(k)
                    .map(|r| r.value(&DVector::from_row_slice(&states[k])))
                    .transpose()
            })
            .collect::<Result<_>>()?;
        let total_reward = rewards[1..].iter().flatten().sum();
        let random = plans.iter().all(|p| p.is_none());
        let record = EpisodeRecord {
            episode,
            seed,
            random,
            states,
            actions,
            predictions,
            rewards,
            total_reward,
            outcome: task.outcome(),
            plans,
            fits,
            timings,
        };
        self.history.push(record.clone());
        self.recalibrate()?;
        Ok(record)
    }

    fn predict(
        &self,
        n: usize,
        x: &DVector<f64>,
        a: &DVector<f64>,
    ) -> Result<Option<PredictionRecord>> {
        let m = &self.models[n];
        if !m.can_predict() {
            return Ok(None);
        }
        let input = DVector::from_iterator(x.len() + a.len(), x.iter().chain(a.iter()).copied());
        let p = m.predict(&Gaussian::point(input)?, false)?;
        Ok(Some(PredictionRecord {
            mean: p.mean.as_slice().to_vec(),
            variance: p.cov.diagonal().as_slice().to_vec(),
            noise_scale: m.noise_scale(),
        }))
    }
}
