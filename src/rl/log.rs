//! The episode log: one JSON object per line and episode, appended and flushed as each
//! episode ends, so an interrupted run loses at most the episode in progress.
//!
//! What survives what: each record and its newline go to the file in one write, followed
//! by an fsync, so a kill or a full disk can leave at most one unterminated last line. A
//! log opened for writing ([`EpisodeLog::with_setup`]) repairs such a tail: a complete
//! record gets its newline, a fragment is cut off (that episode runs again), and
//! [`EpisodeLog::repaired`] says which; every other line stays strict, and carries a
//! checksum (`crate::checksum`): a line changed after it was written is an error, not
//! a record with other numbers. The writer holds an
//! exclusive lock on the log's folder (a second run on the same trial is refused); the
//! setup file is replaced atomically ([`crate::fsio::write_atomic`]); reads are bounded in
//! size ([`MAX_LOG_BYTES`]).
//!
//! A run resumed from its log must be the same run: [`EpisodeLog::with_setup`] keeps a
//! description of what produced the records (task and learner configuration, model kind,
//! planner settings, crate version) beside the log and refuses to reopen it under another
//! one, naming the first setting that differs.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::ddp::PlanReport;
use crate::error::{Error, Result};
use crate::fsio::{FolderLock, read_bounded, read_bounded_bytes, write_atomic};

/// The largest episode log or setup file that is read (256 MiB; a 100-episode pouring log
/// with its plan reports is a few MB).
pub const MAX_LOG_BYTES: u64 = crate::fsio::MAX_FILE_BYTES;

/// What opening a log for writing did to an unterminated last line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TailRepair {
    /// The last line was a complete record without its newline; the newline was added.
    Completed,
    /// The last line was a fragment of this many bytes; it was cut off.
    Cut {
        /// Bytes removed.
        bytes: usize,
    },
}
use crate::model::FitReport;

/// The model's prediction of a stage's outcome, made before it was executed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PredictionRecord {
    /// `E[x_{n+1}]`.
    pub mean: Vec<f64>,
    /// The diagonal of `cov[x_{n+1}]`.
    pub variance: Vec<f64>,
    /// The factor the model's error std-dev was multiplied by ([`crate::rl::Calibration`];
    /// 1 for an uncalibrated model, and in logs written before calibration existed).
    #[serde(default = "crate::model::unit_noise_scale")]
    pub noise_scale: f64,
    /// The epistemic variance, for a model that knows what it does not know: an
    /// ensemble's `σ²` of the members' spread (a part of [`Self::variance`]), LWR's
    /// posterior variance of its local mean (beside [`Self::variance`], which is the
    /// authors' residual variance); absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub epistemic_variance: Option<Vec<f64>>,
}

/// A model's one-step prediction against what was observed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepCheck {
    /// Observed minus predicted mean, per dimension.
    pub error: Vec<f64>,
    /// `|error| / σ` per dimension (`σ` the predicted std-dev; infinite for `σ = 0` and a
    /// non-zero error, 0 for both zero).
    pub z: Vec<f64>,
    /// The same against the model's own std-dev, before calibration: `z` times the
    /// prediction's [`PredictionRecord::noise_scale`].
    pub model_z: Vec<f64>,
}

impl StepCheck {
    /// Compares `prediction` with the `observed` state.
    pub fn new(prediction: &PredictionRecord, observed: &[f64]) -> Self {
        let error: Vec<f64> = observed
            .iter()
            .zip(&prediction.mean)
            .map(|(o, m)| o - m)
            .collect();
        let z = error
            .iter()
            .zip(&prediction.variance)
            .map(|(e, v)| match (e.abs(), v.max(0.0).sqrt()) {
                (0.0, _) => 0.0,
                (a, s) => a / s,
            })
            .collect::<Vec<f64>>();
        let model_z = z.iter().map(|z| z * prediction.noise_scale).collect();
        StepCheck { error, z, model_z }
    }

    /// The share of dimensions inside the predicted ±2σ.
    pub fn inside_2sigma(&self) -> f64 {
        share_inside_2sigma(&self.z)
    }

    /// The share of dimensions inside the model's own ±2σ, before calibration.
    pub fn model_inside_2sigma(&self) -> f64 {
        share_inside_2sigma(&self.model_z)
    }
}

fn share_inside_2sigma(z: &[f64]) -> f64 {
    z.iter().filter(|&&z| z <= 2.0).count() as f64 / z.len().max(1) as f64
}

/// Wall-clock seconds spent per part of an episode.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Timings {
    /// Executing the task (the simulation or the robot).
    pub task: f64,
    /// Re-training the models.
    pub train: f64,
    /// Planning.
    pub plan: f64,
}

/// One episode of on-line learning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// The episode's index in its run.
    pub episode: usize,
    /// The seed the task was reset with.
    pub seed: u64,
    /// Whether the actions were random (the first episodes, or models not ready).
    pub random: bool,
    /// The observed states `x_0 … x_N`.
    pub states: Vec<Vec<f64>>,
    /// The executed actions `a_0 … a_{N−1}`.
    pub actions: Vec<Vec<f64>>,
    /// For each stage, the model's prediction of the next state (when it could predict).
    pub predictions: Vec<Option<PredictionRecord>>,
    /// `R_k(x_k)` for `k = 0 … N` (`None` where no reward is given).
    pub rewards: Vec<Option<f64>>,
    /// The stage rewards `R_k(x_k, a_k)` for `k = 0 … N−1` (`None` where a stage has
    /// none; empty in logs written before stage rewards existed).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stage_rewards: Vec<Option<f64>>,
    /// The sum of rewards on `x_1 … x_N` and of the stage rewards.
    pub total_reward: f64,
    /// The task's named outcomes (poured, spilled, …).
    pub outcome: Vec<(String, f64)>,
    /// The planners' reports per stage (`None` for random actions).
    pub plans: Vec<Option<PlanReport>>,
    /// How each model re-fit after the episode (updates, losses, stop reason, seconds),
    /// one per model that learnt from the episode, in model order (one per process unless
    /// processes share models).
    #[serde(default)]
    pub fits: Vec<FitReport>,
    /// Where the time went.
    pub timings: Timings,
}

/// `[x; a]` from a record's rows: the input of a stage's model and of its stage reward.
pub(crate) fn stage_input(x: &[f64], a: &[f64]) -> nalgebra::DVector<f64> {
    nalgebra::DVector::from_iterator(x.len() + a.len(), x.iter().chain(a).copied())
}

impl EpisodeRecord {
    /// The one-step check of process `n`'s model in this episode: the observed next state
    /// against the prediction made before the stage ran (`None` where the model could not
    /// predict yet).
    pub fn step_check(&self, n: usize) -> Option<StepCheck> {
        let p = self.predictions.get(n)?.as_ref()?;
        let observed = self.states.get(n + 1)?;
        Some(StepCheck::new(p, observed))
    }

    /// A named outcome.
    pub fn outcome(&self, name: &str) -> Option<f64> {
        self.outcome
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| *v)
    }
}

/// An append-only JSON-lines file of [`EpisodeRecord`]s.
#[derive(Debug, Clone)]
pub struct EpisodeLog {
    path: PathBuf,
    /// The writer's lock on the log's folder ([`EpisodeLog::with_setup`]).
    lock: Option<Arc<FolderLock>>,
    repaired: Option<TailRepair>,
}

impl EpisodeLog {
    /// A log at `path` (created on the first append; existing content is kept). Nothing
    /// checks that existing records came from the same setup; see [`Self::with_setup`].
    pub fn new(path: impl Into<PathBuf>) -> Self {
        EpisodeLog {
            path: path.into(),
            lock: None,
            repaired: None,
        }
    }

    /// What opening the log repaired, if anything (see the module docs).
    pub fn repaired(&self) -> Option<TailRepair> {
        self.repaired
    }

    /// Whether this value holds the writer's lock.
    pub fn is_locked(&self) -> bool {
        self.lock.is_some()
    }

    /// The log at `path` opened for writing by a run described by `setup`, kept in
    /// [`Self::setup_path`]: written when the log is new, compared when it exists. Takes
    /// the exclusive lock of the log's folder and repairs a torn last line first.
    ///
    /// # Errors
    /// [`Error::InvalidState`] if another writer holds the folder, or the log was
    /// started with another setup (the message names the first differing setting) or holds
    /// records but no setup file; [`Error::Serialization`] for an unreadable setup file;
    /// I/O errors.
    pub fn with_setup(path: impl Into<PathBuf>, setup: &impl Serialize) -> Result<Self> {
        let mut log = EpisodeLog::new(path);
        let folder = match log.path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let lock_name = log.path.with_extension("lock").file_name().map_or_else(
            || "episodes.lock".into(),
            |n| n.to_string_lossy().into_owned(),
        );
        log.lock = Some(Arc::new(FolderLock::acquire(&folder, &lock_name)?));
        log.repaired = log.repair_tail()?;
        let wanted = serde_json::to_value(setup)?;
        let setup_path = log.setup_path();
        match read_bounded(&setup_path, MAX_LOG_BYTES) {
            Ok(text) => {
                let stored: serde_json::Value = serde_json::from_str(&text)
                    .map_err(|e| Error::Serialization(format!("{}: {e}", setup_path.display())))?;
                if let Some(difference) = first_difference(&stored, &wanted, "") {
                    return Err(Error::state(
                        "episode log",
                        format!(
                            "{} was written by a run with another setup ({difference}); \
                             resume with the same settings or start in another folder",
                            log.path.display()
                        ),
                    ));
                }
            }
            Err(Error::Io(e)) if e.kind() == std::io::ErrorKind::NotFound => {
                if !log.load()?.is_empty() {
                    return Err(Error::state(
                        "episode log",
                        format!(
                            "{} holds episodes but no setup ({} is missing), so what \
                             produced them cannot be checked; start in another folder",
                            log.path.display(),
                            setup_path.display()
                        ),
                    ));
                }
                write_atomic(
                    &setup_path,
                    serde_json::to_string_pretty(&wanted)?.as_bytes(),
                )?;
            }
            Err(e) => return Err(e),
        }
        Ok(log)
    }

    /// Where [`Self::with_setup`] keeps the setup: the log's path with the extension
    /// `setup.json` (`episodes.jsonl` → `episodes.setup.json`).
    pub fn setup_path(&self) -> PathBuf {
        self.path.with_extension("setup.json")
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends one record and its newline in one write, then fsyncs.
    ///
    /// # Errors
    /// I/O errors (a partial write leaves an unterminated line that the next
    /// [`Self::with_setup`] repairs).
    pub fn append(&self, record: &EpisodeRecord) -> Result<()> {
        let mut line = crate::checksum::to_checked_json(record)?;
        line.push('\n');
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.path)?;
        f.write_all(line.as_bytes())?;
        f.sync_data()?;
        Ok(())
    }

    /// Reads every record; an empty or missing file gives none. An unterminated last line
    /// (a write cut short) is left out; every other line must parse.
    ///
    /// # Errors
    /// [`Error::Serialization`] naming the first malformed line (or one whose
    /// [`PredictionRecord::noise_scale`] is not positive); a log over
    /// [`MAX_LOG_BYTES`]; I/O errors.
    pub fn load(&self) -> Result<Vec<EpisodeRecord>> {
        let bytes = match read_bounded_bytes(&self.path, MAX_LOG_BYTES) {
            Ok(b) => b,
            Err(Error::Io(e)) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(e) => return Err(e),
        };
        let complete = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        let text = std::str::from_utf8(&bytes[..complete]).map_err(|e| {
            Error::Serialization(format!("{}: not UTF-8 text ({e})", self.path.display()))
        })?;
        let mut out = Vec::new();
        for (i, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let bad = |e: &dyn std::fmt::Display| {
                Error::Serialization(format!("{}: line {}: {e}", self.path.display(), i + 1))
            };
            let r: EpisodeRecord = crate::checksum::from_checked_json(line).map_err(|e| bad(&e))?;
            if let Some(p) = r
                .predictions
                .iter()
                .flatten()
                .find(|p| !(p.noise_scale > 0.0 && p.noise_scale.is_finite()))
            {
                return Err(bad(&format!(
                    "noise_scale {} is not a positive number",
                    p.noise_scale
                )));
            }
            out.push(r);
        }
        Ok(out)
    }

    /// Finishes or cuts an unterminated last line (module docs).
    fn repair_tail(&self) -> Result<Option<TailRepair>> {
        let bytes = match read_bounded_bytes(&self.path, MAX_LOG_BYTES) {
            Ok(b) => b,
            Err(Error::Io(e)) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(e),
        };
        if bytes.last().is_none_or(|&b| b == b'\n') {
            return Ok(None);
        }
        let start = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        let tail = &bytes[start..];
        let complete = std::str::from_utf8(tail)
            .ok()
            .and_then(|t| crate::checksum::from_checked_json::<EpisodeRecord>(t).ok())
            .is_some();
        let mut f = std::fs::OpenOptions::new().append(true).open(&self.path)?;
        let repair = if complete {
            f.write_all(b"\n")?;
            TailRepair::Completed
        } else {
            f.set_len(start as u64)?;
            TailRepair::Cut { bytes: tail.len() }
        };
        f.sync_data()?;
        Ok(Some(repair))
    }
}

/// Checks that `records` are episodes `0, 1, …, n − 1` in order, once each.
///
/// # Errors
/// [`Error::InvalidState`] naming the first duplicate, gap or reordering.
pub fn check_episode_sequence(records: &[EpisodeRecord]) -> Result<()> {
    for (i, r) in records.iter().enumerate() {
        if r.episode != i {
            let what = if i > 0 && r.episode < i {
                "a duplicate or reordered episode"
            } else {
                "missing episodes"
            };
            return Err(Error::state(
                "episode log",
                format!("record {i} is episode {} ({what})", r.episode),
            ));
        }
    }
    Ok(())
}

/// The first place where two JSON values differ, as `key.path: old → new`.
fn first_difference(old: &serde_json::Value, new: &serde_json::Value, at: &str) -> Option<String> {
    use serde_json::Value;
    let child = |key: &str| {
        if at.is_empty() {
            key.to_string()
        } else {
            format!("{at}.{key}")
        }
    };
    match (old, new) {
        (Value::Object(a), Value::Object(b)) => {
            let keys = a.keys().chain(b.keys().filter(|k| !a.contains_key(*k)));
            keys.map(|k| {
                (
                    k,
                    a.get(k).unwrap_or(&Value::Null),
                    b.get(k).unwrap_or(&Value::Null),
                )
            })
            .find_map(|(k, x, y)| first_difference(x, y, &child(k)))
        }
        (Value::Array(a), Value::Array(b)) if a.len() == b.len() => a
            .iter()
            .zip(b)
            .enumerate()
            .find_map(|(i, (x, y))| first_difference(x, y, &child(&i.to_string()))),
        _ if old == new => None,
        _ => Some(format!(
            "{}: {old} → {new}",
            if at.is_empty() { "setup" } else { at }
        )),
    }
}
