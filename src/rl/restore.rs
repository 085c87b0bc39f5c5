//! [`OnlineLearner::restore`]: the one way back to a logged run's state. A fresh learner
//! given the run's log (and its checkpoint, when there is one) ends exactly where the run
//! stopped: it takes the checkpoint's models for the episodes the checkpoint covers and
//! replays the rest (adds their samples and re-fits as the loop did), then sets the
//! calibration once from the whole history. A checkpoint that does not fit (another
//! configuration, other model settings, other episodes, a damaged file) is set aside and
//! the whole log replayed, so the result is always the one an uninterrupted run has.

use std::path::Path;

use crate::error::{Error, Result, check_dim};
use crate::rl::checkpoint;
use crate::rl::learner::OnlineLearner;
use crate::rl::log::EpisodeRecord;

/// How [`OnlineLearner::restore`] got back to the log's state.
#[derive(Debug, Default)]
pub struct Restored {
    /// Episodes whose models came from the checkpoint.
    pub from_checkpoint: usize,
    /// Episodes replayed by re-fitting.
    pub replayed: usize,
    /// Why a checkpoint that was there was not used (the log was replayed instead).
    pub checkpoint_ignored: Option<Error>,
}

impl OnlineLearner {
    /// Continues the history with the logged episodes `records`: from the checkpoint at
    /// `checkpoint` for the episodes it covers (when the learner has not run yet, every
    /// model can be checkpointed and the file exists), by replay for the rest, and
    /// recalibrates once. The result equals a run that was never interrupted.
    ///
    /// # Errors
    /// Records that do not continue the history or do not fit the task's dimensions; model
    /// errors while replaying (the learner then holds the episodes replayed before the
    /// failing one). A checkpoint that does not fit is no error: it is reported in
    /// [`Restored::checkpoint_ignored`].
    pub fn restore(
        &mut self,
        records: &[EpisodeRecord],
        checkpoint: Option<&Path>,
    ) -> Result<Restored> {
        let mut restored = Restored::default();
        let usable = checkpoint.filter(|p| {
            self.history.is_empty() && !records.is_empty() && self.can_checkpoint() && p.exists()
        });
        if let Some(path) = usable {
            match self.take_checkpoint(path, records) {
                Ok(n) => restored.from_checkpoint = n,
                Err(e) => restored.checkpoint_ignored = Some(e),
            }
        }
        let rest = &records[restored.from_checkpoint..];
        let replayed = self.replay(rest);
        // The noise scales do not enter training, so setting them once from the history
        // replayed so far is the same as after every episode.
        self.recalibrate()?;
        replayed?;
        restored.replayed = rest.len();
        Ok(restored)
    }

    /// Takes the checkpoint's models and the episodes it covers, or changes nothing.
    fn take_checkpoint(&mut self, path: &Path, records: &[EpisodeRecord]) -> Result<usize> {
        let model_of: Vec<usize> = (0..self.bounds.len())
            .map(|n| self.models.model_of(n))
            .collect();
        let loaded =
            checkpoint::load(path, &self.config, self.models.models(), &model_of, records)?;
        let covered = &records[..loaded.covered];
        for (i, r) in covered.iter().enumerate() {
            self.check_record(i, r)?;
        }
        self.models.replace(loaded.models);
        self.history = covered.to_vec();
        Ok(loaded.covered)
    }

    /// Adds the records' samples and re-fits, episode by episode, as the loop did.
    fn replay(&mut self, records: &[EpisodeRecord]) -> Result<()> {
        for r in records {
            self.check_record(self.history.len(), r)?;
            self.models
                .learn_episode(&r.states, &r.actions, self.config.refit_every)?;
            self.history.push(r.clone());
        }
        Ok(())
    }

    /// Checks that `r` is episode `expected` and has the task's numbers of stages.
    fn check_record(&self, expected: usize, r: &EpisodeRecord) -> Result<()> {
        if r.episode != expected {
            return Err(Error::state(
                "log",
                format!("a record is episode {}, expected {expected}", r.episode),
            ));
        }
        // An episode that ended early has fewer stages.
        let stages = r.actions.len();
        if stages > self.bounds.len() || r.states.len() != stages + 1 {
            return Err(Error::state(
                "log",
                format!(
                    "episode {} has {} states and {stages} actions; the task has {} stages",
                    r.episode,
                    r.states.len(),
                    self.bounds.len()
                ),
            ));
        }
        for (k, x) in r.states.iter().enumerate() {
            check_dim(&format!("logged state {k}"), self.state_dims[k], x.len())?;
        }
        for (k, a) in r.actions.iter().enumerate() {
            check_dim(&format!("logged action {k}"), self.bounds[k].dim(), a.len())?;
        }
        Ok(())
    }
}
