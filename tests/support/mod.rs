//! Shared helpers: quadrature of Gaussian tails, random networks, Monte Carlo moments.

#![allow(dead_code)]

use nalgebra::{DMatrix, DVector};
use nnddp::nn::{Init, Mlp};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::{Distribution, StandardNormal};

pub fn rng(seed: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(seed)
}

pub fn std_normal_pdf(x: f64) -> f64 {
    (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

/// `∫_0^L f(y) e^{−a y − y²/2} dy` for `a ≥ 0`, `L` where the weight is below `e^{−60}`.
fn weighted_tail(a: f64, f: impl Fn(f64) -> f64) -> f64 {
    let end = -a + (a * a + 120.0).sqrt();
    let g = |y: f64| f(y) * (-a * y - 0.5 * y * y).exp();
    // Split so the double-exponential rule resolves the scale 1/a near the origin.
    let knee = (1.0 / a.max(1.0)).min(end);
    quadrature::double_exponential::integrate(g, 0.0, knee, 1e-17).integral
        + quadrature::double_exponential::integrate(g, knee, end, 1e-17).integral
}

/// `∫_a^∞ f(w) φ(w) dw` by quadrature, accurate in relative terms for tails (`a ≫ 0`).
pub fn gauss_upper(a: f64, f: impl Fn(f64) -> f64) -> f64 {
    if a >= 0.0 {
        std_normal_pdf(a) * weighted_tail(a, |y| f(a + y))
    } else {
        let g = |w: f64| f(w) * std_normal_pdf(w);
        quadrature::double_exponential::integrate(g, a, 0.0, 1e-17).integral
            + std_normal_pdf(0.0) * weighted_tail(0.0, &f)
    }
}

/// `Φ(x)` by quadrature.
pub fn gauss_cdf(x: f64) -> f64 {
    if x <= 0.0 {
        gauss_upper(-x, |_| 1.0)
    } else {
        1.0 - gauss_upper(x, |_| 1.0)
    }
}

/// Reference moments of relu(p), p ~ N(mu, s), by quadrature:
/// (mean, var, ∂mean/∂mu, ∂mean/∂s).
pub fn relu_moments_by_quadrature(mu: f64, s: f64) -> (f64, f64, f64, f64) {
    let sigma = s.sqrt();
    let t = mu / sigma;
    let a = -t; // relu(mu + sigma w) > 0  ⇔  w > a
    let m = gauss_upper(a, |w| w - a);
    let centred = gauss_upper(a, |w| (w - a - m).powi(2));
    let v = m * m * gauss_cdf(a) + centred;
    let d_mu = gauss_cdf(t);
    let d_s = gauss_upper(t.abs(), |w| w) / (2.0 * sigma);
    (sigma * m, s * v, d_mu, d_s)
}

/// The test network: 16 → 200×3 → 4, `W ~ N(0, 1/fan_in)`, `b ~ U[-1, 1]`.
pub fn test_network(seed: u64, sizes: &[usize]) -> Mlp {
    Mlp::random(sizes, Init::MEAN_NET, &mut rng(seed)).unwrap()
}

/// Monte-Carlo mean and covariance of `net(x)`, `x ~ N(mu, diag(std²))`.
pub fn monte_carlo(
    net: &Mlp,
    mu: &DVector<f64>,
    std: f64,
    samples: usize,
    seed: u64,
) -> (DVector<f64>, DMatrix<f64>) {
    let mut r = rng(seed);
    let dy = net.output_dim();
    let chunk = 5000;
    let mut sum = DVector::zeros(dy);
    let mut outer = DMatrix::zeros(dy, dy);
    let mut shift: Option<DVector<f64>> = None;
    let mut done = 0;
    while done < samples {
        let n = chunk.min(samples - done);
        let x = DMatrix::from_fn(mu.len(), n, |i, _| {
            mu[i] + std * <StandardNormal as Distribution<f64>>::sample(&StandardNormal, &mut r)
        });
        let y = net.forward_batch(&x).unwrap();
        let s = shift
            .get_or_insert_with(|| y.column(0).into_owned())
            .clone();
        for col in y.column_iter() {
            let d = col - &s;
            sum += &d;
            outer += &d * d.transpose();
        }
        done += n;
    }
    let n = samples as f64;
    let mean_d = &sum / n;
    let cov = (outer / n - &mean_d * mean_d.transpose()) * (n / (n - 1.0));
    (mean_d + shift.unwrap(), cov)
}

/// Central finite-difference Jacobian of `f` at `x` with step `h`.
pub fn finite_difference(
    f: impl Fn(&DVector<f64>) -> DVector<f64>,
    x: &DVector<f64>,
    h: f64,
) -> DMatrix<f64> {
    let dy = f(x).len();
    let mut j = DMatrix::zeros(dy, x.len());
    for c in 0..x.len() {
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[c] += h;
        xm[c] -= h;
        let d = (f(&xp) - f(&xm)) / (2.0 * h);
        j.set_column(c, &d);
    }
    j
}

/// `max |a − b| / max |b|`.
pub fn rel_max_error(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).amax() / b.amax()
}

/// A one-process chain of 1-D states with a reward on `x_1` only.
pub fn one_stage_chain<'a>(
    model: &'a dyn nnddp::ProcessModel,
    bounds: &'a nnddp::task::ActionBounds,
    reward: &'a dyn nnddp::task::Reward,
) -> nnddp::ddp::Chain<'a> {
    nnddp::ddp::Chain::new(
        &[1, 1],
        vec![nnddp::ddp::Process { model, bounds }],
        vec![None, Some(reward)],
    )
    .unwrap()
}

/// Inside `impl ProcessModel for W`: `input_dim`, `output_dim` and `can_predict` of the
/// wrapped model `self.0` (the part every test wrapper forwards unchanged).
macro_rules! forward_dims {
    () => {
        fn input_dim(&self) -> usize {
            self.0.input_dim()
        }
        fn output_dim(&self) -> usize {
            self.0.output_dim()
        }
        fn can_predict(&self) -> bool {
            self.0.can_predict()
        }
    };
}
pub(crate) use forward_dims;

/// `LearningModel` for the wrapper `$wrapper`, forwarded to the wrapped model `self.0`.
macro_rules! forward_learning {
    ($wrapper:ty) => {
        impl nnddp::LearningModel for $wrapper {
            fn add_sample(
                &mut self,
                x: &nalgebra::DVector<f64>,
                y: &nalgebra::DVector<f64>,
            ) -> nnddp::Result<()> {
                self.0.add_sample(x, y)
            }
            fn fit(&mut self) -> nnddp::Result<nnddp::FitReport> {
                self.0.fit()
            }
            fn num_samples(&self) -> usize {
                self.0.num_samples()
            }
        }
    };
}
pub(crate) use forward_learning;
