//! One episode of the on-line loop: plan (or hold the plan's next action), execute, log
//! the one-step prediction, re-fit within the episode when asked, and after it the rewards,
//! the fit and the calibration (Section IV; docs/control.md for time-stepped tasks).

use std::time::Instant;

use nalgebra::DVector;

use crate::ddp::Planner;
use crate::error::Result;
use crate::gaussian::Gaussian;
use crate::model::{FitReport, ProcessModel};
use crate::rl::learner::{OnlineLearner, Rewards, derive_seed};
use crate::rl::log::{EpisodeRecord, PredictionRecord, Timings, stage_input};
use crate::rl::planning::Current;
use crate::task::DecomposedTask;

/// What the stages of one episode produced, before its rewards and the fit.
struct Stages {
    states: Vec<Vec<f64>>,
    actions: Vec<Vec<f64>>,
    predictions: Vec<Option<PredictionRecord>>,
    plans: Vec<Option<crate::ddp::PlanReport>>,
    /// The fits made within the episode (`LearnerConfig::refit_every`).
    fits: Vec<FitReport>,
    /// The transitions those fits have learned.
    learned: usize,
}

impl OnlineLearner {
    pub(crate) fn episode(
        &mut self,
        task: &mut dyn DecomposedTask,
        planner: &dyn Planner,
    ) -> Result<EpisodeRecord> {
        let episode = self.history.len();
        let seed = derive_seed(self.config.seed, 2, episode as u64);
        let mut timings = Timings::default();
        let start = Instant::now();
        let x = task.reset(seed)?;
        timings.task += start.elapsed().as_secs_f64();
        let stages = self.run_stages(task, planner, seed, x, &mut timings)?;
        let (rewards, stage_rewards) =
            self.episode_rewards(task, &stages.states, &stages.actions)?;
        let total_reward = rewards[1..].iter().flatten().sum::<f64>()
            + stage_rewards.iter().flatten().sum::<f64>();
        let random = stages.plans.iter().all(|p| p.is_none());
        let record = EpisodeRecord {
            episode,
            seed,
            random,
            states: stages.states,
            actions: stages.actions,
            predictions: stages.predictions,
            rewards,
            stage_rewards,
            total_reward,
            outcome: task.outcome(),
            plans: stages.plans,
            fits: Vec::new(),
            timings,
        };
        self.learn_episode(record, stages.fits, stages.learned)
    }

    /// The stages of an episode from its first state `x`: at each, the plan's next action
    /// (held between re-plans) or a new plan, its one-step prediction, the task's step, and
    /// the fits within the episode.
    fn run_stages(
        &mut self,
        task: &mut dyn DecomposedTask,
        planner: &dyn Planner,
        seed: u64,
        mut x: DVector<f64>,
        timings: &mut Timings,
    ) -> Result<Stages> {
        let mut run = Stages {
            states: vec![x.as_slice().to_vec()],
            actions: vec![],
            predictions: vec![],
            plans: vec![],
            fits: vec![],
            learned: 0,
        };
        let mut current: Option<Current> = None;
        for n in 0..self.bounds.len() {
            let start = Instant::now();
            let held = current.as_ref().and_then(|c| {
                let due = (n - c.start) % self.config.replan_every == 0;
                (!due)
                    .then(|| c.actions.get(n - c.start).cloned())
                    .flatten()
            });
            let a = match held {
                Some(a) => {
                    run.plans.push(None);
                    a
                }
                None => {
                    let plan_seed = derive_seed(seed, 3, n as u64);
                    let (planned, report) =
                        self.choose(task, planner, n, &x, plan_seed, current.as_ref())?;
                    run.plans.push(report);
                    let a = planned.actions[0].clone();
                    current = Some(planned);
                    a
                }
            };
            // A plan's hallucinated inputs (optimism) are not executed.
            let a = a.rows(0, self.bounds[n].dim()).into_owned();
            timings.plan += start.elapsed().as_secs_f64();
            run.predictions.push(self.predict(n, &x, &a)?);
            let start = Instant::now();
            let y = task.execute(&a)?;
            timings.task += start.elapsed().as_secs_f64();
            run.states.push(y.as_slice().to_vec());
            run.actions.push(a.as_slice().to_vec());
            x = y;
            if task.ended() {
                break;
            }
            let steps = run.actions.len();
            if self
                .config
                .refit_every
                .is_some_and(|k| steps.is_multiple_of(k))
            {
                let fits =
                    self.models
                        .learn_steps(&run.states, &run.actions, run.learned..steps)?;
                run.fits.extend(fits);
                run.learned = steps;
            }
        }
        Ok(run)
    }

    /// Trains the models on the episode `record` (the transitions after the first `learned`,
    /// after the fits `fits` made within it), all or nothing: anything failing leaves the
    /// models and the history as they were. The noise scales depend on the records only; the
    /// record is in the history while they are computed.
    fn learn_episode(
        &mut self,
        record: EpisodeRecord,
        mut fits: Vec<FitReport>,
        learned: usize,
    ) -> Result<EpisodeRecord> {
        self.history.push(record);
        let scales = self.noise_scales();
        let r = self.history.last().expect("pushed above");
        let learnt = match self.config.refit_every {
            Some(_) => {
                let rest = learned..r.actions.len();
                self.models
                    .learn_steps(&r.states, &r.actions, rest)
                    .map(|more| {
                        fits.extend(more);
                        fits
                    })
            }
            None => self.models.learn_episode(&r.states, &r.actions, None),
        };
        let record = self.history.last_mut().expect("pushed above");
        match learnt {
            Ok(fits) => {
                record.timings.train = fits.iter().map(|f| f.seconds).sum();
                record.fits = fits;
            }
            Err(e) => {
                self.history.pop();
                return Err(e);
            }
        }
        let record = record.clone();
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
    ) -> Result<(Rewards, Rewards)> {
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
                    .map(|r| r.value(&stage_input(&states[k], &actions[k])))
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
        let input = stage_input(x.as_slice(), a.as_slice());
        let model = &self.models.models()[self.models.model_of(n)];
        let epistemic_variance = model
            .epistemic()
            .map(|e| e.epistemic_point(&input, false))
            .transpose()?
            .map(|e| e.std.iter().map(|s| s * s).collect());
        let expected = crate::model::contract::Expected {
            process: n,
            input_dim: input.len(),
            output_dim: self.state_dims[n + 1],
            with_jacobian: false,
        };
        let p = m.predict(&Gaussian::point(input)?, false)?;
        expected.prediction(&p)?;
        Ok(Some(PredictionRecord {
            mean: p.mean.as_slice().to_vec(),
            variance: p.cov.diagonal().as_slice().to_vec(),
            noise_scale: model.noise_scale(),
            epistemic_variance,
        }))
    }
}
