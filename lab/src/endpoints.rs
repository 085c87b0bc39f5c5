//! The endpoints of the pouring studies pre-stated in RESULTS.md ("The paper's loop and the
//! default learner on seeds 3000 onwards"), per trial of an archived arm, matched to the
//! paper's claims: Fig. 7(a) is about how fast the return rises, Fig. 7(b) about spill.
//!
//! * learning speed: the mean return over episodes 20-59;
//! * at the optimum at episode 100: 1 when the mean return over episodes 90-99 is above
//!   `−0.05` (the distance from the best return, 0, that counts as the optimum), else 0;
//! * late spill: the mean of spilled particles per episode over episodes 60-99;
//! * (secondary) the last-20 return, the mean over episodes 80-99.

use crate::archive::{ArchivedEpisode, ArchivedTrial, ArmArchive};
use nnddp::{Error, Result};

/// The return within this distance of the best return, 0, counts as the optimum.
pub const OPTIMUM_TOLERANCE: f64 = 0.05;

/// One endpoint: a name and its value for a trial.
#[derive(Debug, Clone, Copy)]
pub struct Endpoint {
    /// Its name in tables.
    pub name: &'static str,
    /// The episodes `[from, to)` it averages over.
    pub episodes: (usize, usize),
    /// What is averaged.
    pub measure: Measure,
}

/// What an endpoint averages over its episodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Measure {
    /// The episodes' returns.
    Return,
    /// 1 when the mean return is above `−OPTIMUM_TOLERANCE`, else 0.
    AtOptimum,
    /// The archive's first outcome (the pouring study's spilled particles).
    Spill,
}

/// Learning speed: the mean return over episodes 20-59.
pub const LEARNING_SPEED: Endpoint = Endpoint {
    name: "return, episodes 20-59",
    episodes: (20, 60),
    measure: Measure::Return,
};
/// Whether the trial is at the optimum at episode 100 (episodes 90-99).
pub const AT_OPTIMUM: Endpoint = Endpoint {
    name: "at the optimum, episodes 90-99",
    episodes: (90, 100),
    measure: Measure::AtOptimum,
};
/// Late spill: spilled particles per episode over episodes 60-99.
pub const LATE_SPILL: Endpoint = Endpoint {
    name: "spilled particles, episodes 60-99",
    episodes: (60, 100),
    measure: Measure::Spill,
};
/// The last-20 return (secondary).
pub const LAST20_RETURN: Endpoint = Endpoint {
    name: "return, episodes 80-99",
    episodes: (80, 100),
    measure: Measure::Return,
};

impl Endpoint {
    /// The endpoint's value for one trial.
    ///
    /// # Errors
    /// The trial is shorter than the endpoint's episodes.
    pub fn of_trial(&self, trial: &ArchivedTrial) -> Result<f64> {
        let (from, to) = self.episodes;
        let episodes = trial.episodes.get(from..to).ok_or_else(|| {
            Error::invalid(
                "archived trial",
                format!(
                    "trial {} has {} episodes; {} needs {to}",
                    trial.number,
                    trial.episodes.len(),
                    self.name
                ),
            )
        })?;
        let mean = |f: fn(&ArchivedEpisode) -> f64| {
            episodes.iter().map(f).sum::<f64>() / episodes.len() as f64
        };
        let returns = mean(|e| e.total_reward);
        Ok(match self.measure {
            Measure::Return => returns,
            Measure::AtOptimum => f64::from(u8::from(returns > -OPTIMUM_TOLERANCE)),
            Measure::Spill => mean(|e| e.outcomes.first().copied().unwrap_or(f64::NAN)),
        })
    }

    /// The endpoint's values for the trials two arms share, paired by trial number.
    ///
    /// # Errors
    /// No shared trials, or one too short.
    pub fn paired(&self, a: &ArmArchive, b: &ArmArchive) -> Result<(Vec<f64>, Vec<f64>)> {
        self.paired_where(a, b, |_, _| Ok(true))
    }

    /// [`Self::paired`] on the shared trials that `keep` accepts.
    ///
    /// # Errors
    /// No such trials, a trial too short, or `keep`'s error.
    pub fn paired_where(
        &self,
        a: &ArmArchive,
        b: &ArmArchive,
        keep: impl Fn(&ArchivedTrial, &ArchivedTrial) -> Result<bool>,
    ) -> Result<(Vec<f64>, Vec<f64>)> {
        let mut pairs = (Vec::new(), Vec::new());
        for ta in &a.trials {
            let Some(tb) = b.trials.iter().find(|t| t.number == ta.number) else {
                continue;
            };
            if keep(ta, tb)? {
                pairs.0.push(self.of_trial(ta)?);
                pairs.1.push(self.of_trial(tb)?);
            }
        }
        if pairs.0.is_empty() {
            return Err(Error::invalid(
                "archived arms",
                format!(
                    "{} and {} share no trial to pair",
                    a.meta.label, b.meta.label
                ),
            ));
        }
        Ok(pairs)
    }
}
