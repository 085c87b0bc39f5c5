//! [`PlannerConfig`]: any of the library's planners as one serialisable value, so that a
//! study's configuration file names its planner and the planner's settings together, and a
//! trial's setup records exactly what planned.
//!
//! The JSON form is externally tagged: `{"ddp": {…DdpConfig…}}`, `{"cem": {…}}`,
//! `{"ilqr": {…}}`, and `{"refined": {"first": {"cem": {…}}, "then": {"ilqr": {…}}}}` for
//! one planner's plan refined by another ([`Refined`]).

use serde::{Deserialize, Serialize};

use crate::ddp::cem::{CemConfig, CemPlanner};
use crate::ddp::gradient_ascent::DdpPlanner;
use crate::ddp::gradient_ascent_config::DdpConfig;
use crate::ddp::ilqr::{IlqrConfig, IlqrPlanner};
use crate::ddp::plan::Planner;
use crate::ddp::refine::Refined;
use crate::error::Result;

/// A planner and its settings (module docs); [`PlannerConfig::build`] validates the
/// settings and makes the planner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlannerConfig {
    /// The paper's multi-criteria gradient ascent ([`DdpPlanner`]).
    Ddp(DdpConfig),
    /// The cross-entropy method ([`CemPlanner`]).
    Cem(CemConfig),
    /// Iterative LQR on the mean path ([`IlqrPlanner`]).
    Ilqr(IlqrConfig),
    /// `first`'s plan refined by `then` ([`Refined`]).
    Refined {
        /// The planner that plans first.
        first: Box<PlannerConfig>,
        /// The planner that starts from `first`'s actions.
        then: Box<PlannerConfig>,
    },
}

impl PlannerConfig {
    /// The planner these settings describe.
    ///
    /// # Errors
    /// Invalid settings (each planner's own validation, e.g. [`DdpPlanner::new`]).
    pub fn build(&self) -> Result<Box<dyn Planner + Send + Sync>> {
        Ok(match self {
            PlannerConfig::Ddp(c) => Box::new(DdpPlanner::new(*c)?),
            PlannerConfig::Cem(c) => Box::new(CemPlanner::new(*c)?),
            PlannerConfig::Ilqr(c) => Box::new(IlqrPlanner::new(*c)?),
            PlannerConfig::Refined { first, then } => {
                Box::new(Refined::new(first.build()?, then.build()?))
            }
        })
    }
}
