//! How the learner plans at a stage: the planning window (to the task's end, or a
//! receding horizon that may run past it), the chain of the window's models and rewards,
//! and the starting guesses (the previous plan shifted, past episodes' actions).

use nalgebra::DVector;
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;

use crate::angles::UnitCircle;
use crate::clipped::Clipped;
use crate::ddp::{Chain, Feedback, PlanRequest, Planner, Process};
use crate::error::Result;
use crate::gaussian::Gaussian;
use crate::model::ProcessModel;
use crate::rl::config::WarmStart;
use crate::rl::exploration::NoveltyBonus;
use crate::rl::learner::OnlineLearner;
use crate::rl::log::EpisodeRecord;
use crate::rl::optimism::{Hallucinated, PaddedReward, hallucinated_bounds};
use crate::rl::scaled::{ScaledReward, return_scale};
use crate::task::{ActionBounds, DecomposedTask, Reward};

/// A process model as the planner sees it within one plan.
type BoxedModel<'a> = Box<dyn ProcessModel + 'a>;

/// The plan being executed within an episode: its first stage, its actions and the
/// feedback law around them (from planners that give one).
#[derive(Debug, Clone)]
pub(crate) struct Current {
    pub(crate) start: usize,
    pub(crate) actions: crate::ddp::Actions,
    pub(crate) feedback: Option<Feedback>,
}

impl OnlineLearner {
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

    /// The previous plan of the episode shifted to stage `n` (chain stage `stage`) and
    /// filled to the chain's end by repeating its last action: rolled out from `x` through
    /// its feedback law when it has one ([`Feedback`]) and the configuration asks for it,
    /// its actions as they were otherwise.
    fn shifted(
        &self,
        current: &Current,
        chain: &Chain<'_>,
        (n, stage): (usize, usize),
        x: &Gaussian,
    ) -> Result<Option<crate::ddp::Actions>> {
        let Some(skip) = n.checked_sub(current.start) else {
            return Ok(None);
        };
        match current
            .feedback
            .as_ref()
            .filter(|_| self.config.warm_start == WarmStart::Feedback)
        {
            Some(law) => law
                .roll_out(chain, stage, x, &current.actions, skip)
                .map(Some),
            None => Ok(Self::shifted_open_loop(current, skip, chain.len() - stage)),
        }
    }

    /// The previous plan's actions from `skip` on, `steps` of them (the last repeated).
    fn shifted_open_loop(
        current: &Current,
        skip: usize,
        steps: usize,
    ) -> Option<crate::ddp::Actions> {
        let mut actions: crate::ddp::Actions = current.actions.iter().skip(skip).cloned().collect();
        let last = actions.last()?.clone();
        while actions.len() < steps {
            actions.push(last.clone());
        }
        actions.truncate(steps);
        Some(actions)
    }

    /// The exploration bonus of each stage `first … end−1` with an action (over the
    /// stage's actions in the history, weighted by `κ G − ρ S` with `scale` the returns'
    /// `S`), holding the task's stage reward; `None` elsewhere or without
    /// [`LearnerConfig::exploration`](crate::rl::LearnerConfig::exploration).
    fn exploration_bonuses<'t>(
        &self,
        task: &'t dyn DecomposedTask,
        (first, end): (usize, usize),
        scale: f64,
    ) -> Result<Vec<Option<NoveltyBonus<'t>>>> {
        let Some(exploration) = self.config.exploration else {
            return Ok((first..end).map(|_| None).collect());
        };
        let returns: Vec<f64> = self.history.iter().map(|r| r.total_reward).collect();
        let weight = exploration.scaled_weight(&returns, scale);
        let mean = returns.iter().sum::<f64>() / returns.len().max(1) as f64;
        let acting = self.bounds.iter().filter(|b| b.dim() > 0).count().max(1);
        let promise = exploration.promise / acting as f64;
        (first..end)
            .map(|k| {
                if self.bounds[k].dim() == 0 {
                    return Ok(None);
                }
                let (tried, values): (Vec<&[f64]>, Vec<f64>) = self
                    .history
                    .iter()
                    .filter_map(|r| {
                        let a = r.actions.get(k).filter(|a| !a.is_empty())?;
                        Some((a.as_slice(), (r.total_reward - mean) / scale))
                    })
                    .unzip();
                let bonus = exploration.bonus(
                    &self.bounds[k],
                    self.state_dims[k],
                    &tried,
                    weight,
                    task.planning_stage_reward(k),
                )?;
                if promise > 0.0 {
                    bonus.with_promise(&values, promise).map(Some)
                } else {
                    Ok(Some(bonus))
                }
            })
            .collect()
    }

    /// The scale `S` the planner divides the rewards by: the spread of the past returns
    /// with [`LearnerConfig::normalize_rewards`](crate::rl::LearnerConfig::normalize_rewards), 1 otherwise.
    fn reward_scale(&self) -> f64 {
        if !self.config.normalize_rewards {
            return 1.0;
        }
        let returns: Vec<f64> = self.history.iter().map(|r| r.total_reward).collect();
        return_scale(&returns)
    }

    /// The models and bounds the planner sees for the processes of `window`: each
    /// process's view, hallucinated ([`Optimism`](crate::rl::Optimism)) where the
    /// configuration asks for it and the model has an epistemic spread, clipped to the
    /// range of its output state ([`Clipped`]) where the task states one and
    /// [`LearnerConfig::clip_to_ranges`](crate::rl::LearnerConfig::clip_to_ranges) is on.
    fn window_models(
        &self,
        task: &dyn DecomposedTask,
        window: &[usize],
    ) -> Result<(Vec<BoxedModel<'_>>, Vec<ActionBounds>)> {
        let mut models: Vec<BoxedModel<'_>> = Vec::with_capacity(window.len());
        let mut bounds = Vec::with_capacity(window.len());
        for &k in window {
            let view = self.models.view(k);
            let model = &self.models.models()[self.models.model_of(k)];
            let seen: BoxedModel<'_> = match self.config.optimism {
                Some(o) if model.epistemic().is_some() => {
                    bounds.push(hallucinated_bounds(&self.bounds[k], view.output_dim())?);
                    let shortcut = self.models.view_shortcut(k);
                    let optimistic = Hallucinated {
                        view,
                        model,
                        beta: o.beta,
                        shortcut,
                    };
                    // The shift moves a projected angle off the circle: project again.
                    match self.models.angles_of(k) {
                        [] => Box::new(optimistic),
                        angles => Box::new(UnitCircle::new(optimistic, angles)?),
                    }
                }
                _ => {
                    bounds.push(self.bounds[k].clone());
                    Box::new(view)
                }
            };
            let range = self.config.clip_to_ranges.then(|| task.state_range(k + 1));
            models.push(match range.flatten() {
                Some(range) => Box::new(Clipped::new(seen, range)?),
                None => seen,
            });
        }
        Ok((models, bounds))
    }

    /// Plans from stage `n` in state `x`: the plan from `n` on (only `a_n` in a random
    /// episode) and the planner's report (`None` for random actions).
    pub(crate) fn choose(
        &self,
        task: &dyn DecomposedTask,
        planner: &dyn Planner,
        n: usize,
        x: &DVector<f64>,
        seed: u64,
        current: Option<&Current>,
    ) -> Result<(Current, Option<crate::ddp::PlanReport>)> {
        if self.history.len() < self.config.random_episodes {
            return Ok((self.random_choice(n, seed), None));
        }
        let (first, end) = self.window_span(n);
        let n_proc = self.bounds.len();
        let window: Vec<usize> = (first..end).map(|k| k.min(n_proc - 1)).collect();
        let (models, bounds) = self.window_models(task, &window)?;
        let processes = models
            .iter()
            .zip(&bounds)
            .map(|(m, b)| Process {
                model: m.as_ref() as &dyn ProcessModel,
                bounds: b,
            })
            .collect();
        let scale = self.reward_scale();
        let state_rewards = self.state_rewards(task, (first, end), 1.0 / scale);
        let bonuses = self.exploration_bonuses(task, (first, end), scale)?;
        let padded = self.padded_stage_rewards(task, &window, &bounds);
        let stage_rewards = stage_rewards(task, &window, &bonuses, &padded, 1.0 / scale);
        let dims: Vec<usize> = (first..=end)
            .map(|k| self.state_dims[k.min(n_proc)])
            .collect();
        let rewards = state_rewards
            .iter()
            .map(|r| r.as_ref().map(|r| r as &dyn Reward))
            .collect();
        let mut chain = Chain::new(&dims, processes, rewards)?;
        if self.config.mean_propagation {
            chain = chain.with_mean_propagation();
        }
        for (i, reward) in stage_rewards.iter().enumerate() {
            if let Some(r) = reward {
                chain = chain.with_stage_reward(i, r)?;
            }
        }
        let request = self.plan_request(&chain, (n, first, end), &bounds, x, seed, current)?;
        let plan = planner.plan(&chain, &request)?;
        let random = plan.value.is_none();
        let chosen = Current {
            start: n,
            actions: plan.actions,
            feedback: plan.feedback,
        };
        Ok((chosen, (!random).then_some(plan.report)))
    }

    /// A random episode's action at stage `n`.
    fn random_choice(&self, n: usize, seed: u64) -> Current {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        Current {
            start: n,
            actions: vec![self.bounds[n].sample(&mut rng)],
            feedback: None,
        }
    }

    /// The stages `first..end` a plan from stage `n` covers: from 0 without a horizon (the
    /// paper's loop), from `n` with one; past the end (`plan_past_end`) stages repeat the
    /// last process.
    fn window_span(&self, n: usize) -> (usize, usize) {
        let n_proc = self.bounds.len();
        match self.config.horizon {
            Some(h) if self.config.plan_past_end => (n, n + h),
            Some(h) => (n, (n + h).min(n_proc)),
            None => (0, n_proc),
        }
    }

    /// The planner's rewards on the window's states `first..=end`, times `factor`; the last
    /// state's reward (a terminal one) stays on the window's last state.
    fn state_rewards<'t>(
        &self,
        task: &'t dyn DecomposedTask,
        (first, end): (usize, usize),
        factor: f64,
    ) -> Vec<Option<ScaledReward<'t>>> {
        let n_proc = self.bounds.len();
        (first..=end)
            .map(|k| match k {
                k if k == end && end >= n_proc => {
                    task.planning_reward(n_proc).map(|r| scaled(r, factor))
                }
                k if k < n_proc => task.planning_reward(k).map(|r| scaled(r, factor)),
                _ => None,
            })
            .collect()
    }

    /// The task's stage rewards padded to the hallucinated inputs of an optimistic window
    /// (`None` where a stage has none or no hallucinated inputs).
    fn padded_stage_rewards<'t>(
        &self,
        task: &'t dyn DecomposedTask,
        window: &[usize],
        bounds: &[ActionBounds],
    ) -> Vec<Option<PaddedReward<'t>>> {
        window
            .iter()
            .zip(bounds)
            .map(|(&k, b)| {
                let extra = b.dim() - self.bounds[k].dim();
                task.planning_stage_reward(k)
                    .filter(|_| extra > 0)
                    .map(|inner| PaddedReward { inner, extra })
            })
            .collect()
    }

    /// The request from stage `n` of the window `first..end`: the past episodes' actions
    /// and states as guesses and references, and the current plan shifted by one ahead of
    /// them (`warm_start`).
    fn plan_request(
        &self,
        chain: &Chain<'_>,
        (n, first, end): (usize, usize, usize),
        bounds: &[ActionBounds],
        x: &DVector<f64>,
        seed: u64,
        current: Option<&Current>,
    ) -> Result<PlanRequest> {
        let (mut guesses, references) = self.seeds_from_history(n, end);
        // Past episodes' actions cover stages n… (the window's from n − first on); a
        // hallucinated stage's guess is the action with η = 0.
        for guess in &mut guesses {
            for (a, b) in guess.iter_mut().zip(&bounds[n - first..]) {
                *a = a.clone().resize_vertically(b.dim(), 0.0);
            }
        }
        let start = Gaussian::point(x.clone())?;
        if self.config.warm_start != WarmStart::Off
            && let Some(c) = current
            && let Some(shifted) = self.shifted(c, chain, (n, n - first), &start)?
        {
            guesses.insert(0, shifted);
        }
        Ok(PlanRequest::new(n - first, start)
            .with_seed(seed)
            .with_guesses(guesses)
            .with_references(references))
    }
}

/// The window's stage rewards, times `factor`: the exploration bonus where there is one
/// (it holds the task's stage reward), else the padded or the plain stage reward.
fn stage_rewards<'r>(
    task: &'r dyn DecomposedTask,
    window: &[usize],
    bonuses: &'r [Option<NoveltyBonus<'r>>],
    padded: &'r [Option<PaddedReward<'r>>],
    factor: f64,
) -> Vec<Option<ScaledReward<'r>>> {
    bonuses
        .iter()
        .zip(padded)
        .enumerate()
        .map(|(i, (bonus, pad))| match (bonus, pad) {
            (Some(b), _) => Some(scaled(b, factor)),
            (None, Some(p)) => Some(scaled(p, factor)),
            (None, None) => task
                .planning_stage_reward(window[i])
                .map(|r| scaled(r, factor)),
        })
        .collect()
}

/// `inner` multiplied by `factor` (the planner's reward in units of the returns' scale).
fn scaled(inner: &dyn Reward, factor: f64) -> ScaledReward<'_> {
    ScaledReward { inner, factor }
}
