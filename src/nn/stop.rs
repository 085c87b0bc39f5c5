//! When a training call ends before its update limit: never, the authors' rule (the moving
//! standard deviation of the loss falls below a threshold), or a plateau of the objective
//! under a halving step size.

use serde::{Deserialize, Serialize};

use crate::check::{Interval, UNIT_OPEN, at_most, in_range, join, non_negative};
use crate::error::Result;

/// When a training call ends before its update limit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum StopRule {
    /// Never early: always `max_updates` updates.
    None,
    /// The authors' early stop (see [`crate::nn::TrainConfig`]): the moving std-dev of the window loss falls
    /// below `stop_std`.
    LossSpread {
        /// Rate of the loss moving average (0.4).
        ema_alpha: f64,
        /// Stop once the moving std-dev of the loss is below this (1e-3).
        stop_std: f64,
        /// Initial moving std-dev, as a multiple of `stop_std` (2).
        init_std_factor: f64,
    },
    /// Convergence of the objective with a halving step size (see [`crate::nn::TrainConfig`]).
    Plateau {
        /// Smallest relative improvement per window that counts as progress.
        rel_tol: f64,
        /// Step halvings before a stall means "converged".
        halvings: u32,
        /// A data loss below this has converged outright (what is left to gain is the
        /// weight decay of weights the fit does not need).
        abs_tol: f64,
    },
}

impl StopRule {
    /// The authors' rule with their constants.
    pub const PAPER: StopRule = StopRule::LossSpread {
        ema_alpha: 0.4,
        stop_std: 1e-3,
        init_std_factor: 2.0,
    };

    pub(crate) fn validate_at(&self, path: &str) -> Result<()> {
        let at = |name: &str| join(path, name);
        match *self {
            StopRule::None => Ok(()),
            StopRule::LossSpread {
                ema_alpha,
                stop_std,
                init_std_factor,
            } => {
                in_range(&at("ema_alpha"), ema_alpha, Interval::open_closed(0.0, 1.0))?;
                non_negative(&at("stop_std"), stop_std)?;
                non_negative(&at("init_std_factor"), init_std_factor)
            }
            StopRule::Plateau {
                rel_tol,
                halvings,
                abs_tol,
            } => {
                in_range(&at("rel_tol"), rel_tol, UNIT_OPEN)?;
                at_most(&at("halvings"), halvings as usize, 60)?;
                non_negative(&at("abs_tol"), abs_tol)
            }
        }
    }
}
