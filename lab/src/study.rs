//! Summaries of on-line learning studies (RESULTS.md), for any task: per arm, the trials'
//! late-episode return and failures (a count per episode the caller names, e.g. the
//! pouring task's spilled particles, the outcome `nnddp::pour::SPILLED_PARTICLES`) with bootstrap
//! confidence intervals and the share of failure-free episodes (the paired tests between
//! arms are [`crate::report`]'s); and the learning curves of the paper's Figs. 7 and 8 (a trailing
//! moving average per trial, then the mean over trials with its interval).

use serde::{Deserialize, Serialize};

use crate::stats::{MeanCi, bootstrap_mean_ci};
use nnddp::rl::EpisodeRecord;
use nnddp::{Error, Result};

/// Bootstrap resamples of every interval.
pub const RESAMPLES: usize = 4000;

/// One arm's late-episode figures.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmSummary {
    /// The arm's label.
    pub label: String,
    /// Trials.
    pub trials: usize,
    /// Episodes of the shortest trial.
    pub episodes: usize,
    /// Per trial, the mean return over its last `last` episodes.
    pub last_returns: Vec<f64>,
    /// Per trial, the mean failure count over its last `last` episodes.
    pub last_failures: Vec<f64>,
    /// Mean over trials of `last_returns`, with its 95 % bootstrap interval.
    pub last_return: MeanCi,
    /// Mean over trials of `last_failures`, with its 95 % bootstrap interval.
    pub last_failure: MeanCi,
    /// Share of the last `last` episodes (all trials) without failure.
    pub failure_free_share: f64,
    /// Mean return of the random-action episodes.
    pub random_return: f64,
}

/// The mean of the last `last` values (of all of them when there are fewer; 0 for none).
pub fn tail_mean(values: &[f64], last: usize) -> f64 {
    let tail = &values[values.len().saturating_sub(last)..];
    tail.iter().sum::<f64>() / tail.len().max(1) as f64
}

/// Summarises an arm's trials over their last `last` episodes, counting an episode's
/// failures with `failures` (`None`: the episode lacks the measure).
///
/// # Errors
/// Fewer than 2 trials, an empty trial, or an episode without the failure measure.
pub fn summarise_arm(
    label: &str,
    trials: &[Vec<EpisodeRecord>],
    last: usize,
    failures: &dyn Fn(&EpisodeRecord) -> Option<f64>,
) -> Result<ArmSummary> {
    if trials.len() < 2 || trials.iter().any(|t| t.is_empty()) {
        return Err(Error::invalid(
            "trials",
            format!("{label}: needs at least 2 trials with episodes"),
        ));
    }
    let count = |t: &[EpisodeRecord]| -> Result<Vec<f64>> {
        t.iter()
            .map(|r| {
                failures(r).ok_or_else(|| {
                    Error::invalid(
                        "episode log",
                        format!("{label}: episode {} lacks the failure measure", r.episode),
                    )
                })
            })
            .collect()
    };
    let returns: Vec<Vec<f64>> = trials
        .iter()
        .map(|t| t.iter().map(|r| r.total_reward).collect())
        .collect();
    let failed = trials
        .iter()
        .map(|t| count(t))
        .collect::<Result<Vec<_>>>()?;
    let random: Vec<f64> = trials
        .iter()
        .flatten()
        .filter(|r| r.random)
        .map(|r| r.total_reward)
        .collect();
    summarise_series(label, &returns, &failed, &random, last)
}

/// [`summarise_arm`] from the series themselves: per trial its returns and failure counts
/// per episode, and the returns of all random-action episodes.
///
/// # Errors
/// Fewer than 2 trials, an empty trial, series of different lengths or non-finite values.
pub fn summarise_series(
    label: &str,
    returns: &[Vec<f64>],
    failures: &[Vec<f64>],
    random_returns: &[f64],
    last: usize,
) -> Result<ArmSummary> {
    if returns.len() < 2
        || returns.len() != failures.len()
        || returns
            .iter()
            .zip(failures)
            .any(|(r, f)| r.is_empty() || r.len() != f.len())
    {
        return Err(Error::invalid(
            "trials",
            format!("{label}: needs at least 2 trials with as many returns as failure counts"),
        ));
    }
    let mut last_returns = Vec::new();
    let mut last_failures = Vec::new();
    let (mut free, mut late) = (0usize, 0usize);
    for (r, failed) in returns.iter().zip(failures) {
        last_returns.push(tail_mean(r, last));
        last_failures.push(tail_mean(failed, last));
        let tail = &failed[failed.len().saturating_sub(last)..];
        free += tail.iter().filter(|s| **s == 0.0).count();
        late += tail.len();
    }
    Ok(ArmSummary {
        label: label.to_string(),
        trials: returns.len(),
        episodes: returns.iter().map(|t| t.len()).min().unwrap_or(0),
        last_return: bootstrap_mean_ci(&last_returns, 0.95, RESAMPLES, 1)?,
        last_failure: bootstrap_mean_ci(&last_failures, 0.95, RESAMPLES, 2)?,
        last_returns,
        last_failures,
        failure_free_share: free as f64 / late.max(1) as f64,
        random_return: random_returns.iter().sum::<f64>() / random_returns.len().max(1) as f64,
    })
}

/// Trailing moving average over `window` episodes (shorter at the start).
pub fn moving_average(values: &[f64], window: usize) -> Vec<f64> {
    (0..values.len())
        .map(|i| {
            let w = &values[i.saturating_sub(window.max(1) - 1)..=i];
            w.iter().sum::<f64>() / w.len() as f64
        })
        .collect()
}

/// Per episode (up to the shortest series), the mean over trials of the `window`-episode
/// moving average of each trial, with its 95 % bootstrap interval.
///
/// # Errors
/// Fewer than 2 series, or non-finite values.
pub fn smoothed_curve(series: &[Vec<f64>], window: usize) -> Result<Vec<MeanCi>> {
    let smoothed: Vec<Vec<f64>> = series.iter().map(|s| moving_average(s, window)).collect();
    let len = smoothed.iter().map(|s| s.len()).min().unwrap_or(0);
    (0..len)
        .map(|i| {
            let at: Vec<f64> = smoothed.iter().map(|s| s[i]).collect();
            bootstrap_mean_ci(&at, 0.95, RESAMPLES, i as u64)
        })
        .collect()
}
