//! [`Trial`]: one resumable run of the on-line learner in its own folder.
//!
//! The folder holds the episode log (`episodes.jsonl`, one record per episode, with the
//! run's setup beside it; see [`EpisodeLog`]) and a checkpoint of the models
//! (`checkpoint.msgpack`, see [`crate::rl::checkpoint`]). Running a trial first restores
//! the episodes already logged — the checkpoint's without re-fitting, the rest by replay —
//! then runs episodes until the trial has the requested number, appending each to the log
//! before the next starts and checkpointing every [`TrialConfig::checkpoint_every`]
//! episodes and at the end. A trial killed at any point and run again is the same run as
//! one never interrupted, and resuming costs at most `checkpoint_every − 1` re-fits
//! whatever the number of past episodes. A checkpoint that does not fit the log (another
//! run's, or one covering episodes the log lost) is reported and replaced, never trusted.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::ddp::Planner;
use crate::error::{Error, Result};
use crate::rl::learner::OnlineLearner;
use crate::rl::log::{EpisodeLog, EpisodeRecord, TailRepair};
use crate::task::DecomposedTask;

/// How long a trial runs and how often it checkpoints.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrialConfig {
    /// Episodes the trial has when it ends (logged episodes beyond it are not used).
    pub episodes: usize,
    /// A checkpoint every this many episodes, and one at the end; 0 for none (resuming
    /// then replays the whole log).
    pub checkpoint_every: usize,
}

impl TrialConfig {
    /// `episodes` episodes, a checkpoint every 10.
    pub fn new(episodes: usize) -> Self {
        TrialConfig {
            episodes,
            checkpoint_every: 10,
        }
    }
}

/// What happens while a trial runs, in order, for progress displays and warnings.
#[derive(Debug)]
pub enum TrialEvent<'a> {
    /// Opening the log repaired an unterminated last line (that episode runs again).
    Repaired(TailRepair),
    /// The checkpoint was not used, for this reason; the log is replayed instead.
    CheckpointIgnored(&'a Error),
    /// The logged episodes are restored.
    Resumed {
        /// Episodes taken from the checkpoint.
        from_checkpoint: usize,
        /// Episodes replayed (re-fitted) from the log.
        replayed: usize,
    },
    /// An episode ran and was logged; `history` holds all episodes so far.
    Episode {
        /// The new episode.
        record: &'a EpisodeRecord,
        /// Every episode of the trial so far, the new one last.
        history: &'a [EpisodeRecord],
    },
    /// A checkpoint covering this many episodes was written.
    Checkpointed(usize),
}

/// What a finished [`Trial::run`] did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TrialReport {
    /// Episodes taken from the checkpoint.
    pub from_checkpoint: usize,
    /// Logged episodes replayed by re-fitting.
    pub replayed: usize,
    /// Episodes run.
    pub ran: usize,
    /// Why the checkpoint was not used, if one was there and was not.
    pub checkpoint_ignored: Option<String>,
}

/// A trial's folder, opened for writing (its log's lock is held until the value drops).
#[derive(Debug)]
pub struct Trial {
    dir: PathBuf,
    log: EpisodeLog,
}

impl Trial {
    /// The episode log's file name.
    pub const LOG: &'static str = "episodes.jsonl";
    /// The checkpoint's file name.
    pub const CHECKPOINT: &'static str = "checkpoint.msgpack";

    /// Opens (or creates) the trial folder `dir` for a run described by `setup`: takes
    /// the folder's lock, repairs a torn log tail and refuses a log of another setup
    /// ([`EpisodeLog::with_setup`]).
    ///
    /// # Errors
    /// Those of [`EpisodeLog::with_setup`]; I/O errors.
    pub fn open(dir: impl Into<PathBuf>, setup: &impl Serialize) -> Result<Self> {
        let dir = dir.into();
        std::fs::create_dir_all(&dir)?;
        let log = EpisodeLog::with_setup(dir.join(Self::LOG), setup)?;
        Ok(Trial { dir, log })
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The episode log.
    pub fn log(&self) -> &EpisodeLog {
        &self.log
    }

    /// The checkpoint's path in the folder.
    pub fn checkpoint_path(&self) -> PathBuf {
        self.dir.join(Self::CHECKPOINT)
    }

    /// Restores the logged episodes into the fresh `learner`, then runs it on `task` with
    /// `planner` until it has `options.episodes` episodes (see the module docs).
    /// `on_event` hears of each step.
    ///
    /// # Errors
    /// [`Error::InvalidState`] if `learner` has already run episodes; log, checkpoint,
    /// task, model and planner errors. Everything logged before an error is kept, and a
    /// new run resumes from it.
    pub fn run(
        &self,
        learner: &mut OnlineLearner,
        task: &mut dyn DecomposedTask,
        planner: &dyn Planner,
        options: TrialConfig,
        on_event: &mut dyn FnMut(TrialEvent<'_>),
    ) -> Result<TrialReport> {
        if !learner.history().is_empty() {
            return Err(Error::state(
                "trial",
                "the learner has already run episodes; give the trial a fresh one",
            ));
        }
        // The trial holds its folder's lock: any write probe in it is a killed run's.
        crate::fsio::remove_stale_probes(&self.dir)?;
        if let Some(repair) = self.log.repaired() {
            on_event(TrialEvent::Repaired(repair));
        }
        let mut records = self.log.load()?;
        records.truncate(options.episodes);
        let mut report = self.restore(learner, &records, on_event)?;
        let checkpoint = self.checkpoint_path();
        let checkpoints = options.checkpoint_every > 0 && learner.can_checkpoint();
        let mut covered = report.from_checkpoint;
        while learner.history().len() < options.episodes {
            // A read-only or full folder is found before the episode, not after it (on a
            // robot an episode cannot be undone).
            crate::fsio::check_writable(&self.dir, 1 << 16)?;
            let record = learner.run_episode(task, planner)?;
            self.log.append(&record)?;
            report.ran += 1;
            on_event(TrialEvent::Episode {
                record: &record,
                history: learner.history(),
            });
            let done = learner.history().len();
            if checkpoints && done.is_multiple_of(options.checkpoint_every) {
                learner.save_checkpoint(&checkpoint)?;
                covered = done;
                on_event(TrialEvent::Checkpointed(done));
            }
        }
        let done = learner.history().len();
        if checkpoints && covered != done && done > 0 {
            learner.save_checkpoint(&checkpoint)?;
            on_event(TrialEvent::Checkpointed(done));
        }
        Ok(report)
    }

    /// Restores `records` into `learner` ([`OnlineLearner::restore`]) and reports it.
    fn restore(
        &self,
        learner: &mut OnlineLearner,
        records: &[EpisodeRecord],
        on_event: &mut dyn FnMut(TrialEvent<'_>),
    ) -> Result<TrialReport> {
        let restored = learner.restore(records, Some(&self.checkpoint_path()))?;
        if let Some(e) = &restored.checkpoint_ignored {
            on_event(TrialEvent::CheckpointIgnored(e));
        }
        on_event(TrialEvent::Resumed {
            from_checkpoint: restored.from_checkpoint,
            replayed: restored.replayed,
        });
        Ok(TrialReport {
            from_checkpoint: restored.from_checkpoint,
            replayed: restored.replayed,
            ran: 0,
            checkpoint_ignored: restored.checkpoint_ignored.map(|e| e.to_string()),
        })
    }
}

/// The logged episodes of every trial folder `trial_K` in `study`, in the order of `K`
/// (trials without episodes left out): what a study merges into its curves.
///
/// # Errors
/// [`Error::InvalidState`] for a log with duplicate or missing episodes (naming its
/// folder); log and I/O errors.
pub fn load_trials(study: &Path) -> Result<Vec<(usize, Vec<EpisodeRecord>)>> {
    let mut trials = Vec::new();
    for entry in std::fs::read_dir(study)? {
        let path = entry?.path();
        let number = path
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(|n| n.strip_prefix("trial_"))
            .and_then(|k| k.parse::<usize>().ok());
        if let (Some(k), true) = (number, path.is_dir()) {
            let records = EpisodeLog::new(path.join(Trial::LOG)).load()?;
            crate::rl::check_episode_sequence(&records)
                .map_err(|e| Error::state("study", format!("{}: {e}", path.display())))?;
            if !records.is_empty() {
                trials.push((k, records));
            }
        }
    }
    trials.sort_by_key(|t| t.0);
    Ok(trials)
}
