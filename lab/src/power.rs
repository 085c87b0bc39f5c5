//! The power of the pre-stated paired tests at a number of trials, simulated from archived
//! paired differences: a bootstrap of the pairs, which keeps the heavy tails that stuck
//! trials give (a normal approximation would not).
//!
//! From the paired differences `d_1 … d_m` of two archived arms, a simulated study of `n`
//! pairs draws `n` of them with replacement after moving their mean to a chosen true
//! difference `δ` (`d_k − d̄ + δ`), and runs the test:
//!
//! * equivalence power (`δ = 0`): the share of studies whose paired TOST within `±Δ` has
//!   `p < α`;
//! * difference power (`δ = Δ`, a true difference as large as the margin): the share whose
//!   exact two-sided Wilcoxon `p` passes Holm's first and strictest step, `m p < α` for a
//!   family of `m` tests;
//! * observed-difference power (the differences as observed, `δ = d̄`): the same Wilcoxon
//!   test;
//! * non-inferiority power (the differences as observed, `δ = d̄`): the share whose
//!   one-sided `p` is below `α`.

use rand::RngExt;
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::stats::{paired_comparison, paired_non_inferiority, paired_tost};
use nnddp::{Error, Result};

/// How studies are simulated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PowerSetup {
    /// Simulated studies per figure.
    pub draws: usize,
    /// The seed of the draws.
    pub seed: u64,
    /// The level `α`.
    pub alpha: f64,
    /// Tests in the family (Holm's first step divides `α` by it).
    pub family: usize,
}

impl Default for PowerSetup {
    fn default() -> Self {
        Self {
            draws: 2000,
            seed: 0,
            alpha: 0.05,
            family: 1,
        }
    }
}

/// Which test a power figure is for.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum PowerOf {
    /// The paired TOST within `±margin`, at a true difference of 0.
    Equivalence {
        /// `Δ`.
        margin: f64,
    },
    /// The Wilcoxon test under Holm's first step, at a true difference of `shift`.
    Difference {
        /// `δ`.
        shift: f64,
    },
    /// The Wilcoxon test under Holm's first step, at the observed difference.
    ObservedDifference,
    /// The one-sided non-inferiority test within `margin`, at the observed difference.
    NonInferiority {
        /// `Δ`.
        margin: f64,
    },
}

/// The share of `setup.draws` simulated studies of `n` pairs, drawn from the paired
/// differences `d`, in which `test` succeeds (module docs).
///
/// # Errors
/// Fewer than 2 differences or 2 pairs, a non-finite difference, no draws, or an `α`
/// outside `(0, 1)`.
pub fn power(d: &[f64], n: usize, test: PowerOf, setup: &PowerSetup) -> Result<f64> {
    if d.len() < 2 || n < 2 || setup.draws == 0 || setup.family == 0 {
        return Err(Error::invalid(
            "power",
            format!(
                "needs at least 2 differences ({}), 2 pairs ({n}), a draw and a family",
                d.len()
            ),
        ));
    }
    if !(setup.alpha > 0.0 && setup.alpha < 1.0) {
        return Err(Error::invalid(
            "alpha",
            format!("{} is not in (0, 1)", setup.alpha),
        ));
    }
    crate::check_finite("paired differences", d)?;
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    let shift = match test {
        PowerOf::Equivalence { .. } => -mean,
        PowerOf::Difference { shift } => shift - mean,
        PowerOf::ObservedDifference | PowerOf::NonInferiority { .. } => 0.0,
    };
    let zeros = vec![0.0; n];
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(setup.seed);
    let mut hits = 0usize;
    for _ in 0..setup.draws {
        let sample: Vec<f64> = (0..n)
            .map(|_| d[rng.random_range(0..d.len())] + shift)
            .collect();
        let hit = match test {
            PowerOf::Equivalence { margin } => {
                paired_tost(&sample, &zeros, margin)?.p < setup.alpha
            }
            PowerOf::Difference { .. } | PowerOf::ObservedDifference => {
                paired_comparison(&sample, &zeros)?.wilcoxon_p * (setup.family as f64) < setup.alpha
            }
            PowerOf::NonInferiority { margin } => {
                paired_non_inferiority(&sample, &zeros, margin)?.p < setup.alpha
            }
        };
        hits += usize::from(hit);
    }
    Ok(hits as f64 / setup.draws as f64)
}
