//! The crate's error type.
//!
//! Every fallible public function returns [`Result<T>`](crate::Result). Bad input is reported
//! with a typed variant that names what was wrong; nothing in the public API panics on bad
//! input or silently returns NaN.

/// Errors returned by nnddp. New variants may be added (`#[non_exhaustive]`): match with a
/// wildcard arm.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A vector or matrix had the wrong size.
    #[error("dimension mismatch in {what}: expected {expected}, got {got}")]
    DimensionMismatch {
        /// What was being checked (e.g. "input mean").
        what: String,
        /// The size that was required.
        expected: usize,
        /// The size that was given.
        got: usize,
    },
    /// A value was NaN or infinite.
    #[error("non-finite value in {what}")]
    NonFinite {
        /// Where the value was found.
        what: String,
    },
    /// A covariance matrix was not symmetric.
    #[error("{what} is not symmetric: |C[{row},{col}] - C[{col},{row}]| = {asymmetry:e}")]
    NotSymmetric {
        /// Which matrix.
        what: String,
        /// Row of the worst asymmetric pair.
        row: usize,
        /// Column of the worst asymmetric pair.
        col: usize,
        /// The absolute difference of the pair.
        asymmetry: f64,
    },
    /// A covariance matrix had a clearly negative eigenvalue.
    #[error("{what} is not positive semi-definite: smallest eigenvalue {min_eigenvalue:e}")]
    NotPsd {
        /// Which matrix.
        what: String,
        /// The smallest eigenvalue found.
        min_eigenvalue: f64,
    },
    /// A model or fit needs more data than it has.
    #[error("not enough samples for {what}: need at least {needed}, have {got}")]
    NotEnoughSamples {
        /// What needs the samples.
        what: String,
        /// The minimum number.
        needed: usize,
        /// The number available.
        got: usize,
    },
    /// A hyper-parameter or configuration value is out of its valid range.
    #[error("invalid parameter `{name}`: {reason}")]
    InvalidParameter {
        /// The parameter's name.
        name: String,
        /// Why it is invalid.
        reason: String,
    },
    /// A loaded file or message failed validation, or does not have the expected fields
    /// and types.
    #[error("serialization: {0}")]
    Serialization(String),
    /// Bytes that are not valid in their format at all (JSON syntax, a truncated file,
    /// undecodable MessagePack); the decoder's error is kept as the source.
    #[error("malformed {what}: {source}")]
    Malformed {
        /// What was being decoded (e.g. "JSON", "checkpoint …").
        what: String,
        /// The decoder's error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync + 'static>,
    },
    /// Reading or writing a file failed.
    #[error("i/o: {0}")]
    Io(#[from] std::io::Error),
    /// A task's world failed: a robot (unreachable poses, timeouts, protocol violations,
    /// lost connections), a simulation that did not finish, a user's environment. The
    /// world's own error is the source; [`Error::task_error`] finds it by type.
    #[error("{task}: {source}")]
    Task {
        /// Which task or world (e.g. "robot", "pouring simulation").
        task: String,
        /// The world's error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync + 'static>,
    },
    /// An operation was called in a state that does not allow it (e.g. a task's
    /// `execute` before `reset` or after the last stage, a learner that has already run).
    #[error("invalid state of {what}: {reason}")]
    InvalidState {
        /// What was in the wrong state.
        what: String,
        /// What was wrong.
        reason: String,
    },
    /// A value whose magnitude exceeds the bound beyond which the moments' sums and
    /// products overflow ([`crate::MAX_MAGNITUDE`]).
    #[error(
        "{what}: {value:e} exceeds the bound {bound:e} beyond which sums and products of the moments overflow"
    )]
    TooLarge {
        /// What held it (e.g. "covariance entry (0, 1)").
        what: String,
        /// The value.
        value: f64,
        /// The bound it exceeds.
        bound: f64,
    },
    /// A user's own model or reward failed ([`Error::user`]); the source is kept. (A
    /// task's world that fails is an [`Error::Task`].)
    #[error("{context}: {source}")]
    User {
        /// Where it failed (e.g. "my pouring robot, stage 2").
        context: String,
        /// The user's error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync + 'static>,
    },
}

impl Error {
    /// Wraps the error of a task's world (a robot, a simulator, a user's environment) so
    /// that a [`crate::task::DecomposedTask`] or [`crate::task::StepTask`] can fail
    /// honestly through nnddp's `Result`.
    pub fn task(
        task: impl Into<String>,
        source: impl Into<Box<dyn std::error::Error + Send + Sync + 'static>>,
    ) -> Self {
        Error::Task {
            task: task.into(),
            source: source.into(),
        }
    }

    /// The error of a task's world ([`Error::Task`]) or of a user's code
    /// ([`Error::User`]) when it is an `E`, e.g. `e.task_error::<nnddp::pr2::RobotError>()`.
    pub fn task_error<E: std::error::Error + 'static>(&self) -> Option<&E> {
        match self {
            Error::Task { source, .. } | Error::User { source, .. } => source.downcast_ref(),
            _ => None,
        }
    }

    /// Wraps a user's error so that their [`crate::ProcessModel`] or reward can fail
    /// honestly through nnddp's `Result`.
    pub fn user(
        context: impl Into<String>,
        source: impl Into<Box<dyn std::error::Error + Send + Sync + 'static>>,
    ) -> Self {
        Error::User {
            context: context.into(),
            source: source.into(),
        }
    }
}

impl From<serde_json::Error> for Error {
    /// Syntax errors, truncated input and I/O failures are [`Error::Malformed`] with the
    /// source kept; wrong fields, types and failed validation are [`Error::Serialization`].
    fn from(e: serde_json::Error) -> Self {
        match e.classify() {
            serde_json::error::Category::Data => Error::Serialization(e.to_string()),
            _ => Error::Malformed {
                what: "JSON".into(),
                source: Box::new(e),
            },
        }
    }
}

/// The crate's result type.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// Shorthand for [`Error::InvalidState`].
    pub fn state(what: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::InvalidState {
            what: what.into(),
            reason: reason.into(),
        }
    }

    /// Shorthand for [`Error::InvalidParameter`].
    pub fn invalid(name: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::InvalidParameter {
            name: name.into(),
            reason: reason.into(),
        }
    }
}

/// Checks that `got == expected`, naming `what` in the error.
pub(crate) fn check_dim(what: &str, expected: usize, got: usize) -> Result<()> {
    if expected == got {
        Ok(())
    } else {
        Err(Error::DimensionMismatch {
            what: what.to_string(),
            expected,
            got,
        })
    }
}

/// Checks that every value is finite, naming `what` in the error.
pub(crate) fn check_finite<'a>(
    what: &str,
    values: impl IntoIterator<Item = &'a f64>,
) -> Result<()> {
    if values.into_iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Error::NonFinite {
            what: what.to_string(),
        })
    }
}

/// Checks one training sample `(x, y)` against the model's dimensions and for finiteness.
pub(crate) fn check_sample(
    input_dim: usize,
    output_dim: usize,
    x: &nalgebra::DVector<f64>,
    y: &nalgebra::DVector<f64>,
) -> Result<()> {
    check_dim("sample input", input_dim, x.len())?;
    check_dim("sample output", output_dim, y.len())?;
    check_finite("sample input", x.iter())?;
    check_finite("sample output", y.iter())
}

/// Checks the `format` tag of a saved file.
pub(crate) fn check_format(found: &str, expected: &str) -> Result<()> {
    if found == expected {
        Ok(())
    } else {
        Err(Error::Serialization(format!(
            "unknown format {found:?}, expected {expected:?}"
        )))
    }
}
