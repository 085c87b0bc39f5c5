//! The compact archive of a study arm: per trial and episode, what the studies' tables and
//! curves are computed from, and nothing else (the episode logs keep states, actions,
//! plans and fits and run to megabytes per trial; an archived arm of 30 trials × 100
//! episodes is well under a megabyte).
//!
//! One CSV file per arm. Its first line is `# ` and a JSON object ([`ArchiveMeta`]: the
//! arm's label, its base seed, the command and commit that produced it); then a header and
//! one row per episode:
//!
//! `trial, episode, random, return, <outcomes…>, p0_sse, p0_inside, p0_dims, p1_sse, …`
//!
//! `trial` is the trial's number `K` (seed `seed + K`), `return` the episode's sum of
//! rewards, the outcomes the task's named figures ([`EpisodeRecord::outcome`], e.g. the
//! pouring task's `spilled` particles), and per process `n` the one-step check of its
//! model ([`StepCheck`](crate::rl::StepCheck)): the sum over the output dimensions of the
//! squared error `Σ_d e_d²`, how many dimensions lie inside the predicted ±2σ, and the
//! number of dimensions (0 when the model did not predict). Pooled over episodes these give
//! exactly the one-step RMS error `√(Σ sse / Σ dims)` and the ±2σ coverage
//! `Σ inside / Σ dims` of [`model_health`](crate::rl::model_health). Numbers are written in
//! Rust's shortest round-trip form, so a table computed from the archive equals the one
//! computed from the logs bit for bit.

use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::fsio::{read_bounded, write_atomic};
use crate::rl::log::EpisodeRecord;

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
    /// The commit of the binary that ran it.
    #[serde(default)]
    pub commit: String,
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
    /// The archive of logged trials (`(K, records)`, as [`load_trials`](crate::rl::load_trials)
    /// gives them), keeping the named outcomes.
    ///
    /// # Errors
    /// No trials, or a trial without episodes.
    pub fn from_trials(
        meta: ArchiveMeta,
        outcomes: &[&str],
        trials: &[(usize, Vec<EpisodeRecord>)],
    ) -> Result<Self> {
        if trials.is_empty() || trials.iter().any(|(_, r)| r.is_empty()) {
            return Err(Error::invalid(
                "trials",
                format!("{}: needs trials with episodes", meta.label),
            ));
        }
        let processes = trials
            .iter()
            .flat_map(|(_, r)| r.iter().map(|e| e.predictions.len()))
            .max()
            .unwrap_or(0);
        let mut sorted: Vec<ArchivedTrial> = trials
            .iter()
            .map(|(k, records)| ArchivedTrial {
                number: *k,
                episodes: records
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

    /// The archive as CSV text (module docs).
    ///
    /// # Errors
    /// The metadata cannot be written as JSON.
    pub fn to_csv(&self) -> Result<String> {
        let meta =
            serde_json::to_string(&self.meta).map_err(|e| Error::Serialization(e.to_string()))?;
        let mut text = format!("# {meta}\n{}\n", self.header().join(","));
        for t in &self.trials {
            for e in &t.episodes {
                let _ = write!(
                    text,
                    "{},{},{},{}",
                    t.number, e.episode, e.random as u8, e.total_reward
                );
                for v in &e.outcomes {
                    let _ = write!(text, ",{v}");
                }
                for c in &e.checks {
                    let _ = write!(text, ",{},{},{}", c.sse, c.inside, c.dims);
                }
                text.push('\n');
            }
        }
        Ok(text)
    }

    /// Writes the archive to `path`, atomically.
    ///
    /// # Errors
    /// I/O errors.
    pub fn write(&self, path: impl AsRef<Path>) -> Result<()> {
        write_atomic(path, self.to_csv()?.as_bytes())
    }

    /// Reads an archive written by [`Self::write`] (at most [`MAX_ARCHIVE_BYTES`]).
    ///
    /// # Errors
    /// I/O errors, a file too large, and [`Error::Serialization`] naming the line of a
    /// malformed one (bad metadata, header or cell, rows out of order).
    pub fn read(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = read_bounded(path, MAX_ARCHIVE_BYTES)?;
        Self::from_csv(&text).map_err(|e| match e {
            Error::Serialization(m) => Error::Serialization(format!("{}: {m}", path.display())),
            other => other,
        })
    }

    /// Parses CSV text written by [`Self::to_csv`].
    ///
    /// # Errors
    /// [`Error::Serialization`] naming the line of the first problem (`line 4: …`).
    pub fn from_csv(text: &str) -> Result<Self> {
        Self::parse(text).map_err(Error::Serialization)
    }

    fn parse(text: &str) -> std::result::Result<Self, String> {
        let mut lines = text.lines();
        let meta: ArchiveMeta = lines
            .next()
            .and_then(|l| l.strip_prefix("# "))
            .ok_or("line 1: not `# ` and the arm's metadata")
            .and_then(|m| serde_json::from_str(m).map_err(|_| "line 1: malformed metadata"))?;
        let header: Vec<&str> = lines
            .next()
            .ok_or("line 2: no header")?
            .split(',')
            .collect();
        let (outcomes, processes) = parse_header(&header)?;
        let mut archive = ArmArchive {
            meta,
            outcomes,
            processes,
            trials: Vec::new(),
        };
        for (i, line) in lines.enumerate() {
            let at = i + 3;
            let cells: Vec<&str> = line.split(',').collect();
            if cells.len() != header.len() {
                return Err(format!(
                    "line {at}: {} cells, the header has {}",
                    cells.len(),
                    header.len()
                ));
            }
            let (number, episode) =
                parse_row(&archive, &cells).map_err(|e| format!("line {at}: {e}"))?;
            archive
                .push(number, episode)
                .map_err(|e| format!("line {at}: {e}"))?;
        }
        if archive.trials.is_empty() {
            return Err("no episodes".into());
        }
        Ok(archive)
    }

    fn header(&self) -> Vec<String> {
        let mut h: Vec<String> = ["trial", "episode", "random", "return"]
            .map(String::from)
            .to_vec();
        h.extend(self.outcomes.iter().cloned());
        for n in 0..self.processes {
            h.extend(["sse", "inside", "dims"].map(|c| format!("p{n}_{c}")));
        }
        h
    }

    /// Appends an episode read from a row: to the last trial, or as a new trial's first.
    fn push(&mut self, number: usize, episode: ArchivedEpisode) -> std::result::Result<(), String> {
        match self.trials.last_mut() {
            Some(t) if t.number == number => {
                if episode.episode != t.episodes.len() {
                    return Err(format!(
                        "trial {number}: episode {} after {}",
                        episode.episode,
                        t.episodes.len()
                    ));
                }
                t.episodes.push(episode);
            }
            last => {
                if last.is_some_and(|t| t.number >= number) || episode.episode != 0 {
                    return Err(format!(
                        "trial {number} episode {} out of order",
                        episode.episode
                    ));
                }
                self.trials.push(ArchivedTrial {
                    number,
                    episodes: vec![episode],
                });
            }
        }
        Ok(())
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

fn parse_header(header: &[&str]) -> std::result::Result<(Vec<String>, usize), String> {
    if header.len() < 4 || header[..4] != ["trial", "episode", "random", "return"] {
        return Err("line 2: the header does not start with trial,episode,random,return".into());
    }
    let first_check = header
        .iter()
        .position(|h| *h == "p0_sse")
        .unwrap_or(header.len());
    let outcomes: Vec<String> = header[4..first_check]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let checks = &header[first_check..];
    if !checks.len().is_multiple_of(3) {
        return Err("line 2: the check columns are not triples".into());
    }
    let processes = checks.len() / 3;
    for n in 0..processes {
        let want = ["sse", "inside", "dims"].map(|c| format!("p{n}_{c}"));
        if checks[3 * n..3 * n + 3] != want {
            return Err(format!("line 2: expected {want:?} for process {n}"));
        }
    }
    Ok((outcomes, processes))
}

fn parse_row(
    a: &ArmArchive,
    cells: &[&str],
) -> std::result::Result<(usize, ArchivedEpisode), String> {
    let int = |s: &str| {
        s.parse::<usize>()
            .map_err(|_| format!("`{s}` is not a count"))
    };
    let num = |s: &str| {
        s.parse::<f64>()
            .map_err(|_| format!("`{s}` is not a number"))
    };
    let random = match cells[2] {
        "0" => false,
        "1" => true,
        other => return Err(format!("random is `{other}`, not 0 or 1")),
    };
    let total_reward = num(cells[3])?;
    if !total_reward.is_finite() {
        return Err("the return is not finite".into());
    }
    let k = 4 + a.outcomes.len();
    let outcomes = cells[4..k]
        .iter()
        .map(|c| num(c))
        .collect::<std::result::Result<_, _>>()?;
    let checks = cells[k..]
        .chunks(3)
        .map(|c| {
            let check = ArchivedCheck {
                sse: num(c[0])?,
                inside: int(c[1])?,
                dims: int(c[2])?,
            };
            if check.inside > check.dims || !(check.sse >= 0.0 && check.sse.is_finite()) {
                return Err(format!("an inconsistent check {c:?}"));
            }
            Ok(check)
        })
        .collect::<std::result::Result<_, String>>()?;
    let episode = ArchivedEpisode {
        episode: int(cells[1])?,
        random,
        total_reward,
        outcomes,
        checks,
    };
    Ok((int(cells[0])?, episode))
}
