//! Checkpoints of the on-line learner: every process model with its whole training state
//! (networks, optimiser moments, cross-fitting copies, data, fit counters), so that a
//! resumed run continues bit for bit where the checkpoint was taken instead of re-fitting
//! every past episode (replaying costs one re-fit per episode, about a second each on the
//! pouring task). [`OnlineLearner::restore`](crate::rl::OnlineLearner::restore) takes
//! checkpoints.
//!
//! The file is MessagePack (`rmp-serde`, named fields): a network model is about 1.5 M
//! numbers with its training state, 12 MB as 8-byte floats against 30 MB as JSON, and
//! every float is stored exactly. It carries a format tag, the learner's configuration and
//! a key (episode, seed, return) of every episode it covers; a checkpoint is taken only
//! when those keys match the log it is resumed with, and every model passes the same
//! validation as a model file loaded on its own. It ends in a CRC-32 trailer
//! (`crate::checksum`), so a file changed after it was written is ignored (the run
//! replays the log) rather than read with other numbers. It is written atomically
//! ([`crate::fsio::write_atomic`]) and read bounded ([`MAX_CHECKPOINT_BYTES`]).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_dim, check_format};
use crate::model::{LearningModel, ProcessModel};
use crate::rl::config::LearnerConfig;
use crate::rl::log::EpisodeRecord;
use crate::rl::online_model::OnlineModel;

/// The format tag of a checkpoint file.
pub const CHECKPOINT_FORMAT: &str = "nnddp-checkpoint-3";

/// The largest checkpoint that is read (1 GiB; the pouring task's four network models
/// take about 50 MB).
pub const MAX_CHECKPOINT_BYTES: u64 = 1 << 30;

/// What identifies a covered episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(crate) struct EpisodeKey {
    episode: usize,
    seed: u64,
    total_reward: f64,
}

impl EpisodeKey {
    pub(crate) fn of(r: &EpisodeRecord) -> Self {
        EpisodeKey {
            episode: r.episode,
            seed: r.seed,
            total_reward: r.total_reward,
        }
    }

    fn same(&self, other: &EpisodeKey) -> bool {
        self.episode == other.episode
            && self.seed == other.seed
            && self.total_reward.to_bits() == other.total_reward.to_bits()
    }
}

/// One model's state ([`crate::rl::OnlineCapabilities::save_state`]).
#[derive(Serialize, Deserialize)]
struct SavedModel(#[serde(with = "serde_bytes")] Vec<u8>);

#[derive(Serialize)]
struct CheckpointOut<'a> {
    format: &'a str,
    config: &'a LearnerConfig,
    covered: Vec<EpisodeKey>,
    models: Vec<SavedModel>,
}

#[derive(Deserialize)]
struct CheckpointIn {
    format: String,
    config: LearnerConfig,
    covered: Vec<EpisodeKey>,
    models: Vec<SavedModel>,
}

/// Writes the models and the keys of the episodes they learnt from to `path`.
///
/// # Errors
/// [`Error::InvalidParameter`] for a custom model (its owner saves it); serialisation and
/// I/O errors.
pub(crate) fn save(
    path: &Path,
    config: &LearnerConfig,
    history: &[EpisodeRecord],
    models: &[OnlineModel],
) -> Result<()> {
    let models = models
        .iter()
        .enumerate()
        .map(|(k, m)| {
            if !m.can_save_state() {
                return Err(Error::invalid(
                    "checkpoint",
                    format!("model {k} does not save its state"),
                ));
            }
            m.save_state().map(SavedModel)
        })
        .collect::<Result<_>>()?;
    let out = CheckpointOut {
        format: CHECKPOINT_FORMAT,
        config,
        covered: history.iter().map(EpisodeKey::of).collect(),
        models,
    };
    let bytes = rmp_serde::to_vec_named(&out)
        .map_err(|e| Error::Serialization(format!("checkpoint: {e}")))?;
    crate::fsio::write_atomic(path, &crate::checksum::with_trailer(bytes))
}

/// A checkpoint read back and checked against the learner and the log.
pub(crate) struct Loaded {
    /// How many of the log's first episodes it covers.
    pub covered: usize,
    pub models: Vec<OnlineModel>,
}

/// Reads the checkpoint at `path` for a learner with `config` and `current` models (fresh
/// ones, whose kinds and settings the checkpoint's must match), resumed with `records`.
///
/// # Errors
/// [`Error::Serialization`] / [`Error::Malformed`] for an invalid file; [`Error::InvalidState`]
/// for a checkpoint of another configuration, model kind or setting, or one that covers
/// episodes the log does not hold; I/O errors.
pub(crate) fn load(
    path: &Path,
    config: &LearnerConfig,
    current: &[OnlineModel],
    model_of: &[usize],
    records: &[EpisodeRecord],
) -> Result<Loaded> {
    let c = read_checkpoint(path)?;
    if c.config != *config {
        return Err(mismatch(
            path,
            format!("taken with learner settings {:?}, not {config:?}", c.config),
        ));
    }
    check_covered(path, &c.covered, records)?;
    check_dim("checkpoint models", current.len(), c.models.len())?;
    let models = c
        .models
        .into_iter()
        .zip(current)
        .enumerate()
        .map(|(k, (saved, fresh))| restored_model(path, k, saved, fresh))
        .collect::<Result<Vec<OnlineModel>>>()?;
    // Each covered episode gave the model of every process it ran one sample.
    let mut expected = vec![0; models.len()];
    for r in &records[..c.covered.len()] {
        for &m in model_of.iter().take(r.actions.len()) {
            expected[m] += 1;
        }
    }
    if let Some(k) = (0..models.len()).find(|&k| models[k].num_samples() != expected[k]) {
        return Err(mismatch(
            path,
            format!(
                "model {k} holds {} samples, the {} covered episodes gave it {}",
                models[k].num_samples(),
                c.covered.len(),
                expected[k]
            ),
        ));
    }
    Ok(Loaded {
        covered: c.covered.len(),
        models,
    })
}

/// A checkpoint that does not fit the run resuming from it.
fn mismatch(path: &Path, what: String) -> Error {
    Error::state("checkpoint", format!("{}: {what}", path.display()))
}

/// The checkpoint file at `path`, bounded in size, decoded and of this format.
fn read_checkpoint(path: &Path) -> Result<CheckpointIn> {
    let file = crate::fsio::read_bounded_bytes(path, MAX_CHECKPOINT_BYTES)?;
    let bytes = crate::checksum::strip_trailer(&file)
        .map_err(|e| Error::Serialization(format!("{}: {e}", path.display())))?;
    let c: CheckpointIn = rmp_serde::from_slice(bytes).map_err(|e| match e {
        // A file of the right shape whose contents fail validation or do not fit.
        rmp_serde::decode::Error::Syntax(msg) => {
            Error::Serialization(format!("{}: {msg}", path.display()))
        }
        other => Error::Malformed {
            what: format!("checkpoint {}", path.display()),
            source: Box::new(other),
        },
    })?;
    check_format(&c.format, CHECKPOINT_FORMAT)?;
    Ok(c)
}

/// The episodes a checkpoint covers are the log's first ones.
fn check_covered(path: &Path, covered: &[EpisodeKey], records: &[EpisodeRecord]) -> Result<()> {
    if covered.len() > records.len() {
        return Err(mismatch(
            path,
            format!(
                "covers {} episodes, the log holds {}",
                covered.len(),
                records.len()
            ),
        ));
    }
    if let Some(i) = (0..covered.len()).find(|&i| !covered[i].same(&EpisodeKey::of(&records[i]))) {
        return Err(mismatch(
            path,
            format!(
                "episode {i} differs from the log's ({:?} vs {:?})",
                covered[i],
                EpisodeKey::of(&records[i])
            ),
        ));
    }
    Ok(())
}

/// Model `k` from the checkpoint, if it is of the kind and settings of the learner's
/// `fresh` one and of its dimensions.
fn restored_model(
    path: &Path,
    k: usize,
    saved: SavedModel,
    fresh: &OnlineModel,
) -> Result<OnlineModel> {
    let mut model = fresh.try_clone().ok_or_else(|| {
        mismatch(
            path,
            format!("model {k} cannot be copied to restore its state into"),
        )
    })?;
    model.model_mut().load_state(&saved.0).map_err(|e| {
        mismatch(
            path,
            format!("model {k} is not of the learner's kind, settings or dimensions: {e}"),
        )
    })?;
    let what = |io: &str| format!("checkpoint model {k} {io}");
    check_dim(&what("input"), fresh.input_dim(), model.input_dim())?;
    check_dim(&what("output"), fresh.output_dim(), model.output_dim())?;
    Ok(model)
}
