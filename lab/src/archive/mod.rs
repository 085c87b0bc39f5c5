//! The compact archive of a study arm: per trial and episode, what the studies' tables and
//! curves are computed from, and nothing else (the episode logs keep states, actions,
//! plans and fits and run to megabytes per trial; an archived arm of 30 trials × 100
//! episodes is well under a megabyte).
//!
//! One CSV file per arm. Its first line is `# ` and a JSON object ([`ArchiveMeta`]: the
//! arm's label, its base seed, the command, and the commit and builds of the binary that
//! ran its trials); then a header and
//! one row per episode:
//!
//! `trial, episode, random, return, <outcomes…>, p0_sse, p0_inside, p0_dims, p1_sse, …`
//!
//! `trial` is the trial's number `K` (seed `seed + K`), `return` the episode's sum of
//! rewards, the outcomes the task's named figures ([`EpisodeRecord::outcome`], e.g. the
//! pouring task's `spilled` particles), and per process `n` the one-step check of its
//! model ([`StepCheck`](nnddp::rl::StepCheck)): the sum over the output dimensions of the
//! squared error `Σ_d e_d²`, how many dimensions lie inside the predicted ±2σ, and the
//! number of dimensions (0 when the model did not predict). Pooled over episodes these give
//! exactly the one-step RMS error `√(Σ sse / Σ dims)` and the ±2σ coverage
//! `Σ inside / Σ dims` of [`model_health`](nnddp::rl::model_health). Numbers are written in
//! Rust's shortest round-trip form, so a table computed from the archive equals the one
//! computed from the logs bit for bit.

use serde::{Deserialize, Serialize};

use crate::provenance::Build;
use nnddp::rl::EpisodeRecord;
use nnddp::{Error, Result};

mod csv;

/// The largest archive file that is read (64 MiB).
pub const MAX_ARCHIVE_BYTES: u64 = 64 << 20;

/// What produced an archived arm.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ArchiveMeta {
    /// The arm's label in tables and figures.
    pub label: String,
    /// Trial `K` ran on seed `seed + K`.
    pub seed: u64,
    /// The command that ran the arm.
    #[serde(default)]
    pub command: String,
    /// The commit of the binary that ran it (the distinct [`Build::label`]s of `builds`,
    /// comma-separated; archives before the builds were recorded name it by hand).
    #[serde(default)]
    pub commit: String,
    /// The distinct builds that ran the arm's trials, as the trials recorded them.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub builds: Vec<Build>,
}

/// One process's one-step check in one episode (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ArchivedCheck {
    /// `Σ_d e_d²` over the output dimensions.
    pub sse: f64,
    /// Dimensions inside the predicted ±2σ.
    pub inside: usize,
    /// Output dimensions checked (0: no prediction).
    pub dims: usize,
}

/// One archived episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArchivedEpisode {
    /// The episode's index in its trial.
    pub episode: usize,
    /// Whether its actions were random.
    pub random: bool,
    /// The sum of rewards.
    pub total_reward: f64,
    /// The archived outcomes, in [`ArmArchive::outcomes`]' order (NaN: not reported).
    pub outcomes: Vec<f64>,
    /// Per process, the one-step check.
    pub checks: Vec<ArchivedCheck>,
}

/// One archived trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArchivedTrial {
    /// The trial's number `K`.
    pub number: usize,
    /// Its episodes in order.
    pub episodes: Vec<ArchivedEpisode>,
}

/// One arm of a study (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmArchive {
    /// What produced it.
    pub meta: ArchiveMeta,
    /// The names of the archived outcomes.
    pub outcomes: Vec<String>,
    /// Processes per episode.
    pub processes: usize,
    /// The trials, by number.
    pub trials: Vec<ArchivedTrial>,
}

impl ArmArchive {
    /// The archive of logged trials (`(K, records)`, as [`load_trials`](nnddp::rl::load_trials)
    /// gives them, or borrowed slices of them), keeping the named outcomes.
    ///
    /// # Errors
    /// No trials, or a trial without episodes.
    pub fn from_trials(
        meta: ArchiveMeta,
        outcomes: &[&str],
        trials: &[(usize, impl AsRef<[EpisodeRecord]>)],
    ) -> Result<Self> {
        if trials.is_empty() || trials.iter().any(|(_, r)| r.as_ref().is_empty()) {
            return Err(Error::invalid(
                "trials",
                format!("{}: needs trials with episodes", meta.label),
            ));
        }
        let processes = trials
            .iter()
            .flat_map(|(_, r)| r.as_ref().iter().map(|e| e.predictions.len()))
            .max()
            .unwrap_or(0);
        let mut sorted: Vec<ArchivedTrial> = trials
            .iter()
            .map(|(k, records)| ArchivedTrial {
                number: *k,
                episodes: records
                    .as_ref()
                    .iter()
                    .map(|r| archive_episode(r, outcomes, processes))
                    .collect(),
            })
            .collect();
        sorted.sort_by_key(|t| t.number);
        Ok(ArmArchive {
            meta,
            outcomes: outcomes.iter().map(|s| s.to_string()).collect(),
            processes,
            trials: sorted,
        })
    }

    /// The column of outcome `name`.
    ///
    /// # Errors
    /// The arm does not archive that outcome.
    pub fn outcome_index(&self, name: &str) -> Result<usize> {
        self.outcomes.iter().position(|o| o == name).ok_or_else(|| {
            Error::invalid(
                "outcome",
                format!(
                    "{}: `{name}` is not archived ({:?})",
                    self.meta.label, self.outcomes
                ),
            )
        })
    }

    /// Per trial, its series of `f` over the episodes.
    pub fn series(&self, f: impl Fn(&ArchivedEpisode) -> f64) -> Vec<Vec<f64>> {
        self.trials
            .iter()
            .map(|t| t.episodes.iter().map(&f).collect())
            .collect()
    }

    /// Per process, the one-step RMS error and the ±2σ coverage pooled over the last
    /// `last` episodes of every trial (NaN where the model never predicted).
    pub fn health(&self, last: usize) -> Vec<(f64, f64)> {
        (0..self.processes)
            .map(|n| {
                let (mut sse, mut inside, mut dims) = (0.0, 0usize, 0usize);
                for t in &self.trials {
                    for e in &t.episodes[t.episodes.len().saturating_sub(last)..] {
                        let c = e.checks[n];
                        sse += c.sse;
                        inside += c.inside;
                        dims += c.dims;
                    }
                }
                if dims == 0 {
                    return (f64::NAN, f64::NAN);
                }
                ((sse / dims as f64).sqrt(), inside as f64 / dims as f64)
            })
            .collect()
    }
}

fn archive_episode(r: &EpisodeRecord, outcomes: &[&str], processes: usize) -> ArchivedEpisode {
    let checks = (0..processes)
        .map(|n| {
            r.step_check(n)
                .map_or_else(ArchivedCheck::default, |c| ArchivedCheck {
                    sse: c.error.iter().map(|e| e * e).sum(),
                    inside: c.z.iter().filter(|&&z| z <= 2.0).count(),
                    dims: c.error.len(),
                })
        })
        .collect();
    ArchivedEpisode {
        episode: r.episode,
        random: r.random,
        total_reward: r.total_reward,
        outcomes: outcomes
            .iter()
            .map(|o| r.outcome(o).unwrap_or(f64::NAN))
            .collect(),
        checks,
    }
}
