//! The settings of [`IlqrPlanner`](crate::ddp::IlqrPlanner), checked once before planning.

use serde::{Deserialize, Serialize};

use crate::check::{at_least, non_negative, positive};
use crate::error::Result;

/// Settings of [`IlqrPlanner`](crate::ddp::IlqrPlanner).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IlqrConfig {
    /// Backward/forward iterations at most.
    pub max_iterations: usize,
    /// Stop when an iteration gains less than this.
    pub tolerance: f64,
    /// Starting guesses evaluated (the request's, then random ones); iLQR starts from the
    /// best.
    pub initial_guesses: usize,
    /// The first and smallest non-zero regularisation `μ` (below it `μ` drops to 0).
    pub regularization: f64,
    /// Halvings of the step `α` tried per iteration.
    pub line_search_steps: usize,
    /// Return the feedback law around the plan ([`Plan::feedback`](crate::ddp::Plan::feedback); one more backward
    /// pass, about 8 % of a cart-pole re-plan).
    #[serde(default)]
    pub feedback_law: bool,
}

impl Default for IlqrConfig {
    /// 10 iterations, tolerance 1e-6, 3 starting guesses, `μ = 1e-6`, 8 halvings, no
    /// feedback law.
    fn default() -> Self {
        IlqrConfig {
            max_iterations: 10,
            tolerance: 1e-6,
            initial_guesses: 3,
            regularization: 1e-6,
            line_search_steps: 8,
            feedback_law: false,
        }
    }
}

impl IlqrConfig {
    /// Checks every setting.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`](crate::Error::InvalidParameter) naming the first bad setting.
    pub fn validate(&self) -> Result<()> {
        at_least("ilqr.max_iterations", self.max_iterations, 1)?;
        at_least("ilqr.initial_guesses", self.initial_guesses, 1)?;
        positive("ilqr.regularization", self.regularization)?;
        non_negative("ilqr.tolerance", self.tolerance)
    }
}
