//! [`SimulationError`]: what the pouring simulation can fail with, wrapped in
//! [`Error::Task`](crate::Error::Task) (task "pouring simulation");
//! `e.task_error::<SimulationError>()` gives it back.

/// The pouring simulation's failures. New variants may be added (`#[non_exhaustive]`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimulationError {
    /// The particles did not come to rest inside the source cup when it was filled.
    #[error("{particles} particles do not settle inside the source cup (material.particles)")]
    NotSettled {
        /// The configured particle count.
        particles: usize,
    },
    /// A stage of the pour state machine did not finish in its simulated time.
    #[error(
        "the pour state machine's stage {stage} did not finish within {limit_s} s of simulated time"
    )]
    StageTimeout {
        /// The stage.
        stage: usize,
        /// Its limit of simulated time, s.
        limit_s: f64,
    },
}

impl From<SimulationError> for crate::Error {
    /// An [`Error::Task`](crate::Error::Task) of task "pouring simulation".
    fn from(e: SimulationError) -> Self {
        crate::Error::task("pouring simulation", e)
    }
}

/// The error of a call before `PourTask::reset` (`DecomposedTask::reset`).
pub(crate) fn not_started() -> crate::Error {
    crate::Error::state("pour task", "call reset before execute")
}

/// The error of a stage that needs the source container grasped (stage 0) first.
pub(crate) fn not_grasped() -> crate::Error {
    crate::Error::state(
        "pour task",
        "the stages run in order: grasp (stage 0) first",
    )
}
