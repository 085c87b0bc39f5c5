//! The pull of a plan's predicted state means toward reference states, the ideal phases
//! of the authors' multi-criteria ascent (docs/method.md §7):
//!
//! ```text
//! J_pull = J − w Σ_{k=n+1}^{N} ‖μ_k − r_k‖²,   w ≥ 0
//! ```
//!
//! A [`Pull`] is made by [`Chain::pull`], which checks the weight and every reference
//! against the chain from stage `n`, so an inconsistent one cannot reach a value or a
//! gradient; those check only that the rollout starts where the pull does.

use nalgebra::DVector;

use crate::ddp::chain::{Chain, Rollout};
use crate::error::{Error, Result, check_dim, check_finite};

/// A checked pull toward reference states (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pull<'r> {
    start: usize,
    weight: f64,
    references: &'r [DVector<f64>],
}

impl<'r> Pull<'r> {
    /// The stage `n` whose successors `n+1 … N` the references are for.
    pub fn start(&self) -> usize {
        self.start
    }

    /// The weight `w`.
    pub fn weight(&self) -> f64 {
        self.weight
    }

    /// The reference means `r_{n+1} … r_N`.
    pub fn references(&self) -> &'r [DVector<f64>] {
        self.references
    }

    /// `w Σ_k ‖μ_k − r_k‖²` of a rollout from the pull's stage.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when the rollout starts at another stage.
    pub fn penalty(&self, rollout: &Rollout) -> Result<f64> {
        self.check_start(rollout.start())?;
        let d: f64 = rollout.states()[1..]
            .iter()
            .zip(self.references)
            .map(|(s, r)| (s.mean() - r).norm_squared())
            .sum();
        Ok(self.weight * d)
    }

    /// Checks that a rollout or request starting at `stage` is the pull's.
    pub(crate) fn check_start(&self, stage: usize) -> Result<()> {
        if stage == self.start {
            Ok(())
        } else {
            Err(Error::invalid(
                "pull",
                format!("made for stage {}, used from stage {stage}", self.start),
            ))
        }
    }
}

impl Chain<'_> {
    /// The pull toward `references` (the means of states `start+1 … N`) with weight
    /// `weight`, checked against the chain.
    ///
    /// # Errors
    /// A stage beyond the chain, a weight that is not finite and ≥ 0, a number of references
    /// other than `N − start`, a reference of the wrong dimension or a non-finite one.
    pub fn pull<'r>(
        &self,
        start: usize,
        weight: f64,
        references: &'r [DVector<f64>],
    ) -> Result<Pull<'r>> {
        if start >= self.len() {
            return Err(Error::invalid(
                "pull",
                format!("stage {start} is beyond the chain's {} stages", self.len()),
            ));
        }
        if !(weight.is_finite() && weight >= 0.0) {
            return Err(Error::invalid(
                "pull weight",
                format!("{weight}: must be finite and ≥ 0"),
            ));
        }
        check_dim("reference states", self.len() - start, references.len())?;
        for (i, r) in references.iter().enumerate() {
            let what = format!("reference state {}", start + 1 + i);
            check_dim(&what, self.state_dims()[start + 1 + i], r.len())?;
            check_finite(&what, r.iter())?;
        }
        Ok(Pull {
            start,
            weight,
            references,
        })
    }
}
