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
//! cancellation. In the core range (`u < 10`, `10⁻²⁸⁰ ≤ s ≤ 10²⁸⁰`) one division gives
//! `τ = 1/(1 + u/4)`, `u` and `1/σ` together; `R` is a degree-18 polynomial in `τ` (the
//! Chebyshev interpolant in 50-digit arithmetic, relative error below `7e-16`, evaluated
//! by Horner's scheme with fused multiply-adds) and `φ` uses a branch-free exponential
//! (range reduction by `ln 2`, degree-11 minimax polynomial), so that the whole formula
//! has no branches and loops over a layer's units vectorise ([`rectified_moments_batch`],
//! bit-identical to the scalar calls). A fused multiply-add is exactly rounded, so the
//! results are the same bits with or without FMA hardware (without it, `f64::mul_add` is
//! the C library's `fma`: slower, not different). Forming `g` and `h` loses at most `u⁴/2`
//! ulps there (below `1e-12` relative). Variances outside that range with `u < 10` are
//! scaled by a power of two into it and back, exactly. For `u ≥ 10` the asymptotic
//! series of `R` is used (truncated below `1e-17`); the two agree to about `1e-12` at the
//! switch, so there is no cut-off jump. For `|t| > 38.5` the corrections are below the
//! resolution of `f64` and the results are exactly `(μ, s)` or `(0, 0)`. A zero variance
//! `s = 0` gives the deterministic `relu(μ)`; there `∂Erelu/∂s` is defined as 0 (the
//! one-sided limit is 0 for `μ ≠ 0`). The variance is never negative. The test suite checks
//! all four quantities against numerical quadrature to a relative error below `1e-8` for
//! `|t| ≤ 40`, `σ ∈ [1e-12, 1e6]` (measured worst: about `1e-12`).

use std::f64::consts::PI;

mod batch_kernel;
pub use batch_kernel::{MomentColumns, rectified_moments_batch, rectified_values_batch};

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

/// Coefficients (constant first) of `R(u) (1 + u/4)` as a polynomial in
/// `x = 2 (τ − τ₀)/(1 − τ₀) − 1 = 2.8 τ − 1.8`, `τ = 1/(1 + u/4)`, `τ₀ = 2/7` (so
/// `u ∈ [0, 10]` maps to `x ∈ [−1, 1]`). They are the degree-18 Chebyshev interpolant at 80
/// nodes in 50-digit arithmetic (mpmath), converted exactly to the monomial basis and
/// rounded; their absolute sum is 1.25, so Horner's scheme adds no more than a few ulps.
/// The relative error of `R` is below `7e-16` on `[0, 10]` (checked against 40-digit
/// values in the tests).
const MILLS_POLY: [f64; 19] = [
    0.604935879624252,
    0.3941838722309568,
    0.18478204564979162,
    0.059313803486216204,
    0.01071591281514639,
    -0.00010041809496223714,
    -0.0005006549490666545,
    -4.301002041693168e-05,
    2.549183981106148e-05,
    2.8859851369017617e-06,
    -1.680513749070794e-06,
    -1.0463904724023945e-07,
    1.2648455649880263e-07,
    -5.608106888868631e-09,
    -8.909131633346573e-09,
    1.644019809015584e-09,
    4.486707767123264e-10,
    -1.515771768105165e-10,
    -7.000004430172901e-12,
];

/// The Mills ratio `R(u)` for `0 ≤ u ≤ 10`, given `τ = 1/(1 + u/4)`: Horner's scheme with
/// fused multiply-adds, branch-free, so it vectorises.
#[inline(always)]
fn mills_polynomial(tau: f64) -> f64 {
    let x = tau.mul_add(2.8, -1.8);
    let mut p = MILLS_POLY[18];
    for &c in MILLS_POLY[..18].iter().rev() {
        p = p.mul_add(x, c);
    }
    p * tau
}

/// Coefficients (highest degree first) of the degree-11 near-minimax polynomial of `e^r`
/// on `|r| ≤ ln2/2` (Chebyshev interpolation in 50-digit arithmetic, mpmath); its error
/// is below `4e-18`.
const EXP_POLY: [f64; 12] = [
    2.5110037605963777e-08,
    2.763263963904103e-07,
    2.755724091857897e-06,
    2.4801485482328494e-05,
    0.00019841269890047113,
    0.0013888888952314775,
    0.008333333333319601,
    0.0416666666664881,
    0.1666666666666668,
    0.5000000000000019,
    1.0,
    1.0,
];

/// `1.5·2^52`: adding it rounds to the nearest integer and leaves it in the low mantissa
/// bits.
const SHIFTER: f64 = 6_755_399_441_055_744.0;

/// Range reduction of `e^x`: `x = k ln 2 + r`, `|r| ≤ ln2/2`; returns `e^r` and `k + 1.5·2^52`
/// (whose low mantissa bits hold the integer `k`). Branch-free, so it vectorises.
#[inline(always)]
fn exp_reduced(x: f64) -> (f64, f64) {
    const LN2_HI: f64 = 0.693_147_180_369_123_8;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    let kf = x.mul_add(std::f64::consts::LOG2_E, SHIFTER);
    let kr = kf - SHIFTER;
    let r = (-kr).mul_add(LN2_LO, (-kr).mul_add(LN2_HI, x));
    let mut p = EXP_POLY[0];
    for &c in &EXP_POLY[1..] {
        p = p.mul_add(r, c);
    }
    (p, kf)
}

/// `e^x` for `−1022 ln 2 < x ≤ 0` (no subnormal results), with `2^k` as one factor from the
/// exponent bits: the core range's `−u²/2 ≥ −50`. Within 2 ulp of `f64::exp` there.
#[inline(always)]
fn exp_normal(x: f64) -> f64 {
    let (p, kf) = exp_reduced(x);
    // The shifter's low 12 mantissa bits are zero, so they hold k + 1023 after the add.
    p * f64::from_bits(kf.to_bits().wrapping_add(1023) << 52)
}

/// `e^x` for `−1400 ≤ x ≤ 0`, `2^k` as two factors so that results down to the subnormal
/// range stay representable (the series branch's `−u²/2` down to `−741`). Within 2 ulp of
/// `f64::exp` on that range (checked in the tests).
#[inline(always)]
fn exp_nonpositive(x: f64) -> f64 {
    let (p, kf) = exp_reduced(x);
    let k = (kf.to_bits() as i64).wrapping_sub(SHIFTER.to_bits() as i64);
    let k1 = k >> 1;
    let (s1, s2) = (
        f64::from_bits(((k1 + 1023) as u64) << 52),
        f64::from_bits(((k - k1 + 1023) as u64) << 52),
    );
    p * s1 * s2
}

/// Asymptotic series of the Mills ratio and its tails (valid for `u ≥ 10`).
#[inline(always)]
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
/// Compiled for the CPU's instruction set (so that the fused multiply-adds are
/// instructions, not calls), like the batch kernels.
pub fn rectified_moments(mu: f64, s: f64) -> RectifiedMoments {
    crate::linalg::vectorized(crate::linalg::Isa::detect(), OneUnit { mu, s })
}

/// [`rectified_moments`] as a kernel for [`crate::linalg::vectorized`].
struct OneUnit {
    mu: f64,
    s: f64,
}

impl crate::linalg::Kernel for OneUnit {
    type Output = RectifiedMoments;

    #[inline(always)]
    fn run(self) -> RectifiedMoments {
        moments_inline(self.mu, self.s)
    }
}

/// The body of [`rectified_moments`], inlined into the kernels that call it.
#[inline(always)]
fn moments_inline(mu: f64, s: f64) -> RectifiedMoments {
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
    if let Some(m) = rescaled_core(mu, s) {
        return m;
    }
    let u = t.abs();
    let (r, g, h) = mills_series(u);
    let pdf = exp_nonpositive(-0.5 * u * u) * INV_SQRT_2PI;
    from_tails(mu, s, sigma, 1.0 / sigma, u, r, g, h, pdf)
}

/// Variances outside `[S_MIN, S_MAX]` (where `σ (4σ + |μ|)` could leave the normal range)
/// with `|t| < 10`: the core formulas at `(c μ, c² s)` for a power of two `c`, scaled back
/// exactly (`Erelu` and `∂Vrelu/∂μ` scale as `c`, `Vrelu` as `c²`, `∂Erelu/∂s` as `1/c`).
#[inline(always)]
fn rescaled_core(mu: f64, s: f64) -> Option<RectifiedMoments> {
    let c: f64 = if s < 1.0 {
        2f64.powi(480)
    } else {
        2f64.powi(-480)
    };
    let (mu_c, s_c) = (mu * c, s * c * c);
    if !in_core_range(mu_c, s_c) {
        return None;
    }
    let m = core_moments(mu_c, s_c);
    Some(RectifiedMoments {
        mean: m.mean / c,
        var: m.var / c / c,
        dmean_dmu: m.dmean_dmu,
        dmean_ds: m.dmean_ds * c,
        dvar_dmu: m.dvar_dmu / c,
        dvar_ds: m.dvar_ds,
    })
}

/// The core formulas' range of variances: `σ (4σ + |μ|) ≤ 14 s` and its reciprocal stay
/// normal numbers.
const S_MIN: f64 = 1e-280;
/// See [`S_MIN`].
const S_MAX: f64 = 1e280;

/// `S_MIN ≤ s ≤ S_MAX` and `|μ/σ| < 10`: the range of the branch-free [`core_moments`].
#[inline(always)]
#[allow(clippy::manual_range_contains)] // `contains` would branch
fn in_core_range(mu: f64, s: f64) -> bool {
    // `&`, not `&&`: no branches, so that tests of many units vectorise.
    (s >= S_MIN) & (s <= S_MAX) & (mu * mu < U_SERIES * U_SERIES * s)
}

/// The moments in the core range, without branches (both sign cases are evaluated and one
/// is selected), so that loops over many units vectorise. One division gives both
/// `τ = 1/(1 + u/4) = 4s / (σ (4σ + |μ|))` and `u = |μ|/σ = |μ| (4σ + |μ|) / (σ (4σ + |μ|))`,
/// and `1/σ`.
#[inline(always)]
fn core_moments(mu: f64, s: f64) -> RectifiedMoments {
    let sigma = s.sqrt();
    let a = mu.abs();
    let d = sigma.mul_add(4.0, a);
    let inv = 1.0 / (sigma * d);
    let tau = (4.0 * s) * inv;
    let u = (a * d * inv).min(U_SERIES);
    let r = mills_polynomial(tau);
    let g = (-u).mul_add(r, 1.0);
    let h = (-u).mul_add(g, r);
    let pdf = exp_normal(-0.5 * u * u) * INV_SQRT_2PI;
    from_tails(mu, s, sigma, d * inv, u, r, g, h, pdf)
}

/// Assembles the moments from `R`, `g`, `h` and `φ` at `u = |t|` (module docs), given `σ`
/// and `1/σ`; the sign of `t` is that of `μ`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn from_tails(
    mu: f64,
    s: f64,
    sigma: f64,
    inv_sigma: f64,
    u: f64,
    r: f64,
    g: f64,
    h: f64,
    pdf: f64,
) -> RectifiedMoments {
    let q = pdf * r; // 1 − Φ(|t|)
    let pg = pdf * g;
    // t ≥ 0
    let m_pos = u + pg;
    let v_pos = (-pg)
        .mul_add(pg, (-pdf).mul_add(u.mul_add(g, r), 1.0))
        .max(0.0);
    // t < 0 (Φ(t) = q)
    let m_neg = pg;
    let v_neg = (pdf * (-pg).mul_add(g, h)).max(0.0);
    let pos = mu >= 0.0;
    let (m, v, cdf) = if pos {
        (m_pos, v_pos, 1.0 - q)
    } else {
        (m_neg, v_neg, q)
    };
    let mean = if pos {
        sigma.mul_add(pg, mu)
    } else {
        sigma * m_neg
    };
    RectifiedMoments {
        mean,
        var: s * v,
        dmean_dmu: cdf,
        dmean_ds: 0.5 * pdf * inv_sigma,
        dvar_dmu: 2.0 * sigma * m * (1.0 - cdf),
        dvar_ds: if pos {
            (-u * m).mul_add(q, v)
        } else {
            (u * m).mul_add(1.0 - cdf, v)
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

/// The standard normal upper tail `Q(u) = P(Z > u) = 1 − Φ(u)`, from the Mills ratio:
/// `φ(u) R(u)` for `u ≥ 0` and `1 − φ(|u|) R(|u|)` below (relative error near `1e-15` in
/// the upper tail, absolute near `1e-16` elsewhere). `NaN` for `NaN`.
pub fn normal_upper_tail(u: f64) -> f64 {
    let a = u.abs();
    let r = if a <= 10.0 {
        mills_polynomial(1.0 / (1.0 + a / 4.0))
    } else {
        mills_series(a).0
    };
    let tail = (-0.5 * a * a).exp()
        * std::f64::consts::FRAC_1_SQRT_2
        * 0.5
        * std::f64::consts::FRAC_2_SQRT_PI
        * r;
    if u >= 0.0 { tail } else { 1.0 - tail }
}
