//! Moments of many units at once ([`rectified_moments_batch`], [`rectified_values_batch`]):
//! the common range through a vectorised, run-time dispatched kernel, the tails and `s = 0`
//! one by one, bit-identical to the scalar [`rectified_moments`](super::rectified_moments).

use super::{RectifiedMoments, core_moments, in_core_range, moments_inline};

/// Moments of many units at once, one column per quantity (structure of arrays).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MomentColumns {
    /// `Erelu`.
    pub mean: Vec<f64>,
    /// `Vrelu`.
    pub var: Vec<f64>,
    /// `∂Erelu/∂μ = Φ`.
    pub dmean_dmu: Vec<f64>,
    /// `∂Erelu/∂s`.
    pub dmean_ds: Vec<f64>,
    /// `∂Vrelu/∂μ`.
    pub dvar_dmu: Vec<f64>,
    /// `∂Vrelu/∂s`.
    pub dvar_ds: Vec<f64>,
}

impl MomentColumns {
    /// Number of units.
    pub fn len(&self) -> usize {
        self.mean.len()
    }

    /// Whether there are no units.
    pub fn is_empty(&self) -> bool {
        self.mean.is_empty()
    }

    fn resize(&mut self, n: usize) {
        for c in [
            &mut self.mean,
            &mut self.var,
            &mut self.dmean_dmu,
            &mut self.dmean_ds,
            &mut self.dvar_dmu,
            &mut self.dvar_ds,
        ] {
            c.resize(n, 0.0);
        }
    }

    fn set(&mut self, i: usize, m: RectifiedMoments) {
        self.mean[i] = m.mean;
        self.var[i] = m.var;
        self.dmean_dmu[i] = m.dmean_dmu;
        self.dmean_ds[i] = m.dmean_ds;
        self.dvar_dmu[i] = m.dvar_dmu;
        self.dvar_ds[i] = m.dvar_ds;
    }
}

/// [`rectified_moments`](super::rectified_moments) for every pair `(mu[i], s[i])`,
/// bit-identical to the scalar calls.
/// The common range is evaluated by a vectorised, run-time dispatched kernel; the tails and
/// `s = 0` are then filled in one by one.
///
/// # Panics
/// If `mu` and `s` differ in length (an internal invariant of the callers).
pub fn rectified_moments_batch(mu: &[f64], s: &[f64], out: &mut MomentColumns) {
    assert_eq!(mu.len(), s.len(), "rectified_moments_batch: lengths differ");
    out.resize(mu.len());
    crate::linalg::vectorized(crate::linalg::Isa::detect(), CoreKernel { mu, s, out });
}

/// The means and variances only of [`rectified_moments_batch`] (what a forward pass
/// without derivatives needs), bit-identical to it; `mean` and `var` are resized to
/// `mu.len()`.
///
/// # Panics
/// If `mu` and `s` differ in length (an internal invariant of the callers).
pub fn rectified_values_batch(mu: &[f64], s: &[f64], mean: &mut Vec<f64>, var: &mut Vec<f64>) {
    assert_eq!(mu.len(), s.len(), "rectified_values_batch: lengths differ");
    mean.resize(mu.len(), 0.0);
    var.resize(mu.len(), 0.0);
    let (mean, var) = (mean.as_mut_slice(), var.as_mut_slice());
    crate::linalg::vectorized(
        crate::linalg::Isa::detect(),
        ValuesKernel { mu, s, mean, var },
    );
}

/// Units tested at a time for the rest of the range.
const CHUNK: usize = 8;

/// The first units of the chunks of [`CHUNK`] units that hold a unit outside the core
/// range (each chunk tested without branches; the core range holds most units).
#[inline(always)]
fn chunks_outside_core<'a>(mu: &'a [f64], s: &'a [f64]) -> impl Iterator<Item = usize> + 'a {
    mu.chunks(CHUNK)
        .zip(s.chunks(CHUNK))
        .enumerate()
        .filter(|(_, (m, v))| {
            m.iter()
                .zip(v.iter())
                .fold(false, |any, (&m, &v)| any | !in_core_range(m, v))
        })
        .map(|(c, _)| c * CHUNK)
}

/// The loops of [`rectified_values_batch`]: the common range, then the rest.
struct ValuesKernel<'a> {
    mu: &'a [f64],
    s: &'a [f64],
    mean: &'a mut [f64],
    var: &'a mut [f64],
}

impl crate::linalg::Kernel for ValuesKernel<'_> {
    type Output = ();

    #[inline(always)]
    fn run(self) {
        let ValuesKernel { mu, s, mean, var } = self;
        let n = mu.len();
        let (mean, var) = (&mut mean[..n], &mut var[..n]);
        for i in 0..n {
            let v = if s[i] > 0.0 { s[i] } else { 1.0 };
            let m = core_moments(mu[i], v);
            (mean[i], var[i]) = (m.mean, m.var);
        }
        // The tails and s = 0, one by one.
        for c in chunks_outside_core(mu, s) {
            for i in c..(c + CHUNK).min(n) {
                if !in_core_range(mu[i], s[i]) {
                    let m = moments_inline(mu[i], s[i]);
                    (mean[i], var[i]) = (m.mean, m.var);
                }
            }
        }
    }
}

/// The loops of [`rectified_moments_batch`], compiled for the CPU by
/// [`crate::linalg::vectorized`]: the common range (vectorised), then the rest.
struct CoreKernel<'a> {
    mu: &'a [f64],
    s: &'a [f64],
    out: &'a mut MomentColumns,
}

impl crate::linalg::Kernel for CoreKernel<'_> {
    type Output = ();

    #[inline(always)]
    fn run(self) {
        let CoreKernel { mu, s, out } = self;
        let n = mu.len();
        let (mean, var) = (&mut out.mean[..n], &mut out.var[..n]);
        let (dmu, dms) = (&mut out.dmean_dmu[..n], &mut out.dmean_ds[..n]);
        let (dvm, dvs) = (&mut out.dvar_dmu[..n], &mut out.dvar_ds[..n]);
        for i in 0..n {
            // Out-of-range units get harmless arguments here and are overwritten afterwards.
            let v = if s[i] > 0.0 { s[i] } else { 1.0 };
            let m = core_moments(mu[i], v);
            (mean[i], var[i], dmu[i], dms[i], dvm[i], dvs[i]) = (
                m.mean,
                m.var,
                m.dmean_dmu,
                m.dmean_ds,
                m.dvar_dmu,
                m.dvar_ds,
            );
        }
        // The tails and s = 0, one by one.
        for c in chunks_outside_core(mu, s) {
            for i in c..(c + CHUNK).min(n) {
                if !in_core_range(mu[i], s[i]) {
                    out.set(i, moments_inline(mu[i], s[i]));
                }
            }
        }
    }
}
