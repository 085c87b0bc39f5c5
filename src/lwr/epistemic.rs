//! What an LWR model does not know: the posterior spread of its local mean, from the
//! local effective number of samples.
//!
//! At a point `x` the stored samples `x_n` count as
//!
//! ```text
//! n(x) = Σ_n exp(−½ Σ_i (x_i − x_ni)² / ℓ_i²),   ℓ_i = std_n(x_ni) · (4 / ((D + 2) N))^{1/(D+4)}
//! ```
//!
//! effective samples, with the kernel of a density estimate of the `N` stored inputs
//! (Silverman's rule of thumb for `D` dimensions; inputs that never vary do not count). The prediction's own kernels (module docs of [`crate::lwr`])
//! would not do: each is 0.7 of its sample's distance to the nearest neighbour, so they
//! shrink as the data fill in and sum to about 1 to 2 wherever there are data, however
//! many. Output `d`'s mean is then known as a Gaussian mean is from `n` observations of
//! noise variance `v_d` under a prior of variance `V_d`:
//!
//! ```text
//! σ²_d(x) = 1 / (1 / V_d + n(x) / v_d),    ∂σ_d/∂x = −σ_d³ / (2 v_d) · ∂n/∂x,
//! ∂n/∂x_i = −Σ_n w_n(x) (x_i − x_ni) / ℓ_i²
//! ```
//!
//! `V_d` is the variance of the stored targets (the spread of outputs the model has seen,
//! what it can claim knowing nothing local), and `v_d` the noise variance estimated from
//! nearest-neighbour differences, `v_d = median_n ½ (y_nd − y_{m(n)d})² / 0.4549` with
//! `m(n)` sample `n`'s nearest neighbour (the median of `χ²₁` is 0.4549; the median, so
//! that a few isolated samples, whose differences are the function's change over a long
//! way, do not set it), floored at `1e-12 V_d`. Among dense data `σ_d ≈ √(v_d / n)` falls as the
//! data fill in; far from them `σ_d → √V_d`. Outputs that never vary (`V_d = 0`) have
//! `σ_d = 0`.
//!
//! The spread is the model's epistemic part for exploration
//! ([`crate::rl::Optimism`]) and the episode log; [`Lwr`]'s predicted covariance stays the
//! authors' (docs/method.md §6).

use nalgebra::{DMatrix, DVector};

use crate::ensemble::{EpistemicPoint, MeanAndSpread};
use crate::error::Result;
use crate::lwr::Lwr;
use crate::model::ProcessModel;

/// The floor of the noise variance relative to the targets' (module docs).
const NOISE_FLOOR: f64 = 1e-12;
/// The median of `χ²₁`.
const CHI2_1_MEDIAN: f64 = 0.454_936_423_119_572_8;

/// `V_d` and `v_d` of every output (module docs).
struct Scales {
    prior: DVector<f64>,
    noise: DVector<f64>,
}

impl Lwr {
    /// The mean, the posterior spread of the local mean `σ` (module docs) and, on request,
    /// their Jacobians, at a point.
    ///
    /// # Errors
    /// As [`ProcessModel::predict_point`].
    pub fn epistemic_point(&self, x: &DVector<f64>, with_jacobian: bool) -> Result<EpistemicPoint> {
        let p = self.predict_point(x, with_jacobian)?;
        let scales = self.scales();
        let (n, dn) = self.effective_samples(x, &self.count_lengths(), with_jacobian);
        let std = DVector::from_fn(self.output_dim, |d, _| spread(&scales, d, n));
        let std_jacobian = dn.map(|dn| {
            DMatrix::from_fn(self.output_dim, self.input_dim, |d, i| {
                let s = std[d];
                if s == 0.0 {
                    0.0
                } else {
                    -s.powi(3) / (2.0 * scales.noise[d]) * dn[i]
                }
            })
        });
        Ok(EpistemicPoint {
            mean: p.mean,
            std,
            mean_jacobian: p.jacobian,
            std_jacobian,
        })
    }

    /// The mean and spread at several points (as [`Self::epistemic_point`], without
    /// Jacobians).
    ///
    /// # Errors
    /// As [`ProcessModel::predict_points`].
    pub fn epistemic_points(&self, inputs: &[DVector<f64>]) -> Result<Vec<MeanAndSpread>> {
        let means = self.predict_points(inputs)?;
        let scales = self.scales();
        let lengths = self.count_lengths();
        Ok(means
            .into_iter()
            .zip(inputs)
            .map(|(m, x)| {
                let (n, _) = self.effective_samples(x, &lengths, false);
                let std = DVector::from_fn(self.output_dim, |d, _| spread(&scales, d, n));
                (m, std)
            })
            .collect())
    }

    /// `1 / ℓ_i²` of every input (0 for an input that never varies).
    fn count_lengths(&self) -> Vec<f64> {
        let count = self.design.ncols() as f64;
        let d = self.input_dim as f64;
        let factor = (4.0 / ((d + 2.0) * count)).powf(1.0 / (d + 4.0));
        (0..self.input_dim)
            .map(|i| {
                let row = self.design.row(i);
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

    /// `n(x)` and, on request, `∂n/∂x`, with `inverse_sq` the `1 / ℓ_i²`.
    fn effective_samples(
        &self,
        x: &DVector<f64>,
        inverse_sq: &[f64],
        with_jacobian: bool,
    ) -> (f64, Option<Vec<f64>>) {
        let d = self.input_dim;
        let mut n = 0.0;
        let mut dn = with_jacobian.then(|| vec![0.0; d]);
        for sample in self.design.column_iter() {
            let sq: f64 = (0..d)
                .map(|i| (x[i] - sample[i]).powi(2) * inverse_sq[i])
                .sum();
            let w = (-0.5 * sq).exp();
            n += w;
            if let Some(dn) = dn.as_mut() {
                for (i, g) in dn.iter_mut().enumerate() {
                    *g -= w * (x[i] - sample[i]) * inverse_sq[i];
                }
            }
        }
        (n, dn)
    }

    /// `V_d` and `v_d` over the stored samples.
    fn scales(&self) -> Scales {
        let count = self.targets.ncols() as f64;
        let prior = DVector::from_fn(self.output_dim, |d, _| {
            let row = self.targets.row(d);
            let mean = row.sum() / count;
            row.iter().map(|y| (y - mean).powi(2)).sum::<f64>() / count
        });
        let pairs: Vec<(usize, usize)> = self
            .nearest_index
            .iter()
            .enumerate()
            .filter(|&(_, &m)| m != usize::MAX)
            .map(|(n, &m)| (n, m))
            .collect();
        let noise = DVector::from_fn(self.output_dim, |d, _| {
            let mut halves: Vec<f64> = pairs
                .iter()
                .map(|&(n, m)| 0.5 * (self.targets[(d, n)] - self.targets[(d, m)]).powi(2))
                .collect();
            let v = if halves.is_empty() {
                prior[d]
            } else {
                let mid = halves.len() / 2;
                *halves.select_nth_unstable_by(mid, f64::total_cmp).1 / CHI2_1_MEDIAN
            };
            v.max(NOISE_FLOOR * prior[d])
        });
        Scales { prior, noise }
    }
}

/// `σ_d` for `n` effective samples (zero for an output that never varies).
fn spread(scales: &Scales, d: usize, n: f64) -> f64 {
    let (prior, noise) = (scales.prior[d], scales.noise[d]);
    if prior == 0.0 {
        return 0.0;
    }
    (1.0 / (1.0 / prior + n / noise)).sqrt()
}
