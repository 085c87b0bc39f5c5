//! The lab: what studies [`nnddp`] rather than what it is.
//!
//! A study runs an on-line learner for several trials (seeds `seed + K`), each trial a
//! resumable [`nnddp::rl::Trial`], and compares arms (models, planners, settings) on their
//! learning curves and late episodes. This crate holds the apparatus:
//!
//! * [`archive`]: a study arm's compact CSV archive, from which every table is recomputed;
//! * [`stats`]: bootstrap intervals of means, paired t and Wilcoxon tests, Holm's
//!   correction and the paired TOST of equivalence;
//! * [`endpoints`]: the pre-stated per-trial endpoints of the pouring studies;
//! * [`power`]: the pre-stated tests' power at a number of trials, simulated from archives;
//! * [`provenance`]: the build (commit, profile, compiler) every trial and archive records;
//! * [`study`]: per-arm summaries and the smoothed learning curves of the paper's Figs. 7-8;
//! * [`report`]: the tables of `RESULTS.md`, rendered from archived arms in place;
//! * [`pour`]: the pouring study's harness (trials in parallel, merge, compare), behind the
//!   `pour_study` binary and the `pour_online` example;
//! * [`runner`]: studies of any time-stepped task — the networks, LWR, the true model and
//!   random actions on the same seeds — from a configuration (the `step_study` binary), for
//!   the built-in control tasks and a user's own.
//!
//! The crate is not published; the library does not depend on it.

pub mod archive;
pub mod endpoints;
pub mod pour;
pub mod power;
pub mod provenance;
pub mod report;
pub mod runner;
pub mod stats;
pub mod study;
mod tost;

use nnddp::{Error, Result};

/// The result type of the lab's command-line programs and harnesses: an error carries its
/// message and causes, and prints them (not its debug form) when `main` returns it.
pub type AppResult<T = ()> = anyhow::Result<T>;

/// The end of a command-line program of the lab: its key figures as one JSON line (the
/// last it prints), or its error on stderr (the crate's errors name their causes in their
/// message) and a failing exit code.
pub fn exit_with(program: &str, result: AppResult<serde_json::Value>) -> std::process::ExitCode {
    match result {
        Ok(summary) => {
            println!("{summary}");
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{program}: {e}");
            std::process::ExitCode::FAILURE
        }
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

/// Checks that `v` is a positive finite number, naming it `name` in the error.
pub(crate) fn check_positive(name: &str, v: f64) -> Result<()> {
    if v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(Error::invalid(
            name,
            format!("{v} is not a positive number"),
        ))
    }
}
