//! The settings of [`DdpPlanner`](crate::ddp::DdpPlanner), the paper's planner
//! (docs/method.md §7): the criterion, the step rule (the authors' normalised steps or a
//! backtracking line search), how the gradient is taken (the mean path or the total
//! derivative), the phases and their jumps, the multi-criteria scheme; validated in one
//! place ([`DdpConfig::validate`]).

use serde::{Deserialize, Serialize};

use crate::check::{Interval, UNIT_OPEN, at_least, in_range, non_negative, positive};
use crate::ddp::criterion::Criterion;
use crate::error::Result;

/// The jump scales [`DdpConfig::validate`] accepts: `[0, 10]` ranges (a scale of 1e308
/// overflowed to an infinite standard deviation).
const MAX_JUMP_SCALE: Interval = Interval::closed(0.0, 10.0);

/// How a gradient step's length is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum StepRule {
    /// Fixed normalised steps (range units), halved after a failed step.
    Normalized {
        /// `ℓ` (paper: 0.03).
        size: f64,
    },
    /// Backtracking line search from `initial` by factor `shrink` (Armijo, `c = 1e-4`).
    LineSearch {
        /// `ℓ₀` (paper: 0.2).
        initial: f64,
        /// `ρ ∈ (0, 1)` (paper: 0.5).
        shrink: f64,
        /// At most this many shrinks per step.
        max_backtracks: usize,
    },
}

impl StepRule {
    /// The paper's normalised step of 0.03.
    pub const PAPER: StepRule = StepRule::Normalized { size: 0.03 };
    /// The paper's line search: `ℓ₀ = 0.2`, `ρ = 0.5`.
    pub const LINE_SEARCH: StepRule = StepRule::LineSearch {
        initial: 0.2,
        shrink: 0.5,
        max_backtracks: 20,
    };
}

/// How the planner differentiates the criterion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum GradientMode {
    /// The backward pass through the model Jacobians with the covariances held fixed
    /// ([`Chain::gradient`](crate::ddp::Chain::gradient)): the paper's gradient, one forward pass with Jacobians.
    MeanPath,
    /// The total derivative, covariance paths included: reverse mode through the models'
    /// adjoints ([`Chain::total_gradient`](crate::ddp::Chain::total_gradient), about one
    /// forward and one backward pass) when every model has one, otherwise as
    /// [`GradientMode::Differenced`].
    Total,
    /// Central differences of the full forward pass
    /// ([`Chain::differenced_gradient`](crate::ddp::Chain::differenced_gradient), step
    /// `1e-4 · range`): two forward passes per action component, for any model.
    Differenced,
    /// `MeanPath` for `Sum` (whose value only sees the covariances through the models'
    /// means; within a few per cent of the total derivative in the tests) and `Total` for
    /// the criteria that weigh the covariances directly.
    #[default]
    Auto,
}

/// The gradient a [`GradientMode`] resolves to for a criterion and a chain.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Differentiation {
    MeanPath,
    Adjoint,
    Differenced,
}

impl GradientMode {
    /// What this mode computes for `criterion` when the models from the stage on have
    /// adjoints (`adjoints`) or not.
    pub(crate) fn resolve(self, criterion: Criterion, adjoints: bool) -> Differentiation {
        let total = match self {
            GradientMode::MeanPath => return Differentiation::MeanPath,
            GradientMode::Differenced => return Differentiation::Differenced,
            GradientMode::Total => true,
            GradientMode::Auto => criterion != Criterion::Sum,
        };
        match (total, adjoints) {
            (false, _) => Differentiation::MeanPath,
            (true, true) => Differentiation::Adjoint,
            (true, false) => Differentiation::Differenced,
        }
    }
}

/// The multi-criteria scheme's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MultiCriteria {
    /// Reference-state candidates per stage (paper: 6): the request's references first,
    /// then the predicted paths of the best initial guesses.
    pub candidates: usize,
    /// `w` of the pull and of the relaxed dynamics (paper: 0.1).
    pub pull_weight: f64,
}

impl Default for MultiCriteria {
    fn default() -> Self {
        MultiCriteria {
            candidates: 6,
            pull_weight: 0.1,
        }
    }
}

/// Settings of [`DdpPlanner`](crate::ddp::DdpPlanner).
///
/// Two presets: [`DdpConfig::paper`], the authors' planner exactly (fixed normalised
/// steps, the multi-criteria scheme), to reproduce the paper; and [`Default`], the same with
/// a backtracking line search in place of the fixed step, which finds the optimum whatever
/// the width of the action bounds (the paper's step suits ranges near 1 only). Choose
/// `paper()` to compare with the paper, `default()` for a task of your own.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DdpConfig {
    /// What is maximised (paper: `Sum`).
    pub criterion: Criterion,
    /// The step rule (paper: normalised 0.03).
    pub step: StepRule,
    /// How gradients are computed.
    pub gradient: GradientMode,
    /// Iterations per phase (paper: 40).
    pub max_iterations: usize,
    /// A phase stops when a step gains less than this (paper: 1e-4).
    pub tolerance: f64,
    /// Number of phases (≥ 1).
    pub phases: usize,
    /// Initial guesses, given plus random (paper: 10).
    pub initial_guesses: usize,
    /// Random jump between phases, in range units (paper: 0.2; at most 10, beyond which
    /// every jump lands on a bound).
    pub jump_scale: f64,
    /// The multi-criteria scheme (`None`: true criterion only).
    pub multi_criteria: Option<MultiCriteria>,
}

impl Default for DdpConfig {
    /// The authors' planner ([`DdpConfig::paper`]) with the backtracking line search
    /// ([`StepRule::LINE_SEARCH`]) instead of their fixed normalised step: a fixed step in
    /// range units is right for ranges near 1 only (for `x1 = x0 + 0.5 a`, reward
    /// `−(x1 − 0.3)²`, bounds ±100 it stops at a = 0.377 instead of 0.4, ±1e3 at 0.019),
    /// while the line search finds 0.4 at every width.
    fn default() -> Self {
        DdpConfig {
            step: StepRule::LINE_SEARCH,
            ..DdpConfig::paper()
        }
    }
}

impl DdpConfig {
    /// The authors' settings: `Sum`, normalised steps of 0.03 (range units), 40
    /// iterations per phase, gain tolerance 1e-4, 3 phases, 10 initial guesses, jumps of
    /// 0.2 range, the multi-criteria scheme (docs/method.md §7).
    pub fn paper() -> Self {
        DdpConfig {
            criterion: Criterion::Sum,
            step: StepRule::PAPER,
            gradient: GradientMode::Auto,
            max_iterations: 40,
            tolerance: 1e-4,
            phases: 3,
            initial_guesses: 10,
            jump_scale: 0.2,
            multi_criteria: Some(MultiCriteria::default()),
        }
    }

    /// Plain gradient ascent from one random start: one phase, no jumps, no references.
    pub fn plain() -> Self {
        DdpConfig {
            phases: 1,
            initial_guesses: 1,
            multi_criteria: None,
            ..Self::default()
        }
    }

    /// Receding-horizon control of a time-stepped task (docs/control.md): [`Self::plain`]
    /// with the line search, 5 iterations from 3 starting guesses (the warm start and
    /// random ones) and no gain tolerance, so that every control step costs the same.
    pub fn receding_horizon() -> Self {
        DdpConfig {
            max_iterations: 5,
            initial_guesses: 3,
            tolerance: 0.0,
            ..Self::plain()
        }
    }

    /// Checks every setting.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`](crate::Error::InvalidParameter) naming the first bad setting.
    pub fn validate(&self) -> Result<()> {
        self.criterion.validate_at("criterion")?;
        match self.step {
            StepRule::Normalized { size } => positive("step.size", size)?,
            StepRule::LineSearch {
                initial, shrink, ..
            } => {
                positive("step.initial", initial)?;
                in_range("step.shrink", shrink, UNIT_OPEN)?;
            }
        }
        at_least("max_iterations", self.max_iterations, 1)?;
        at_least("phases", self.phases, 1)?;
        at_least("initial_guesses", self.initial_guesses, 1)?;
        non_negative("tolerance", self.tolerance)?;
        in_range("jump_scale", self.jump_scale, MAX_JUMP_SCALE)?;
        if let Some(m) = self.multi_criteria {
            positive("multi_criteria.pull_weight", m.pull_weight)?;
            at_least("multi_criteria.candidates", m.candidates, 1)?;
        }
        Ok(())
    }
}
