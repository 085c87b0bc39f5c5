//! What a model that interpolates its data does not know: the posterior spread of a local
//! mean, from the local effective number of samples.
//!
//! At a point `x` the stored samples `x_n` count as
//!
//! ```text
//! n(x) = Σ_n exp(−½ Σ_i (x_i − x_ni)² / ℓ_i²),   ℓ_i = std_n(x_ni) · (4 / ((D + 2) N))^{1/(D+4)}
//! ```
//!
//! effective samples, with the kernel of a density estimate of the `N` stored inputs
//! (Silverman's rule of thumb for `D` dimensions; inputs that never vary do not count).
//! Output `d`'s mean is then known as a Gaussian mean is from `n` observations of noise
//! variance `v_d` under a prior of variance `V_d`:
//!
//! ```text
//! σ²_d(x) = 1 / (1 / V_d + n(x) / v_d),    ∂σ_d/∂x = −σ_d³ / (2 v_d) · ∂n/∂x,
//! ∂n/∂x_i = −Σ_n w_n(x) (x_i − x_ni) / ℓ_i²
//! ```
//!
//! `V_d` is the variance of the stored targets (the spread of outputs the model has seen,
//! what it can claim knowing nothing local), and `v_d` the noise variance estimated from
//! nearest-neighbour differences, `v_d = median_n ½ (y_nd − y_{m(n)d})² / 0.4549` with
//! `m(n)` sample `n`'s nearest neighbour under the same lengths `ℓ_i` (the median of `χ²₁`
//! is 0.4549; the median, so that a few isolated samples, whose differences are the
//! function's change over a long way, do not set it), floored at `1e-12 V_d`. Among dense
//! data `σ_d ≈ √(v_d / n)` falls as the data fill in; far from them `σ_d → √V_d`. Outputs
//! that never vary (`V_d = 0`) have `σ_d = 0`.
//!
//! [`DensitySpread`] is built once per data set (`O(N² D)`, the nearest neighbours) and
//! answers a query in `O(N D)`. It is the epistemic part of [`crate::lwr::Lwr`] and of a single
//! [`crate::nn::NnModel`] (for [`crate::rl::Optimism`] and the episode log); an
//! [`crate::Ensemble`]'s is its members' disagreement instead.

use nalgebra::{DMatrix, DVector};

use crate::error::Result;
use crate::model::ProcessModel;
use crate::model::{EpistemicPoint, MeanAndSpread};

/// The floor of the noise variance relative to the targets' (module docs).
const NOISE_FLOOR: f64 = 1e-12;
/// The median of `χ²₁`.
const CHI2_1_MEDIAN: f64 = 0.454_936_423_119_572_8;

/// The posterior spread of a local mean over one data set (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct DensitySpread {
    /// `D × N`: column `n` is `x_n`.
    inputs: DMatrix<f64>,
    /// `1 / ℓ_i²` of every input (0 for an input that never varies).
    inverse_sq: Vec<f64>,
    /// `V_d`.
    prior: DVector<f64>,
    /// `v_d`.
    noise: DVector<f64>,
}

impl DensitySpread {
    /// The spread over the samples `inputs` (`D × N`) and `targets` (`D_y × N`, same `N`).
    ///
    /// # Panics
    /// When the two have different numbers of columns (an internal invariant: both come
    /// from one model's stored samples).
    pub fn new(inputs: DMatrix<f64>, targets: &DMatrix<f64>) -> Self {
        assert_eq!(inputs.ncols(), targets.ncols(), "one target per input");
        let inverse_sq = inverse_squared_lengths(&inputs);
        let nearest = nearest_neighbours(&inputs, &inverse_sq);
        let (prior, noise) = scales(targets, &nearest);
        DensitySpread {
            inputs,
            inverse_sq,
            prior,
            noise,
        }
    }

    /// The spread from samples stored as vectors (as [`Self::new`]; no samples: a spread
    /// of 0 everywhere, as the targets' variance is 0).
    pub fn from_samples(
        inputs: &[DVector<f64>],
        targets: &[DVector<f64>],
        dims: (usize, usize),
    ) -> Self {
        let x = DMatrix::from_fn(dims.0, inputs.len(), |i, n| inputs[n][i]);
        let y = DMatrix::from_fn(dims.1, targets.len(), |d, n| targets[n][d]);
        DensitySpread::new(x, &y)
    }

    /// `σ(x)` and, on request, `∂σ/∂x` (`D_y × D`). `x` has the inputs' dimension (the
    /// caller's model checked it).
    pub fn at(
        &self,
        x: &DVector<f64>,
        with_jacobian: bool,
    ) -> (DVector<f64>, Option<DMatrix<f64>>) {
        let (n, dn) = self.effective_samples(x, with_jacobian);
        let std = DVector::from_fn(self.prior.len(), |d, _| self.spread(d, n));
        let jacobian = dn.map(|dn| {
            DMatrix::from_fn(self.prior.len(), self.inputs.nrows(), |d, i| {
                let s = std[d];
                if s == 0.0 {
                    0.0
                } else {
                    -s.powi(3) / (2.0 * self.noise[d]) * dn[i]
                }
            })
        });
        (std, jacobian)
    }

    /// `n(x)` and, on request, `∂n/∂x`.
    fn effective_samples(&self, x: &DVector<f64>, with_jacobian: bool) -> (f64, Option<Vec<f64>>) {
        let d = self.inputs.nrows();
        let mut n = 0.0;
        let mut dn = with_jacobian.then(|| vec![0.0; d]);
        for sample in self.inputs.column_iter() {
            let sq: f64 = (0..d)
                .map(|i| (x[i] - sample[i]).powi(2) * self.inverse_sq[i])
                .sum();
            let w = (-0.5 * sq).exp();
            n += w;
            if let Some(dn) = dn.as_mut() {
                for (i, g) in dn.iter_mut().enumerate() {
                    *g -= w * (x[i] - sample[i]) * self.inverse_sq[i];
                }
            }
        }
        (n, dn)
    }

    /// `σ_d` for `n` effective samples (zero for an output that never varies).
    fn spread(&self, d: usize, n: f64) -> f64 {
        let (prior, noise) = (self.prior[d], self.noise[d]);
        if prior == 0.0 {
            return 0.0;
        }
        (1.0 / (1.0 / prior + n / noise)).sqrt()
    }
}

/// `1 / ℓ_i²` of every input row of `inputs` (0 for one that never varies).
fn inverse_squared_lengths(inputs: &DMatrix<f64>) -> Vec<f64> {
    let count = inputs.ncols() as f64;
    let d = inputs.nrows() as f64;
    let factor = (4.0 / ((d + 2.0) * count)).powf(1.0 / (d + 4.0));
    inputs
        .row_iter()
        .map(|row| {
            let mean = row.sum() / count;
            let var = row.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / count;
            if var > 0.0 {
                1.0 / (factor * factor * var)
            } else {
                0.0
            }
        })
        .collect()
}

/// Each sample's nearest other sample under the scaled distance (`None` for a lone one).
fn nearest_neighbours(inputs: &DMatrix<f64>, inverse_sq: &[f64]) -> Vec<Option<usize>> {
    let columns: Vec<_> = inputs.column_iter().collect();
    columns
        .iter()
        .enumerate()
        .map(|(n, a)| {
            columns
                .iter()
                .enumerate()
                .filter(|&(m, _)| m != n)
                .map(|(m, b)| {
                    let distance: f64 = (0..a.len())
                        .map(|i| (a[i] - b[i]).powi(2) * inverse_sq[i])
                        .sum();
                    (m, distance)
                })
                .min_by(|(_, b), (_, c)| b.total_cmp(c))
                .map(|(m, _)| m)
        })
        .collect()
}

/// `V_d` and `v_d` of every output row of `targets` (module docs).
fn scales(targets: &DMatrix<f64>, nearest: &[Option<usize>]) -> (DVector<f64>, DVector<f64>) {
    let count = targets.ncols() as f64;
    let prior = DVector::from_fn(targets.nrows(), |d, _| {
        if targets.ncols() == 0 {
            return 0.0;
        }
        let row = targets.row(d);
        let mean = row.sum() / count;
        row.iter().map(|y| (y - mean).powi(2)).sum::<f64>() / count
    });
    let pairs: Vec<(usize, usize)> = nearest
        .iter()
        .enumerate()
        .filter_map(|(n, m)| m.map(|m| (n, m)))
        .collect();
    let noise = DVector::from_fn(targets.nrows(), |d, _| {
        let mut halves: Vec<f64> = pairs
            .iter()
            .map(|&(n, m)| 0.5 * (targets[(d, n)] - targets[(d, m)]).powi(2))
            .collect();
        let v = if halves.is_empty() {
            prior[d]
        } else {
            let mid = halves.len() / 2;
            *halves.select_nth_unstable_by(mid, f64::total_cmp).1 / CHI2_1_MEDIAN
        };
        v.max(NOISE_FLOOR * prior[d])
    });
    (prior, noise)
}

/// A [`DensitySpread`] computed on first use and dropped when the data change: part of a
/// model's state but not of its value (two models with the same data are equal whether or
/// not either has computed it; it is never saved).
#[derive(Debug, Clone, Default)]
pub(crate) struct SpreadCache(std::sync::OnceLock<DensitySpread>);

impl SpreadCache {
    /// The spread, computed by `build` unless it already was.
    pub(crate) fn get_or_build(&self, build: impl FnOnce() -> DensitySpread) -> &DensitySpread {
        self.0.get_or_init(build)
    }

    /// Forgets the spread (the data changed).
    pub(crate) fn clear(&mut self) {
        self.0 = std::sync::OnceLock::new();
    }
}

impl PartialEq for SpreadCache {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// `model`'s mean at a point with `spread`'s `σ` and, on request, both Jacobians (the
/// model checks the point before the spread reads it).
pub(crate) fn epistemic_point(
    model: &dyn ProcessModel,
    spread: &DensitySpread,
    x: &DVector<f64>,
    with_jacobian: bool,
) -> Result<EpistemicPoint> {
    let p = model.predict_point(x, with_jacobian)?;
    let (std, std_jacobian) = spread.at(x, with_jacobian);
    Ok(EpistemicPoint {
        mean: p.mean,
        std,
        mean_jacobian: p.jacobian,
        std_jacobian,
    })
}

/// `model`'s means at several points with `spread`'s `σ` (as [`epistemic_point`]).
pub(crate) fn epistemic_points(
    model: &dyn ProcessModel,
    spread: &DensitySpread,
    inputs: &[DVector<f64>],
) -> Result<Vec<MeanAndSpread>> {
    let means = model.predict_points(inputs)?;
    Ok(means
        .into_iter()
        .zip(inputs)
        .map(|(m, x)| (m, spread.at(x, false).0))
        .collect())
}
