//! [`LearnerConfig`]: the settings of the on-line loop — the paper's (Section IV), the
//! calibrated default, and receding-horizon control of time-stepped tasks
//! (docs/control.md).

use serde::{Deserialize, Serialize};

use crate::check::at_least;
use crate::error::{Error, Result};
use crate::rl::calibration::Calibration;
use crate::rl::exploration::Exploration;
use crate::rl::optimism::Optimism;

/// How a re-plan starts from the episode's previous plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(from = "WarmStartRepr")]
pub enum WarmStart {
    /// From the past episodes' actions and random guesses only (the paper's loop).
    #[default]
    Off,
    /// From the previous plan shifted to the current stage, its last action repeated to
    /// fill the horizon.
    Shifted,
    /// From the previous plan rolled out from the state reached through its feedback law
    /// when the planner gave one (iLQR's with
    /// [`IlqrConfig::feedback_law`](crate::ddp::IlqrConfig::feedback_law),
    /// [`Feedback`](crate::ddp::Feedback)), else shifted.
    Feedback,
}

/// [`WarmStart`] as written, or as the `true`/`false` of settings saved before it had a
/// feedback variant.
#[derive(Deserialize)]
#[serde(untagged)]
enum WarmStartRepr {
    Flag(bool),
    Named(WarmStartName),
}

#[derive(Deserialize)]
enum WarmStartName {
    Off,
    Shifted,
    Feedback,
}

impl From<WarmStartRepr> for WarmStart {
    fn from(r: WarmStartRepr) -> Self {
        match r {
            WarmStartRepr::Flag(false) | WarmStartRepr::Named(WarmStartName::Off) => WarmStart::Off,
            WarmStartRepr::Flag(true) | WarmStartRepr::Named(WarmStartName::Shifted) => {
                WarmStart::Shifted
            }
            WarmStartRepr::Named(WarmStartName::Feedback) => WarmStart::Feedback,
        }
    }
}

/// Settings of the loop.
///
/// Three presets: [`LearnerConfig::paper`], the authors' loop (to reproduce Section IV);
/// [`Default`], the same with the models' error bars calibrated on-line against the run's
/// one-step checks (the default learner); and [`LearnerConfig::receding_horizon`],
/// for time-stepped control (docs/control.md).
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
    /// Whether and how each plan starts from the episode's previous plan, before the past
    /// episodes' actions.
    #[serde(default)]
    pub warm_start: WarmStart,
    /// Train each model on the change of the state, `x_{n+1} − x_n`, and predict
    /// `x_n + Δ` ([`StateChange`](crate::StateChange)); needs equal dimensions of
    /// consecutive states.
    #[serde(default)]
    pub predict_change: bool,
    /// Keep the angles a task's states hold as `(cos θ, sin θ)` pairs
    /// ([`DecomposedTask::angles`](crate::task::DecomposedTask::angles)) on the unit
    /// circle in every prediction ([`UnitCircle`](crate::UnitCircle)).
    #[serde(default)]
    pub project_angles: bool,
    /// Keep the horizon's length near the end of the episode: the stages past the last
    /// repeat the last process (its model, bounds and stage reward) and the reward on the
    /// last state moves to the window's end, so a controller does not give up what it
    /// holds because the episode is about to end. For tasks whose processes share one
    /// model (time-stepped ones); needs a horizon.
    #[serde(default)]
    pub plan_past_end: bool,
    /// Plan on the models' means only ([`Chain::with_mean_propagation`](crate::ddp::Chain::with_mean_propagation),
    /// certainty equivalence): much faster through the networks, for the `Sum` criterion.
    #[serde(default)]
    pub mean_propagation: bool,
    /// Re-fit the models every this many stages within an episode (on the transitions so
    /// far), not only after it: a time-stepped task's model improves while the episode
    /// runs. `None`: after each episode (the paper's loop).
    #[serde(default)]
    pub refit_every: Option<usize>,
    /// An optimism bonus for actions unlike the ones each stage has tried
    /// ([`Exploration`]; paper: none). For decomposed tasks planned to their end.
    #[serde(default)]
    pub exploration: Option<Exploration>,
    /// Optimism over what the models do not know ([`Optimism`], hallucinated control):
    /// for models with an epistemic spread ([`ModelKind::Ensemble`](crate::rl::ModelKind::Ensemble)),
    /// under any horizon. Not together with [`Self::exploration`].
    #[serde(default)]
    pub optimism: Option<Optimism>,
    /// Plan on the rewards divided by the spread of the past returns
    /// ([`return_scale`](crate::rl::return_scale)), so that the planners' tolerances, the
    /// reference states' pull and the exploration's caution are in the returns' units and
    /// a task's rewards may be in any (paper: off). The plans' values in the episode log
    /// are in those units too.
    #[serde(default)]
    pub normalize_rewards: bool,
    /// Clip each predicted state to the range the task states for it
    /// ([`DecomposedTask::state_range`](crate::task::DecomposedTask::state_range), e.g.
    /// amounts that cannot be negative) before the planner rates it
    /// ([`Clipped`](crate::Clipped)); off in every preset. On the pouring task it cost
    /// more than it gave: the outcome's rating is bounded, but fewer trials settled at the
    /// optimum by episode 40 (docs/pouring.md).
    #[serde(default)]
    pub clip_to_ranges: bool,
}

fn one() -> usize {
    1
}

impl Default for LearnerConfig {
    /// The paper's loop with calibrated error bars ([`Calibration::default`]) and the
    /// exploration bonus ([`Exploration::default`], for tasks whose best return is 0).
    fn default() -> Self {
        LearnerConfig {
            calibration: Some(Calibration::default()),
            exploration: Some(Exploration::default()),
            normalize_rewards: true,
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
            warm_start: WarmStart::Off,
            predict_change: false,
            project_angles: false,
            plan_past_end: false,
            mean_propagation: false,
            refit_every: None,
            exploration: None,
            optimism: None,
            normalize_rewards: false,
            clip_to_ranges: false,
        }
    }

    /// Receding-horizon control of a time-stepped task ([`crate::task::Stepwise`]): plans
    /// over `horizon` steps (also near the episode's end, [`Self::plan_past_end`])
    /// warm-started from the previous plan, re-planning at every step
    /// ([`Self::replan_every`]), one model of the state change shared by all steps, its
    /// angles kept on the unit circle, calibrated error bars, one episode of random actions
    /// first ([`Self::random_episodes`]), no past episodes' actions as guesses (their states
    /// differ from step to step) and no exploration bonus (a step's actions are not
    /// comparable across states). Change the rest by name:
    /// `LearnerConfig { replan_every: 4, ..LearnerConfig::receding_horizon(80) }`.
    pub fn receding_horizon(horizon: usize) -> Self {
        LearnerConfig {
            random_episodes: 1,
            best_episodes: 0,
            horizon: Some(horizon),
            replan_every: 1,
            warm_start: WarmStart::Shifted,
            predict_change: true,
            project_angles: true,
            plan_past_end: true,
            exploration: None,
            normalize_rewards: false,
            ..LearnerConfig::default()
        }
    }

    /// Checks the settings.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for invalid calibration or exploration settings, and
    /// for exploration with a horizon.
    pub fn validate(&self) -> Result<()> {
        if let Some(h) = self.horizon {
            at_least("horizon", h, 1)?;
        }
        if self.plan_past_end && self.horizon.is_none() {
            return Err(Error::invalid(
                "plan_past_end",
                "needs a horizon (plans without one end with the task)",
            ));
        }
        if let Some(r) = self.refit_every {
            at_least("refit_every", r, 1)?;
        }
        at_least("replan_every", self.replan_every, 1)?;
        if let Some(o) = &self.optimism {
            o.validate()?;
            if self.exploration.is_some() {
                return Err(Error::invalid(
                    "optimism",
                    "and the exploration bonus are two ways to explore: choose one",
                ));
            }
        }
        if let Some(e) = &self.exploration {
            if self.horizon.is_some() {
                return Err(Error::invalid(
                    "exploration",
                    "is for decomposed tasks planned to their end (no horizon): a time-stepped \
                     task's actions are not comparable across steps",
                ));
            }
            e.validate()?;
        }
        self.calibration
            .as_ref()
            .map_or(Ok(()), Calibration::validate)
    }
}
