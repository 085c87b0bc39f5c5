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
//! cancellation. `R = √(π/2) erfcx(u/√2)` comes from the scaled complementary error function
//! (the Faddeeva-package algorithm of the `errorfunctions` crate, near machine precision) for `u < 10` (where forming `g` and `h` loses at most
//! `u⁴/2` ulps, i.e. below `1e-12` relative) and from its asymptotic series beyond (truncated
//! below `1e-17`), so the two branches agree to about `1e-12` at the switch: there is no
//! cut-off jump. For `|t| > 38.5` the corrections are below the resolution of `f64` and the
//! results are exactly `(μ, s)` or `(0, 0)`. A zero variance `s = 0` gives the deterministic
//! `relu(μ)`; there `∂Erelu/∂s` is defined as 0 (the one-sided limit is 0 for `μ ≠ 0`).
//! The variance is never negative. The test suite checks all four quantities against
//! numerical quadrature to a relative error below `1e-8` for `|t| ≤ 40`, `σ ∈ [1e-12, 1e6]`.

use std::f64::consts::{FRAC_1_SQRT_2, PI};

use errorfunctions::RealErrorFunctions;

/// `√(π/2)`.
const SQRT_HALF_PI: f64 = 1.253_314_137_315_500_3;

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

/// Standard normal density.
fn std_normal_pdf(x: f64) -> f64 {
    (-0.5 * x * x).exp() * INV_SQRT_2PI
}

/// `(R(u), g(u), h(u))` for `u ≥ 0`; see the module docs.
fn mills_tails(u: f64) -> (f64, f64, f64) {
    if u < U_SERIES {
        // R(u) = (1 − Φ(u))/φ(u) = √(π/2) erfcx(u/√2), with no exponential to evaluate.
        let r = SQRT_HALF_PI * (u * FRAC_1_SQRT_2).erfcx();
        let g = 1.0 - u * r;
        let h = r - u * g;
        (r, g, h)
    } else {
        mills_series(u)
    }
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
    let sigma = s.sqrt();
    let inv_sigma = 1.0 / sigma;
    let t = if sigma > 0.0 {
        mu * inv_sigma
    } else {
        f64::INFINITY.copysign(mu)
    };
    if s <= 0.0 || t.abs() > T_SATURATE || !t.is_finite() {
        return saturated(mu, s, t);
    }
    if t >= 0.0 {
        let (r, g, _) = mills_tails(t);
        let pdf = std_normal_pdf(t);
        let q = pdf * r; // 1 − Φ(t)
        let m = t + pdf * g;
        let v = (1.0 - pdf * (t * g + r) - (pdf * g).powi(2)).max(0.0);
        RectifiedMoments {
            mean: mu + sigma * pdf * g,
            var: s * v,
            dmean_dmu: 1.0 - q,
            dmean_ds: 0.5 * pdf * inv_sigma,
            dvar_dmu: 2.0 * sigma * m * q,
            dvar_ds: v - t * m * q,
        }
    } else {
        let u = -t;
        let (r, g, h) = mills_tails(u);
        let pdf = std_normal_pdf(u);
        let cdf = pdf * r; // Φ(t)
        let m = pdf * g;
        let v = (pdf * (h - pdf * g * g)).max(0.0);
        RectifiedMoments {
            mean: sigma * m,
            var: s * v,
            dmean_dmu: cdf,
            dmean_ds: 0.5 * pdf * inv_sigma,
            dvar_dmu: 2.0 * sigma * m * (1.0 - cdf),
            dvar_ds: v + u * m * (1.0 - cdf),
        }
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
mod tests {
    use super::*;

    #[test]
    fn branches_agree_at_the_series_switch() {
        let (a, b) = (mills_tails(U_SERIES - 1e-9), mills_series(U_SERIES - 1e-9));
        assert!((a.0 / b.0 - 1.0).abs() < 1e-12, "R {a:?} {b:?}");
        assert!((a.1 / b.1 - 1.0).abs() < 1e-11, "g {a:?} {b:?}");
        assert!((a.2 / b.2 - 1.0).abs() < 1e-10, "h {a:?} {b:?}");
    }

    #[test]
    fn zero_variance_is_relu() {
        for mu in [-2.0, -1e-300, 0.0, 1e-300, 3.0] {
            let m = rectified_moments(mu, 0.0);
            assert_eq!(m.mean, mu.max(0.0));
            assert_eq!(m.var, 0.0);
        }
    }
}
