//! [`RobotError`]: what can go wrong with a robot, simulated or remote, wrapped in
//! [`Error::Task`](crate::Error::Task) (task "robot"); `e.task_error::<RobotError>()`
//! gives it back.

/// A robot's faults. New variants may be added (`#[non_exhaustive]`).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum RobotError {
    /// A pose cannot be reached (outside the workspace, or in collision).
    #[error("unreachable pose: {reason}")]
    Unreachable {
        /// Why the pose was rejected.
        reason: String,
    },
    /// The robot did not answer in time.
    #[error("timed out waiting for {what}")]
    Timeout {
        /// What was awaited.
        what: String,
    },
    /// The robot's server sent something that breaks the protocol (garbage, wrong
    /// version, values out of range, an error reply).
    #[error("protocol error: {reason}")]
    Protocol {
        /// What was wrong.
        reason: String,
    },
    /// The connection to the robot was lost or given up.
    #[error("disconnected during {what}")]
    Disconnected {
        /// The operation that was running.
        what: String,
    },
}

impl From<RobotError> for crate::Error {
    /// An [`Error::Task`](crate::Error::Task) of task "robot" with the fault as its source.
    fn from(e: RobotError) -> Self {
        crate::Error::task("robot", e)
    }
}
