//! One plan of the on-line learner from a given stage and state, outside its own episode
//! loop: for a user who drives the task, a controller that acts on a real system, or a
//! benchmark of the time per control step.
//!
//! [`OnlineLearner::plan_stage`] makes the plan [`OnlineLearner::run_episode`] would make
//! at stage `n` in state `x` (Section III-C's multi-criteria chain over the learner's
//! models, under its horizon, with its optimism or exploration and its seeds from past
//! episodes; random actions during the random episodes), warm-started from the previous
//! plan when the learner is configured to. The learner's models and history are not
//! changed.

use nalgebra::DVector;

use crate::ddp::{PlanReport, Planner};
use crate::error::{Error, Result, check_dim, check_finite};
use crate::rl::learner::OnlineLearner;
use crate::rl::planning::Current;
use crate::task::DecomposedTask;

/// A plan the learner made from one stage on ([`OnlineLearner::plan_stage`]).
#[derive(Debug, Clone)]
pub struct StagePlan {
    current: Current,
    /// The executable part of each planned action (without hallucinated inputs).
    executable: Vec<DVector<f64>>,
    report: Option<PlanReport>,
}

impl StagePlan {
    /// The stage the plan starts at.
    pub fn stage(&self) -> usize {
        self.current.start
    }

    /// The planned actions of stages `stage() …`, as they would be executed (a plan's
    /// hallucinated inputs under [`crate::rl::Optimism`] left out); in a random episode
    /// only the stage's own random action.
    pub fn actions(&self) -> &[DVector<f64>] {
        &self.executable
    }

    /// The action of the plan's first stage.
    pub fn first(&self) -> &DVector<f64> {
        &self.executable[0]
    }

    /// The planner's report (`None` for the random actions of a random episode).
    pub fn report(&self) -> Option<&PlanReport> {
        self.report.as_ref()
    }
}

impl OnlineLearner {
    /// The plan the learner makes at stage `n` in state `x` (module docs); `previous`, the
    /// plan made at an earlier stage of the same episode, warm-starts it when
    /// [`crate::rl::LearnerConfig::warm_start`] is not [`crate::rl::WarmStart::Off`].
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a stage past the task's last, a state of the wrong
    /// dimension or with a non-finite value, or a `previous` plan from stage `n` or later;
    /// the planner's and the models' errors.
    pub fn plan_stage(
        &self,
        task: &dyn DecomposedTask,
        planner: &dyn Planner,
        n: usize,
        x: &DVector<f64>,
        seed: u64,
        previous: Option<&StagePlan>,
    ) -> Result<StagePlan> {
        let stages = self.bounds.len();
        if n >= stages {
            return Err(Error::invalid(
                "stage",
                format!("{n}: the task has stages 0 … {}", stages - 1),
            ));
        }
        check_dim("state", self.state_dims[n], x.len())?;
        check_finite("state", x.iter())?;
        if let Some(p) = previous
            && p.stage() >= n
        {
            return Err(Error::invalid(
                "previous plan",
                format!("made at stage {}, not before stage {n}", p.stage()),
            ));
        }
        let (current, report) =
            self.choose(task, planner, n, x, seed, previous.map(|p| &p.current))?;
        let executable = current
            .actions
            .iter()
            .enumerate()
            .map(|(i, a)| {
                let du = self.bounds[(n + i).min(stages - 1)].dim();
                a.rows(0, du.min(a.len())).into_owned()
            })
            .collect();
        Ok(StagePlan {
            current,
            executable,
            report,
        })
    }
}
