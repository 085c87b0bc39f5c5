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
use crate::model::ProcessModel;
use crate::rl::calibration::Calibration;
use crate::rl::checkpoint;
use crate::rl::log::{EpisodeRecord, PredictionRecord, Timings};
use crate::rl::model::{ModelKind, OnlineModel};
use crate::rl::models::{self, ModelSet};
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
    /// The planning horizon in stages: each plan covers `a_n … a_{min(n+H, N)−1}`
    /// (receding-horizon control of a long or time-stepped task); `None` plans to the end
    /// of the task (the paper's loop).
    #[serde(default)]
    pub horizon: Option<usize>,
    /// Re-plan every this many stages and execute the plan's next actions in between
    /// (1: re-plan at every stage, the paper's loop).
    #[serde(default = "one")]
    pub replan_every: usize,
    /// Seed each plan with the episode's previous plan shifted to the current stage (its
    /// last action repeated to fill the horizon), before the past episodes' actions.
    #[serde(default)]
    pub warm_start: bool,
    /// Train each model on the change of the state, `x_{n+1} − x_n`, and predict
    /// `x_n + Δ` ([`StateChange`](crate::StateChange)); needs equal dimensions of
    /// consecutive states.
    #[serde(default)]
    pub predict_change: bool,
    /// Keep the horizon's length near the end of the episode: the stages past the last
    /// repeat the last process (its model, bounds and stage reward) and the reward on the
    /// last state moves to the window's end, so a controller does not give up what it
    /// holds because the episode is about to end. For tasks whose processes share one
    /// model (time-stepped ones); needs a horizon.
    #[serde(default)]
    pub plan_past_end: bool,
}

fn one() -> usize {
    1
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
            horizon: None,
            replan_every: 1,
            warm_start: false,
            predict_change: false,
            plan_past_end: false,
        }
    }

    /// Receding-horizon control of a time-stepped task ([`crate::task::Stepwise`]): plans
    /// over `horizon` steps (also near the episode's end, [`Self::plan_past_end`])
    /// warm-started from the previous plan, re-planning every
    /// `replan_every` steps, one model of the state change shared by all steps, calibrated
    /// error bars, `random_episodes` episodes of random actions first and no past
    /// episodes' actions as guesses (their states differ from step to step).
    pub fn receding_horizon(horizon: usize, replan_every: usize, random_episodes: usize) -> Self {
        LearnerConfig {
            random_episodes,
            best_episodes: 0,
            horizon: Some(horizon),
            replan_every,
            warm_start: true,
            predict_change: true,
            plan_past_end: true,
            ..LearnerConfig::default()
        }
    }

    /// Checks the settings.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for invalid calibration settings.
    pub fn validate(&self) -> Result<()> {
        if self.horizon == Some(0) {
            return Err(Error::invalid("horizon", "must be at least 1 stage"));
        }
        if self.plan_past_end && self.horizon.is_none() {
            return Err(Error::invalid(
                "plan_past_end",
                "needs a horizon (plans without one end with the task)",
            ));
        }
        if self.replan_every == 0 {
            return Err(Error::invalid("replan_every", "must be at least 1"));
        }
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

/// The on-line learner: a model per process (or one shared by the processes of the same
/// [`DecomposedTask::model_index`]), trained after every episode, and a planner that
/// chooses each action from the current models (receding horizon).
pub struct OnlineLearner {
    config: LearnerConfig,
    state_dims: Vec<usize>,
    bounds: Vec<ActionBounds>,
    models: ModelSet,
    history: Vec<EpisodeRecord>,
}

/// The plan being executed within an episode: its first stage and its actions.
struct Current {
    start: usize,
    actions: crate::ddp::Actions,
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
        let (model_of, count) = models::model_indices(task)?;
        let models = (0..count)
            .map(|m| {
                let k = model_of
                    .iter()
                    .position(|&i| i == m)
                    .expect("every index is used");
                let seed = derive_seed(config.seed, 1, m as u64);
                kind.build(state_dims[k] + bounds[k].dim(), state_dims[k + 1], seed)
            })
            .collect::<Result<Vec<_>>>()?;
        Self::with_models(task, models, config)
    }

    /// A learner with models given by the caller (e.g. [`OnlineModel::Custom`]), one per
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
            models: ModelSet::new(task, models, config.predict_change)?,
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
            self.models.learn_episode(&r.states, &r.actions)?;
            self.history.push(r.clone());
        }
        Ok(())
    }

    /// Sets every model's noise scale from the history ([`Calibration::noise_scale_of`],
    /// over the processes each model learns).
    fn recalibrate(&mut self) -> Result<()> {
        let scales = self.noise_scales();
        self.set_noise_scales(scales)
    }

    /// Every model's noise scale after the history, without calibration `None`.
    fn noise_scales(&self) -> Option<Vec<f64>> {
        let c = self.config.calibration?;
        let models = self.models.models().len();
        Some(
            (0..models)
                .map(|m| c.noise_scale_of(&self.history, &self.models.processes_of(m)))
                .collect(),
        )
    }

    fn set_noise_scales(&mut self, scales: Option<Vec<f64>>) -> Result<()> {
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

    /// Whether every model can be checkpointed (custom models cannot).
    pub fn can_checkpoint(&self) -> bool {
        !self
            .models
            .models()
            .iter()
            .any(|m| matches!(m, OnlineModel::Custom(_)))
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
        let loaded = checkpoint::load(path.as_ref(), &self.config, self.models.models(), records)?;
        let covered = &records[..loaded.covered];
        for (i, r) in covered.iter().enumerate() {
            self.check_record(i, r)?;
        }
        self.models.replace(loaded.models);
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
        // An episode that ended early has fewer stages.
        let stages = r.actions.len();
        if stages > self.bounds.len() || r.states.len() != stages + 1 {
            return Err(Error::state(
                "log",
                format!(
                    "episode {} has {} states and {stages} actions; the task has {} stages",
                    r.episode,
                    r.states.len(),
                    self.bounds.len()
                ),
            ));
        }
        for (k, x) in r.states.iter().enumerate() {
            crate::error::check_dim(&format!("logged state {k}"), self.state_dims[k], x.len())?;
        }
        for (k, a) in r.actions.iter().enumerate() {
            crate::error::check_dim(&format!("logged action {k}"), self.bounds[k].dim(), a.len())?;
        }
        Ok(())
    }

    /// Past episodes' actions and states over stages `n … end−1`, best return first
    /// (episodes that ended before `end` are skipped).
    fn seeds_from_history(
        &self,
        n: usize,
        end: usize,
    ) -> (Vec<crate::ddp::Actions>, Vec<Vec<DVector<f64>>>) {
        let mut best: Vec<&EpisodeRecord> = self
            .history
            .iter()
            .filter(|r| r.actions.len() >= end)
            .collect();
        best.sort_by(|a, b| b.total_reward.total_cmp(&a.total_reward));
        best.truncate(self.config.best_episodes);
        let rows = |v: &[Vec<f64>]| v.iter().map(|a| DVector::from_row_slice(a)).collect();
        let guesses = best.iter().map(|r| rows(&r.actions[n..end])).collect();
        let references = best.iter().map(|r| rows(&r.states[n + 1..=end])).collect();
        (guesses, references)
    }

    /// The previous plan of the episode shifted to stage `n` and filled to `end` by
    /// repeating its last action.
    fn shifted(current: &Current, n: usize, end: usize) -> Option<crate::ddp::Actions> {
        let skip = n.checked_sub(current.start)?;
        let mut actions: crate::ddp::Actions = current.actions.iter().skip(skip).cloned().collect();
        let last = actions.last()?.clone();
        while actions.len() < end - n {
            actions.push(last.clone());
        }
        actions.truncate(end - n);
        Some(actions)
    }

    /// Plans from stage `n` in state `x`: the actions from `n` on (only `a_n` in a random
    /// episode) and the planner's report (`None` for random actions).
    fn choose(
        &self,
        task: &dyn DecomposedTask,
        planner: &dyn Planner,
        n: usize,
        x: &DVector<f64>,
        seed: u64,
        current: Option<&Current>,
    ) -> Result<(crate::ddp::Actions, Option<crate::ddp::PlanReport>)> {
        let episode = self.history.len();
        if episode < self.config.random_episodes {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
            return Ok((vec![self.bounds[n].sample(&mut rng)], None));
        }
        let n_proc = self.bounds.len();
        // The chain starts at stage 0 without a horizon (the paper's loop), at `n` with one.
        // Past the end (`plan_past_end`), stages repeat the last process.
        let (first, end) = match self.config.horizon {
            Some(h) if self.config.plan_past_end => (n, n + h),
            Some(h) => (n, (n + h).min(n_proc)),
            None => (0, n_proc),
        };
        let process = |k: usize| k.min(n_proc - 1);
        let views: Vec<_> = (first..end).map(|k| self.models.view(process(k))).collect();
        let processes = views
            .iter()
            .zip(first..end)
            .map(|(m, k)| Process {
                model: m as &dyn ProcessModel,
                bounds: &self.bounds[process(k)],
            })
            .collect();
        // The last state's reward (a terminal one) stays on the window's last state.
        let rewards = (first..=end)
            .map(|k| match k {
                k if k == end && end >= n_proc => task.reward(n_proc),
                k if k < n_proc => task.reward(k),
                _ => None,
            })
            .collect();
        let dims: Vec<usize> = (first..=end)
            .map(|k| self.state_dims[k.min(n_proc)])
            .collect();
        let mut chain = Chain::new(&dims, processes, rewards)?;
        for k in first..end {
            if let Some(r) = task.stage_reward(process(k)) {
                chain = chain.with_stage_reward(k - first, r)?;
            }
        }
        let (mut guesses, references) = self.seeds_from_history(n, end);
        if self.config.warm_start {
            if let Some(shifted) = current.and_then(|c| Self::shifted(c, n, end)) {
                guesses.insert(0, shifted);
            }
        }
        let request = PlanRequest::new(n - first, Gaussian::point(x.clone())?)
            .with_seed(seed)
            .with_guesses(guesses)
            .with_references(references);
        let plan = planner.plan(&chain, &request)?;
        let random = plan.value.is_none();
        Ok((plan.actions, (!random).then_some(plan.report)))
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
        let episode = self.history.len();
        let seed = derive_seed(self.config.seed, 2, episode as u64);
        let mut timings = Timings::default();
        let start = Instant::now();
        let mut x = task.reset(seed)?;
        timings.task += start.elapsed().as_secs_f64();
        let n_proc = self.bounds.len();
        let (mut states, mut actions, mut predictions, mut plans) =
            (vec![x.as_slice().to_vec()], vec![], vec![], vec![]);
        let mut current: Option<Current> = None;
        for n in 0..n_proc {
            let start = Instant::now();
            let held = current.as_ref().and_then(|c| {
                let due = (n - c.start) % self.config.replan_every == 0;
                (!due)
                    .then(|| c.actions.get(n - c.start).cloned())
                    .flatten()
            });
            let a = match held {
                Some(a) => {
                    plans.push(None);
                    a
                }
                None => {
                    let plan_seed = derive_seed(seed, 3, n as u64);
                    let (planned, report) =
                        self.choose(task, planner, n, &x, plan_seed, current.as_ref())?;
                    plans.push(report);
                    let a = planned[0].clone();
                    current = Some(Current {
                        start: n,
                        actions: planned,
                    });
                    a
                }
            };
            timings.plan += start.elapsed().as_secs_f64();
            predictions.push(self.predict(n, &x, &a)?);
            let start = Instant::now();
            let y = task.execute(&a)?;
            timings.task += start.elapsed().as_secs_f64();
            states.push(y.as_slice().to_vec());
            actions.push(a.as_slice().to_vec());
            x = y;
            if task.ended() {
                break;
            }
        }
        let (rewards, stage_rewards) = self.episode_rewards(task, &states, &actions)?;
        let total_reward = rewards[1..].iter().flatten().sum::<f64>()
            + stage_rewards.iter().flatten().sum::<f64>();
        let random = plans.iter().all(|p| p.is_none());
        let mut record = EpisodeRecord {
            episode,
            seed,
            random,
            states,
            actions,
            predictions,
            rewards,
            stage_rewards,
            total_reward,
            outcome: task.outcome(),
            plans,
            fits: Vec::new(),
            timings,
        };
        // Training after the episode, all or nothing, leaves the models as they were if
        // anything failed; the noise scales depend on the records only.
        self.history.push(record.clone());
        let scales = self.noise_scales();
        self.history.pop();
        record.fits = self.models.learn_episode(&record.states, &record.actions)?;
        record.timings.train = record.fits.iter().map(|f| f.seconds).sum();
        self.history.push(record.clone());
        self.set_noise_scales(scales)?;
        Ok(record)
    }

    /// The rewards on the states `x_0 … x_m` and the stage rewards of `0 … m−1` of an
    /// episode of `m` stages.
    fn episode_rewards(
        &self,
        task: &dyn DecomposedTask,
        states: &[Vec<f64>],
        actions: &[Vec<f64>],
    ) -> Result<(Vec<Option<f64>>, Vec<Option<f64>>)> {
        let rewards = (0..states.len())
            .map(|k| {
                task.reward(k)
                    .map(|r| r.value(&DVector::from_row_slice(&states[k])))
                    .transpose()
            })
            .collect::<Result<_>>()?;
        let stage_rewards = (0..actions.len())
            .map(|k| {
                task.stage_reward(k)
                    .map(|r| {
                        let (x, a) = (&states[k], &actions[k]);
                        r.value(&DVector::from_iterator(
                            x.len() + a.len(),
                            x.iter().chain(a).copied(),
                        ))
                    })
                    .transpose()
            })
            .collect::<Result<_>>()?;
        Ok((rewards, stage_rewards))
    }

    fn predict(
        &self,
        n: usize,
        x: &DVector<f64>,
        a: &DVector<f64>,
    ) -> Result<Option<PredictionRecord>> {
        let m = self.models.view(n);
        if !m.can_predict() {
            return Ok(None);
        }
        let input = DVector::from_iterator(x.len() + a.len(), x.iter().chain(a.iter()).copied());
        let p = m.predict(&Gaussian::point(input)?, false)?;
        Ok(Some(PredictionRecord {
            mean: p.mean.as_slice().to_vec(),
            variance: p.cov.diagonal().as_slice().to_vec(),
            noise_scale: self.models.models()[self.models.model_of(n)].noise_scale(),
        }))
    }
}
