//! The inference RESULTS.md pre-states (feature `stats`, re-exported by
//! [`crate::stats`]): Holm's step-down correction of a family of p-values, and the
//! paired two one-sided t-tests (TOST) of equivalence within a margin.
//!
//! Holm (1979): sort the `m` p-values, `p_(1) ≤ … ≤ p_(m)`; the adjusted
//! `p̃_(i) = max_{j ≤ i} min(1, (m − j + 1) p_(j))`; reject where `p̃ < α`. It controls the
//! family-wise error rate without assumptions on the tests' dependence.
//!
//! Paired TOST (Schuirmann 1987) on `d = a − b`, `n` pairs, mean `d̄`, standard error
//! `se = sd(d)/√n`, `n − 1` degrees of freedom, margin `Δ > 0`: the null "the arms differ
//! by at least `Δ`" is the union of `mean ≤ −Δ` and `mean ≥ Δ`, tested by
//! `t₁ = (d̄ + Δ)/se` (upper tail) and `t₂ = (d̄ − Δ)/se` (lower tail); `p = max(p₁, p₂)`,
//! and equivalence is shown at level `α` when `p < α`, i.e. when the `1 − 2α` confidence
//! interval of the mean difference lies inside `(−Δ, Δ)`.

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, StudentsT};

use crate::check_finite;
use nnddp::{Error, Result};

/// Holm-adjusted p-values, in the order given (module docs).
///
/// # Errors
/// No p-values, or one outside `[0, 1]`.
pub fn holm_adjust(p: &[f64]) -> Result<Vec<f64>> {
    if p.is_empty() {
        return Err(Error::invalid("p-values", "needs at least one"));
    }
    if let Some(bad) = p.iter().find(|v| !(0.0..=1.0).contains(*v)) {
        return Err(Error::invalid(
            "p-values",
            format!("{bad} is not in [0, 1]"),
        ));
    }
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&i, &j| p[i].total_cmp(&p[j]));
    let mut adjusted = vec![0.0; m];
    let mut running: f64 = 0.0;
    for (rank, &i) in order.iter().enumerate() {
        running = running.max(((m - rank) as f64 * p[i]).min(1.0));
        adjusted[i] = running;
    }
    Ok(adjusted)
}

/// A paired equivalence test (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Equivalence {
    /// Pairs.
    pub n: usize,
    /// The margin `Δ`, in the values' units.
    pub margin: f64,
    /// `d̄ = mean(a − b)`.
    pub mean_difference: f64,
    /// The `1 − 2α` interval of the mean difference for `α = 0.05` (a 90 % interval).
    pub ci90: (f64, f64),
    /// `max(p₁, p₂)`: equivalence within `±Δ` is shown at level `α` when below it.
    pub p: f64,
}

/// The paired differences' count, mean, standard error and `t` distribution (`n − 1`
/// degrees of freedom), after the checks both tests share.
struct PairedMoments {
    n: usize,
    mean: f64,
    se: f64,
    t: StudentsT,
}

fn paired_moments(a: &[f64], b: &[f64], margin: f64) -> Result<PairedMoments> {
    if a.len() != b.len() || a.len() < 2 {
        return Err(Error::invalid(
            "paired values",
            format!(
                "{} and {}: needs two equal-length samples of at least 2",
                a.len(),
                b.len()
            ),
        ));
    }
    check_finite("paired values", a.iter().chain(b))?;
    crate::check_positive("margin", margin)?;
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let n = d.len() as f64;
    let mean = d.iter().sum::<f64>() / n;
    let sd = (d.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let t = StudentsT::new(0.0, 1.0, n - 1.0)
        .map_err(|e| Error::invalid("degrees of freedom", e.to_string()))?;
    Ok(PairedMoments {
        n: d.len(),
        mean,
        se: sd / n.sqrt(),
        t,
    })
}

/// The paired TOST of `a` against `b` within `±margin` (module docs).
///
/// # Errors
/// Fewer than 2 pairs, different lengths, non-finite values, a margin that is not a
/// positive number.
pub fn paired_tost(a: &[f64], b: &[f64], margin: f64) -> Result<Equivalence> {
    let PairedMoments { n, mean, se, t } = paired_moments(a, b, margin)?;
    let (p, ci90) = if se > 0.0 {
        let p1 = t.sf((mean + margin) / se);
        let p2 = t.cdf((mean - margin) / se);
        let q = t.inverse_cdf(0.95);
        (p1.max(p2), (mean - q * se, mean + q * se))
    } else {
        // Every pair differs by the same amount: inside the margin or not, for certain.
        (if mean.abs() < margin { 0.0 } else { 1.0 }, (mean, mean))
    };
    Ok(Equivalence {
        n,
        margin,
        mean_difference: mean,
        ci90,
        p,
    })
}

/// A paired non-inferiority test (module docs: the lower of TOST's two tests).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NonInferiority {
    /// Pairs.
    pub n: usize,
    /// The margin `Δ`, in the values' units.
    pub margin: f64,
    /// `d̄ = mean(a − b)`.
    pub mean_difference: f64,
    /// The lower end of the one-sided 95 % interval of the mean difference.
    pub lower95: f64,
    /// `p₁`: "`a` is not worse than `b` by `Δ` or more" is shown at level `α` when below it.
    pub p: f64,
}

/// The paired test that `a` is not worse than `b` by `margin` or more (higher is better):
/// the null `mean(a − b) ≤ −Δ` against `t₁ = (d̄ + Δ)/se`, upper tail.
///
/// # Errors
/// As [`paired_tost`].
pub fn paired_non_inferiority(a: &[f64], b: &[f64], margin: f64) -> Result<NonInferiority> {
    let PairedMoments { n, mean, se, t } = paired_moments(a, b, margin)?;
    let (p, lower95) = if se > 0.0 {
        (t.sf((mean + margin) / se), mean - t.inverse_cdf(0.95) * se)
    } else {
        (if mean > -margin { 0.0 } else { 1.0 }, mean)
    };
    Ok(NonInferiority {
        n,
        margin,
        mean_difference: mean,
        lower95,
        p,
    })
}
