//! Moments of a rectified Gaussian: `relu(p)` for `p ~ N(μ, s)` (the paper's Eq. 9-12 and
//! appendix), with the derivatives the moment propagation and its exact Jacobian need.
//!
//! With `σ = √s`, `t = μ/σ`, `φ` and `Φ` the standard normal density and distribution:
//!
//! ```text
//! Erelu(μ, s) = μ Φ(t) + σ φ(t)                                      (Eq. 9, 11)
//! Vrelu(μ, s) = (μ² + s) Φ(t) + μ σ φ(t) − Erelu²                     (Eq. 10, 12)
//! ∂Erelu/∂μ = Φ(t)                                                    (Eq. 20)
//! ∂Erelu/∂s = φ(t) / (2σ)
//! ∂Vrelu/∂μ = 2 Erelu (1 − Φ(t))
//! ∂Vrelu/∂s = v(t) − t m(t) (1 − Φ(t)),   m = Erelu/σ, v = Vrelu/s
//! ```
//!
//! # Numerics
//! The textbook forms cancel catastrophically in the tails (`μ Φ + σ φ` for `t ≪ 0`, and the
//! variance for `|t|` large). Here everything is written through the Mills ratio
//! `R(u) = (1 − Φ(u))/φ(u)` and two derived tails, for `u = |t| ≥ 0`:
//!
//! ```text
//! g(u) = 1 − u R(u)        (≈ 1/u²)      h(u) = R(u) − u g(u)   (≈ 2/u³)
//! t ≥ 0:  Erelu = μ + σ φ(t) g(t),    Vrelu = s [1 − φ(t)(t g(t) + R(t)) − (φ(t) g(t))²]
//! t < 0:  Erelu = σ φ(u) g(u),        Vrelu = s φ(u) [h(u) − φ(u) g(u)²]
//! ```
//!
//! where every bracket is a sum of like-signed terms or a difference bounded away from
//! cancellation. For `u < 10`, `R` is a degree-18 Chebyshev expansion in `τ = 1/(1 + u/4)`
//! (coefficients computed in 50-digit arithmetic, relative error below `7e-16`) and `φ` uses
//! a branch-free exponential (range reduction by `ln 2`, degree-13 polynomial), so that the
//! whole formula has no branches and loops over a layer's units vectorise
//! ([`rectified_moments_batch`], bit-identical to the scalar calls). Forming `g` and `h`
//! loses at most `u⁴/2` ulps there (below `1e-12` relative). For `u ≥ 10` the asymptotic
//! series of `R` is used (truncated below `1e-17`); the two agree to about `1e-12` at the
//! switch, so there is no cut-off jump. For `|t| > 38.5` the corrections are below the
//! resolution of `f64` and the results are exactly `(μ, s)` or `(0, 0)`. A zero variance
//! `s = 0` gives the deterministic `relu(μ)`; there `∂Erelu/∂s` is defined as 0 (the
//! one-sided limit is 0 for `μ ≠ 0`). The variance is never negative. The test suite checks
//! all four quantities against numerical quadrature to a relative error below `1e-8` for
//! `|t| ≤ 40`, `σ ∈ [1e-12, 1e6]` (measured worst: about `1e-12`).

use std::f64::consts::PI;

mod batch;
pub use batch::{MomentColumns, rectified_moments_batch, rectified_values_batch};

/// Beyond this `|t|` the tail corrections underflow: results are exact limits.
const T_SATURATE: f64 = 38.5;
/// From this `|t|` on, the asymptotic series gives the Mills ratio.
const U_SERIES: f64 = 10.0;

/// The moments of `relu(p)`, `p ~ N(mu, s)`, and their partial derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RectifiedMoments {
    /// `Erelu(μ, s)`.
    pub mean: f64,
    /// `Vrelu(μ, s)`, never negative.
    pub var: f64,
    /// `∂Erelu/∂μ = Φ(μ/σ)`.
    pub dmean_dmu: f64,
    /// `∂Erelu/∂s = φ(μ/σ) / (2σ)`.
    pub dmean_ds: f64,
    /// `∂Vrelu/∂μ`.
    pub dvar_dmu: f64,
    /// `∂Vrelu/∂s`.
    pub dvar_ds: f64,
}

impl RectifiedMoments {
    /// `[mean, var, dmean_dmu, dmean_ds, dvar_dmu, dvar_ds]`.
    pub fn to_array(&self) -> [f64; 6] {
        [
            self.mean,
            self.var,
            self.dmean_dmu,
            self.dmean_ds,
            self.dvar_dmu,
            self.dvar_ds,
        ]
    }
}

/// `Erelu(μ, s)`: the mean of `relu(p)` for `p ~ N(μ, s)`.
pub fn erelu(mu: f64, s: f64) -> f64 {
    rectified_moments(mu, s).mean
}

/// `Vrelu(μ, s)`: the variance of `relu(p)` for `p ~ N(μ, s)`.
pub fn vrelu(mu: f64, s: f64) -> f64 {
    rectified_moments(mu, s).var
}

/// `1/√(2π)`.
const INV_SQRT_2PI: f64 = 0.398_942_280_401_432_7;

/// Standard normal density for `|x| ≤ 37` (the unsaturated range).
#[inline(always)]
fn std_normal_pdf(x: f64) -> f64 {
    exp_nonpositive(-0.5 * x * x) * INV_SQRT_2PI
}

/// Chebyshev coefficients of `R(u) (1 + u/4)` in `x = 2 (τ − τ₀)/(1 − τ₀) − 1`,
/// `τ = 1/(1 + u/4)`, `τ₀ = 2/7` (so `u ∈ [0, 10]` maps to `x ∈ [−1, 1]`). Computed by
/// interpolation at 80 Chebyshev nodes in 50-digit arithmetic (mpmath) and truncated at
/// degree 18; the relative error of `R` is below `7e-16` on `[0, 10]`.
const MILLS_CHEB: [f64; 19] = [
    0.701195498697992,
    0.4385843139069574,
    0.09752480643416298,
    0.014783869491352337,
    0.0012508272704031924,
    -1.0592077290757185e-05,
    -1.4187371176934086e-05,
    -5.764603409780634e-07,
    1.7003722457992984e-07,
    1.0082683574890345e-08,
    -2.632594860099153e-09,
    -1.1102248255469675e-10,
    4.8133972925267274e-11,
    -1.7857387889394087e-13,
    -8.766340416089838e-13,
    6.102397507146538e-14,
    1.2731041161393689e-14,
    -2.3128841676409378e-15,
    -5.3405795518286903e-17,
];

/// The Mills ratio `R(u)` for `0 ≤ u ≤ 10`: branch-free (Clenshaw), so it vectorises.
#[inline(always)]
fn mills_chebyshev(u: f64) -> f64 {
    const TAU0: f64 = 2.0 / 7.0;
    let tau = 1.0 / (1.0 + 0.25 * u);
    let x = 2.0 * (tau - TAU0) / (1.0 - TAU0) - 1.0;
    let (mut b1, mut b2) = (0.0, 0.0);
    for &c in MILLS_CHEB[1..].iter().rev() {
        (b1, b2) = (2.0 * x * b1 - b2 + c, b1);
    }
    (x * b1 - b2 + MILLS_CHEB[0]) * tau
}

/// `e^x` for `−1400 ≤ x ≤ 0`, branch-free so it vectorises: `x = k ln 2 + r`, `|r| ≤ ln2/2`,
/// `e^r` by its degree-13 Taylor polynomial (truncation below `2e-17`), `2^k` from the
/// exponent bits. Within 2 ulp of `f64::exp` on that range (checked in the tests).
#[inline(always)]
fn exp_nonpositive(x: f64) -> f64 {
    const LN2_HI: f64 = 0.693_147_180_369_123_8;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    // Adding 1.5·2^52 rounds to the nearest integer and leaves it in the low mantissa bits.
    const SHIFTER: f64 = 6_755_399_441_055_744.0;
    let kf = x * std::f64::consts::LOG2_E + SHIFTER;
    let k = (kf.to_bits() as i64).wrapping_sub(SHIFTER.to_bits() as i64);
    let kr = kf - SHIFTER;
    let r = (x - kr * LN2_HI) - kr * LN2_LO;
    let mut p = 1.0 / 6_227_020_800.0; // 1/13!
    for d in [
        479_001_600.0,
        39_916_800.0,
        3_628_800.0,
        362_880.0,
        40_320.0,
        5_040.0,
        720.0,
        120.0,
        24.0,
        6.0,
        2.0,
        1.0,
        1.0,
    ] {
        p = p * r + 1.0 / d;
    }
    // 2^k as two factors, so results down to the subnormal range stay representable.
    let k1 = k >> 1;
    let (s1, s2) = (
        f64::from_bits(((k1 + 1023) as u64) << 52),
        f64::from_bits(((k - k1 + 1023) as u64) << 52),
    );
    p * s1 * s2
}

/// Asymptotic series of the Mills ratio and its tails (valid for `u ≥ 10`).
fn mills_series(u: f64) -> (f64, f64, f64) {
    let inv_u2 = 1.0 / (u * u);
    // term_k = (2k − 1)!! / u^{2k}
    let mut term = 1.0;
    let (mut r_sum, mut g_sum, mut h_sum) = (1.0, 0.0, 0.0);
    let mut sign = -1.0;
    for k in 1..60 {
        let kf = k as f64;
        term *= (2.0 * kf - 1.0) * inv_u2;
        r_sum += sign * term;
        g_sum -= sign * term;
        h_sum -= sign * 2.0 * kf * term;
        sign = -sign;
        if term < 1e-18 {
            break;
        }
    }
    (r_sum / u, g_sum, h_sum / u)
}

/// All moments and derivatives of `relu(p)`, `p ~ N(mu, s)`.
///
/// `s` must be finite and `≥ 0` and `mu` finite; callers inside the crate guarantee this.
pub fn rectified_moments(mu: f64, s: f64) -> RectifiedMoments {
    if in_core_range(mu, s) {
        return core_moments(mu, s);
    }
    let sigma = s.sqrt();
    let t = if sigma > 0.0 {
        mu / sigma
    } else {
        f64::INFINITY.copysign(mu)
    };
    if s <= 0.0 || t.abs() > T_SATURATE || !t.is_finite() {
        return saturated(mu, s, t);
    }
    let u = t.abs();
    let (r, g, h) = mills_series(u);
    from_tails(mu, s, sigma, t, r, g, h, std_normal_pdf(u))
}

/// `s > 0` and `|μ/σ| < 10`: the range of the branch-free [`core_moments`].
#[inline(always)]
fn in_core_range(mu: f64, s: f64) -> bool {
    s > 0.0 && mu * mu < U_SERIES * U_SERIES * s
}

/// The moments for `s > 0`, `|t| < 10`, without branches (both sign cases are evaluated and
/// one is selected), so that loops over many units vectorise.
#[inline(always)]
fn core_moments(mu: f64, s: f64) -> RectifiedMoments {
    let sigma = s.sqrt();
    let t = mu / sigma;
    let u = t.abs().min(U_SERIES);
    let r = mills_chebyshev(u);
    let g = 1.0 - u * r;
    let h = r - u * g;
    from_tails(mu, s, sigma, t, r, g, h, std_normal_pdf(u))
}

/// Assembles the moments from `R`, `g`, `h` and `φ` at `u = |t|` (module docs).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn from_tails(
    mu: f64,
    s: f64,
    sigma: f64,
    t: f64,
    r: f64,
    g: f64,
    h: f64,
    pdf: f64,
) -> RectifiedMoments {
    let u = t.abs();
    let q = pdf * r; // 1 − Φ(|t|)
    let pg = pdf * g;
    // t ≥ 0
    let m_pos = t + pg;
    let v_pos = (1.0 - pdf * (t * g + r) - pg * pg).max(0.0);
    // t < 0 (Φ(t) = q)
    let m_neg = pg;
    let v_neg = (pdf * (h - pg * g)).max(0.0);
    let pos = t >= 0.0;
    let (m, v, cdf) = if pos {
        (m_pos, v_pos, 1.0 - q)
    } else {
        (m_neg, v_neg, q)
    };
    let mean = if pos { mu + sigma * pg } else { sigma * m_neg };
    RectifiedMoments {
        mean,
        var: s * v,
        dmean_dmu: cdf,
        dmean_ds: 0.5 * pdf / sigma,
        dvar_dmu: 2.0 * sigma * m * (1.0 - cdf),
        dvar_ds: if pos {
            v - t * m * q
        } else {
            v + u * m * (1.0 - cdf)
        },
    }
}

/// Exact limits for `s = 0` or `|t| > T_SATURATE`, where the tails are below `f64` resolution.
fn saturated(mu: f64, s: f64, t: f64) -> RectifiedMoments {
    if s <= 0.0 && mu == 0.0 {
        // relu at its kink with no spread: value 0, Φ(0) = 1/2, V ≈ s v(0) → slope v(0).
        return RectifiedMoments {
            mean: 0.0,
            var: 0.0,
            dmean_dmu: 0.5,
            dmean_ds: 0.0,
            dvar_dmu: 0.0,
            dvar_ds: 0.5 - 1.0 / (2.0 * PI),
        };
    }
    if t > 0.0 {
        RectifiedMoments {
            mean: mu,
            var: s.max(0.0),
            dmean_dmu: 1.0,
            dmean_ds: 0.0,
            dvar_dmu: 0.0,
            dvar_ds: 1.0,
        }
    } else {
        RectifiedMoments {
            mean: 0.0,
            var: 0.0,
            dmean_dmu: 0.0,
            dmean_ds: 0.0,
            dvar_dmu: 0.0,
            dvar_ds: 0.0,
        }
    }
}

#[cfg(test)]
#[path = "rectified_tests.rs"]
mod tests;
