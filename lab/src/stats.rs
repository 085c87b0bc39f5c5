//! Statistics for comparing learning studies (RESULTS.md): means with percentile
//! bootstrap confidence intervals, and paired tests between two arms whose trials ran on
//! the same seeds — Student's paired t (the t distribution from `statrs`) and the Wilcoxon
//! signed-rank test (exact null distribution, written here because no dependency has it),
//! with the paired effect size `d_z = mean(d) / sd(d)`; Holm's correction of a family of
//! tests and the paired TOST of equivalence ([`holm_adjust`], [`paired_tost`]).

use rand::RngExt;
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, StudentsT};

use crate::check_finite;
use nnddp::{Error, Result};

pub use crate::tost::{
    Equivalence, NonInferiority, holm_adjust, paired_non_inferiority, paired_tost,
};

/// Mean and sample standard deviation (`n − 1`; 0 for one value).
///
/// # Errors
/// No values, or a non-finite one.
pub fn mean_std(values: &[f64]) -> Result<(f64, f64)> {
    check_values("values", values, 1)?;
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    if values.len() == 1 {
        return Ok((mean, 0.0));
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    Ok((mean, var.sqrt()))
}

fn check_values(what: &str, values: &[f64], at_least: usize) -> Result<()> {
    if values.len() < at_least {
        return Err(Error::invalid(
            what,
            format!("needs at least {at_least} values, got {}", values.len()),
        ));
    }
    check_finite(what, values.iter())
}

/// A mean with its confidence interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeanCi {
    /// The sample mean.
    pub mean: f64,
    /// Lower end of the interval.
    pub lower: f64,
    /// Upper end of the interval.
    pub upper: f64,
}

/// The percentile bootstrap interval of the mean at `level` (e.g. 0.95) from `resamples`
/// resamples drawn with `seed`.
///
/// # Errors
/// Fewer than 2 values, a non-finite one, `level` outside `(0, 1)` or fewer than 100
/// resamples.
pub fn bootstrap_mean_ci(
    values: &[f64],
    level: f64,
    resamples: usize,
    seed: u64,
) -> Result<MeanCi> {
    check_values("bootstrap values", values, 2)?;
    if !(level > 0.0 && level < 1.0) {
        return Err(Error::invalid("level", format!("{level} is not in (0, 1)")));
    }
    if resamples < 100 {
        return Err(Error::invalid("resamples", "needs at least 100"));
    }
    let n = values.len();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut means: Vec<f64> = (0..resamples)
        .map(|_| (0..n).map(|_| values[rng.random_range(0..n)]).sum::<f64>() / n as f64)
        .collect();
    means.sort_by(f64::total_cmp);
    let quantile = |q: f64| {
        let pos = q * (resamples - 1) as f64;
        let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
        means[lo] + (means[hi] - means[lo]) * (pos - lo as f64)
    };
    let tail = 0.5 * (1.0 - level);
    Ok(MeanCi {
        mean: values.iter().sum::<f64>() / n as f64,
        lower: quantile(tail),
        upper: quantile(1.0 - tail),
    })
}

/// Paired comparison of `a` against `b` (element `k` of each from the same seed).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairedComparison {
    /// Pairs.
    pub n: usize,
    /// Mean of `a − b`.
    pub mean_difference: f64,
    /// Paired effect size `mean(d) / sd(d)` (infinite sign of the mean when `sd = 0` and the
    /// mean is not 0; 0 when both are 0).
    pub effect_size: f64,
    /// Student's paired t statistic.
    pub t: f64,
    /// Its two-sided p-value (`n − 1` degrees of freedom).
    pub t_p: f64,
    /// The Wilcoxon signed-rank statistic `W+` (sum of the ranks of positive differences;
    /// zero differences dropped, ties given their average rank).
    pub wilcoxon_w: f64,
    /// Its exact two-sided p-value (1 when every difference is zero).
    pub wilcoxon_p: f64,
}

/// Paired t and Wilcoxon signed-rank tests of `a − b`.
///
/// # Errors
/// Different lengths, fewer than 2 pairs, or non-finite values.
pub fn paired_comparison(a: &[f64], b: &[f64]) -> Result<PairedComparison> {
    if a.len() != b.len() {
        return Err(Error::DimensionMismatch {
            what: "paired samples".into(),
            expected: a.len(),
            got: b.len(),
        });
    }
    check_values("paired sample a", a, 2)?;
    check_values("paired sample b", b, 2)?;
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let (mean, sd) = mean_std(&d)?;
    let n = d.len();
    let (t, t_p, effect_size) = if sd > 0.0 {
        let t = mean / (sd / (n as f64).sqrt());
        let dist = StudentsT::new(0.0, 1.0, (n - 1) as f64)
            .map_err(|e| Error::invalid("degrees of freedom", e.to_string()))?;
        (t, 2.0 * dist.cdf(-t.abs()), mean / sd)
    } else if mean == 0.0 {
        (0.0, 1.0, 0.0)
    } else {
        (
            mean.signum() * f64::INFINITY,
            0.0,
            mean.signum() * f64::INFINITY,
        )
    };
    let (wilcoxon_w, wilcoxon_p) = wilcoxon_signed_rank(&d);
    Ok(PairedComparison {
        n,
        mean_difference: mean,
        effect_size,
        t,
        t_p,
        wilcoxon_w,
        wilcoxon_p,
    })
}

/// `(W+, two-sided p)` of the signed-rank test of differences `d`, by the exact null
/// distribution of `W+` over the `2^m` sign patterns of the `m` non-zero ranks (counted on
/// doubled ranks, which are integers even with ties).
fn wilcoxon_signed_rank(d: &[f64]) -> (f64, f64) {
    let mut nonzero: Vec<f64> = d.iter().copied().filter(|v| *v != 0.0).collect();
    if nonzero.is_empty() {
        return (0.0, 1.0);
    }
    nonzero.sort_by(|x, y| x.abs().total_cmp(&y.abs()));
    let m = nonzero.len();
    // Doubled average ranks of |d| (ranks 1..m; ties share their mean).
    let mut doubled = vec![0usize; m];
    let mut i = 0;
    while i < m {
        let mut j = i;
        while j + 1 < m && nonzero[j + 1].abs() == nonzero[i].abs() {
            j += 1;
        }
        for r in doubled.iter_mut().take(j + 1).skip(i) {
            *r = i + j + 2; // 2 · mean of ranks i+1 ..= j+1
        }
        i = j + 1;
    }
    let w2: usize = nonzero
        .iter()
        .zip(&doubled)
        .filter(|(v, _)| **v > 0.0)
        .map(|(_, r)| r)
        .sum();
    let total: usize = doubled.iter().sum();
    // counts[s]: sign patterns whose doubled W+ is s.
    let mut counts = vec![0f64; total + 1];
    counts[0] = 1.0;
    for &r in &doubled {
        for s in (r..=total).rev() {
            counts[s] += counts[s - r];
        }
    }
    let patterns = 2f64.powi(m as i32);
    // Two-sided: the patterns at least as far from the centre as the observed one.
    let centre = total as f64 / 2.0;
    let far = (w2 as f64 - centre).abs();
    let extreme: f64 = counts
        .iter()
        .enumerate()
        .filter(|(s, _)| (*s as f64 - centre).abs() >= far - 1e-9)
        .map(|(_, c)| c)
        .sum();
    (w2 as f64 / 2.0, (extreme / patterns).min(1.0))
}

/// The share of `values` equal to zero (e.g. spill-free episodes).
pub fn zero_share(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.iter().filter(|v| **v == 0.0).count() as f64 / values.len() as f64
}
