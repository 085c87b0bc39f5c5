//! The optimisers' per-parameter updates over one slice of parameters, with the gradient
//! `g ← g + λ x` (weight decay λ):
//!
//! * Adam (Kingma & Ba 2015): `m ← β₁ m + (1 − β₁) g`, `v ← β₂ v + (1 − β₂) g²`,
//!   `x ← x − (α / c₁) · m / (√(v / c₂) + ε)` with the bias corrections `c = 1 − β^t`;
//! * AdaDelta (Zeiler 2012, Algorithm 1): `E[g²] ← ρ E[g²] + (1 − ρ) g²`,
//!   `Δx = −s √((E[Δx²] + ε) / (E[g²] + ε)) g`, `E[Δx²] ← ρ E[Δx²] + (1 − ρ) Δx²`,
//!   `x ← x + Δx` (the step scaled by `s`).
//!
//! The exact square roots and divisions run on the CPU's divider, which takes 16-32 cycles
//! per 8 lanes: a quarter of a training update (`BENCHMARKS.md`). With AVX-512 the kernels
//! here compute them on the FMA units instead: `r ≈ 1/√u` from the 14-bit estimate
//! `vrsqrt14pd` and two Newton steps `r ← r (3/2 − u r² / 2)`, so `√u = u r`, and
//! `q ≈ 1/d` from `vrcp14pd` and two Newton steps `q ← q + q (1 − d q)`. Each pair of steps
//! takes the relative error from 2⁻¹⁴ to about 2⁻⁵⁰, so an update agrees with the exact one
//! to a few units in the last place (tested over values from subnormal to 1e300, and
//! `u = 0`, whose `0 · ∞` is taken as `√0 = 0`); the accumulators are rounded as in the
//! exact loop, bit for bit. Other CPUs, and the lanes left over at a slice's end, use the
//! exact formulas.

use super::vectorized::Kernel;
use super::{Isa, Kind};

/// The constants of one Adam step.
#[derive(Debug, Clone, Copy)]
pub(crate) struct AdamStep {
    /// `α / c₁`: the step size with the first moment's bias correction.
    pub step: f64,
    /// `1 / c₂`: the second moment's bias correction.
    pub inv_c2: f64,
    /// `(β₁, β₂)`.
    pub betas: (f64, f64),
    /// `ε`.
    pub eps: f64,
    /// The weight decay `λ` added to the gradient (0 for biases).
    pub decay: f64,
}

/// The constants of one AdaDelta step.
#[derive(Debug, Clone, Copy)]
pub(crate) struct AdaDeltaStep {
    /// `ρ`.
    pub rho: f64,
    /// `ε`.
    pub eps: f64,
    /// The step's multiplier `s`.
    pub scale: f64,
    /// The weight decay `λ` added to the gradient (0 for biases).
    pub decay: f64,
}

/// Asserts that the four slices of one layer's parameters have the same length.
fn check_lengths(x: &[f64], g: &[f64], a: &[f64], b: &[f64]) {
    let n = x.len();
    assert!(
        g.len() == n && a.len() == n && b.len() == n,
        "optimiser step: slices differ in length"
    );
}

/// One Adam update of `x` along `g`, with the moments `m`, `v`.
///
/// # Panics
/// If the four slices differ in length (an internal invariant: one layer's parameters).
pub(crate) fn adam_update(
    isa: Isa,
    x: &mut [f64],
    g: &[f64],
    m: &mut [f64],
    v: &mut [f64],
    k: &AdamStep,
) {
    check_lengths(x, g, m, v);
    let done = match isa.kind() {
        // SAFETY: the CPU has AVX-512F (an `Isa` exists only after detection) and the
        // four slices have the same length (checked above).
        #[cfg(target_arch = "x86_64")]
        Kind::Avx512 => unsafe { x86::adam(x, g, m, v, k) },
        _ => 0,
    };
    super::vectorized(
        isa,
        AdamExact {
            x: &mut x[done..],
            g: &g[done..],
            m: &mut m[done..],
            v: &mut v[done..],
            k,
        },
    );
}

/// One AdaDelta update of `x` along `g`, with the running averages `eg2 = E[g²]` and
/// `edx2 = E[Δx²]`.
///
/// # Panics
/// If the four slices differ in length (an internal invariant: one layer's parameters).
pub(crate) fn adadelta_update(
    isa: Isa,
    x: &mut [f64],
    g: &[f64],
    eg2: &mut [f64],
    edx2: &mut [f64],
    k: &AdaDeltaStep,
) {
    check_lengths(x, g, eg2, edx2);
    let done = match isa.kind() {
        // SAFETY: as in `adam_update`.
        #[cfg(target_arch = "x86_64")]
        Kind::Avx512 => unsafe { x86::adadelta(x, g, eg2, edx2, k) },
        _ => 0,
    };
    super::vectorized(
        isa,
        AdaDeltaExact {
            x: &mut x[done..],
            g: &g[done..],
            eg2: &mut eg2[done..],
            edx2: &mut edx2[done..],
            k,
        },
    );
}

/// Adam with an exact square root and division, vectorised by the compiler
/// ([`super::vectorized`]).
struct AdamExact<'a> {
    x: &'a mut [f64],
    g: &'a [f64],
    m: &'a mut [f64],
    v: &'a mut [f64],
    k: &'a AdamStep,
}

impl Kernel for AdamExact<'_> {
    type Output = ();

    #[inline(always)]
    fn run(self) {
        let k = self.k;
        let (beta1, beta2) = k.betas;
        let params = self.x.iter_mut().zip(self.g).zip(self.m.iter_mut());
        for (((x, &g), m), v) in params.zip(self.v.iter_mut()) {
            let g = g + k.decay * *x;
            *m = beta1 * *m + (1.0 - beta1) * g;
            *v = beta2 * *v + (1.0 - beta2) * g * g;
            *x -= k.step * *m / ((*v * k.inv_c2).sqrt() + k.eps);
        }
    }
}

/// AdaDelta with an exact square root and division, vectorised by the compiler
/// ([`super::vectorized`]).
struct AdaDeltaExact<'a> {
    x: &'a mut [f64],
    g: &'a [f64],
    eg2: &'a mut [f64],
    edx2: &'a mut [f64],
    k: &'a AdaDeltaStep,
}

impl Kernel for AdaDeltaExact<'_> {
    type Output = ();

    #[inline(always)]
    fn run(self) {
        let k = self.k;
        let (rho, eps) = (k.rho, k.eps);
        let params = self.x.iter_mut().zip(self.g).zip(self.eg2.iter_mut());
        for (((x, &g), eg2), edx2) in params.zip(self.edx2.iter_mut()) {
            let g = g + k.decay * *x;
            *eg2 = rho * *eg2 + (1.0 - rho) * g * g;
            let dx = -((*edx2 + eps) / (*eg2 + eps)).sqrt() * g * k.scale;
            *edx2 = rho * *edx2 + (1.0 - rho) * dx * dx;
            *x += dx;
        }
    }
}

/// The AVX-512 kernels; each updates the first `8 ⌊n / 8⌋` parameters and returns how many
/// it did.
#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::{
        __m512d, _CMP_EQ_OQ, _mm512_add_pd, _mm512_cmp_pd_mask, _mm512_fmadd_pd, _mm512_fnmadd_pd,
        _mm512_loadu_pd, _mm512_mask_blend_pd, _mm512_mul_pd, _mm512_rcp14_pd, _mm512_rsqrt14_pd,
        _mm512_set1_pd, _mm512_setzero_pd, _mm512_storeu_pd, _mm512_sub_pd,
    };

    use super::{AdaDeltaStep, AdamStep};

    /// `1/√u` to about 2⁻⁵⁰ (infinite for `u = 0`).
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn rsqrt(u: __m512d) -> __m512d {
        let (half, three_halves) = (_mm512_set1_pd(0.5), _mm512_set1_pd(1.5));
        let mut r = _mm512_rsqrt14_pd(u);
        for _ in 0..2 {
            // u r² as (u r) r: no overflow for subnormal u, whose r is near 1e154.
            let ur2 = _mm512_mul_pd(_mm512_mul_pd(u, r), r);
            r = _mm512_mul_pd(r, _mm512_fnmadd_pd(half, ur2, three_halves));
        }
        r
    }

    /// `1/d` to about 2⁻⁵⁰.
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn recip(d: __m512d) -> __m512d {
        let one = _mm512_set1_pd(1.0);
        let mut q = _mm512_rcp14_pd(d);
        for _ in 0..2 {
            q = _mm512_fmadd_pd(q, _mm512_fnmadd_pd(d, q, one), q);
        }
        q
    }

    /// Adam on 8 lanes at a time.
    ///
    /// # Safety
    /// The CPU supports AVX-512F; the four slices have the same length.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn adam(
        x: &mut [f64],
        g: &[f64],
        m: &mut [f64],
        v: &mut [f64],
        k: &AdamStep,
    ) -> usize {
        let n = x.len();
        assert!(g.len() == n && m.len() == n && v.len() == n);
        let body = n - n % 8;
        let (beta1, beta2) = k.betas;
        let (b1, c1) = (_mm512_set1_pd(beta1), _mm512_set1_pd(1.0 - beta1));
        let (b2, c2) = (_mm512_set1_pd(beta2), _mm512_set1_pd(1.0 - beta2));
        let (step, inv_c2) = (_mm512_set1_pd(k.step), _mm512_set1_pd(k.inv_c2));
        let (eps, decay) = (_mm512_set1_pd(k.eps), _mm512_set1_pd(k.decay));
        let zero = _mm512_setzero_pd();
        let mut i = 0;
        while i < body {
            // SAFETY: `i + 8 ≤ body ≤ n`, the length of all four slices, so every
            // unaligned load and store of 8 values starting at `i` stays inside them.
            unsafe {
                // The gradient and the moments as the exact loop rounds them (no fused
                // multiply-adds), so the moments are bit for bit the same.
                let xi = _mm512_loadu_pd(x.as_ptr().add(i));
                let gi =
                    _mm512_add_pd(_mm512_loadu_pd(g.as_ptr().add(i)), _mm512_mul_pd(decay, xi));
                let mi = _mm512_add_pd(
                    _mm512_mul_pd(b1, _mm512_loadu_pd(m.as_ptr().add(i))),
                    _mm512_mul_pd(c1, gi),
                );
                let vi = _mm512_add_pd(
                    _mm512_mul_pd(b2, _mm512_loadu_pd(v.as_ptr().add(i))),
                    _mm512_mul_pd(_mm512_mul_pd(c2, gi), gi),
                );
                _mm512_storeu_pd(m.as_mut_ptr().add(i), mi);
                _mm512_storeu_pd(v.as_mut_ptr().add(i), vi);
                let u = _mm512_mul_pd(vi, inv_c2);
                let root = _mm512_mask_blend_pd(
                    _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(u, zero),
                    _mm512_mul_pd(u, rsqrt(u)),
                    zero,
                );
                let q = recip(_mm512_add_pd(root, eps));
                let xi = _mm512_fnmadd_pd(_mm512_mul_pd(step, mi), q, xi);
                _mm512_storeu_pd(x.as_mut_ptr().add(i), xi);
            }
            i += 8;
        }
        body
    }

    /// AdaDelta on 8 lanes at a time: `t = a · (1/b)`, `√t = t · t^{−1/2}`, with
    /// `a, b ≥ ε > 0` (so `t > 0`).
    ///
    /// # Safety
    /// The CPU supports AVX-512F; the four slices have the same length.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn adadelta(
        x: &mut [f64],
        g: &[f64],
        eg2: &mut [f64],
        edx2: &mut [f64],
        k: &AdaDeltaStep,
    ) -> usize {
        let n = x.len();
        assert!(g.len() == n && eg2.len() == n && edx2.len() == n);
        let body = n - n % 8;
        let (rho, keep) = (_mm512_set1_pd(k.rho), _mm512_set1_pd(1.0 - k.rho));
        let (eps, decay, scale) = (
            _mm512_set1_pd(k.eps),
            _mm512_set1_pd(k.decay),
            _mm512_set1_pd(k.scale),
        );
        let mut i = 0;
        while i < body {
            // SAFETY: as in `adam`.
            unsafe {
                let xi = _mm512_loadu_pd(x.as_ptr().add(i));
                let gi =
                    _mm512_add_pd(_mm512_loadu_pd(g.as_ptr().add(i)), _mm512_mul_pd(decay, xi));
                let e = _mm512_add_pd(
                    _mm512_mul_pd(rho, _mm512_loadu_pd(eg2.as_ptr().add(i))),
                    _mm512_mul_pd(_mm512_mul_pd(keep, gi), gi),
                );
                _mm512_storeu_pd(eg2.as_mut_ptr().add(i), e);
                let d_old = _mm512_loadu_pd(edx2.as_ptr().add(i));
                let a = _mm512_add_pd(d_old, eps);
                let b = _mm512_add_pd(e, eps);
                let ratio = _mm512_mul_pd(a, recip(b));
                let ratio_root = _mm512_mul_pd(ratio, rsqrt(ratio));
                let dx = _mm512_mul_pd(
                    _mm512_mul_pd(_mm512_sub_pd(_mm512_setzero_pd(), ratio_root), gi),
                    scale,
                );
                let d_new = _mm512_add_pd(
                    _mm512_mul_pd(rho, d_old),
                    _mm512_mul_pd(_mm512_mul_pd(keep, dx), dx),
                );
                _mm512_storeu_pd(edx2.as_mut_ptr().add(i), d_new);
                _mm512_storeu_pd(x.as_mut_ptr().add(i), _mm512_add_pd(xi, dx));
            }
            i += 8;
        }
        body
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step(decay: f64) -> AdamStep {
        AdamStep {
            step: 1e-3 / (1.0 - 0.9f64.powi(7)),
            inv_c2: 1.0 / (1.0 - 0.999f64.powi(7)),
            betas: (0.9, 0.999),
            eps: 1e-8,
            decay,
        }
    }

    /// Parameters, gradients and moments spanning the values training meets and beyond:
    /// zero and subnormal second moments, tiny and huge gradients.
    fn inputs(n: usize) -> [Vec<f64>; 4] {
        let scale = |i: usize| {
            10f64
                .powi((i % 41) as i32 * 15 - 310)
                .max(f64::MIN_POSITIVE / 8.0)
        };
        let x = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let g = (0..n)
            .map(|i| {
                if i % 13 == 0 {
                    0.0
                } else {
                    (i as f64 * 1.3).cos() * scale(i).sqrt().min(1e150)
                }
            })
            .collect();
        let m = (0..n).map(|i| (i as f64 * 0.71).sin() * 1e-3).collect();
        let v = (0..n)
            .map(|i| if i % 13 == 0 { 0.0 } else { scale(i + 7) })
            .collect();
        [x, g, m, v]
    }

    #[test]
    fn adam_agrees_with_the_exact_update_to_a_few_ulp_on_every_instruction_set() {
        for decay in [0.0, 1e-2] {
            let k = step(decay);
            let [x0, g, m0, v0] = inputs(1003);
            let (mut xe, mut me, mut ve) = (x0.clone(), m0.clone(), v0.clone());
            AdamExact {
                x: &mut xe,
                g: &g,
                m: &mut me,
                v: &mut ve,
                k: &k,
            }
            .run();
            for isa in crate::linalg::available() {
                let (mut x, mut m, mut v) = (x0.clone(), m0.clone(), v0.clone());
                adam_update(isa, &mut x, &g, &mut m, &mut v, &k);
                assert_eq!((&m, &v), (&me, &ve), "{isa:?}: the moments are exact");
                for i in 0..x.len() {
                    // Compare the steps taken, relative to their size.
                    let (step, exact_step) = (x[i] - x0[i], xe[i] - x0[i]);
                    let tol = 1e-13 * exact_step.abs() + 4.0 * f64::EPSILON * x0[i].abs();
                    assert!(
                        (step - exact_step).abs() <= tol,
                        "{isa:?} i={i}: v={:e} step {step:e} vs {exact_step:e}",
                        v0[i]
                    );
                }
            }
        }
    }

    /// `|a − b| ≤ rel · |b|`, elementwise, naming the first offender.
    fn close(what: &str, a: &[f64], b: &[f64], rel: f64) {
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            assert!(
                (x - y).abs() <= rel * y.abs(),
                "{what} i={i}: {x:e} vs {y:e}"
            );
        }
    }

    #[test]
    fn adadelta_agrees_with_the_exact_update_to_a_few_ulp_on_every_instruction_set() {
        for decay in [0.0, 1e-2] {
            let k = AdaDeltaStep {
                rho: 0.9,
                eps: 1e-6,
                scale: 0.5,
                decay,
            };
            let [x0, g, _, v] = inputs(1003);
            let (eg0, edx0): (Vec<f64>, Vec<f64>) = (
                v.iter().map(|v| v.min(1e200)).collect(),
                v.iter().rev().copied().collect(),
            );
            let (mut xe, mut ege, mut edxe) = (x0.clone(), eg0.clone(), edx0.clone());
            AdaDeltaExact {
                x: &mut xe,
                g: &g,
                eg2: &mut ege,
                edx2: &mut edxe,
                k: &k,
            }
            .run();
            for isa in crate::linalg::available() {
                let (mut x, mut eg, mut edx) = (x0.clone(), eg0.clone(), edx0.clone());
                adadelta_update(isa, &mut x, &g, &mut eg, &mut edx, &k);
                assert_eq!(eg, ege, "{isa:?}: E[g²] is exact");
                let steps = |x: &[f64]| x.iter().zip(&x0).map(|(a, b)| a - b).collect::<Vec<_>>();
                close(&format!("{isa:?} step"), &steps(&x), &steps(&xe), 1e-13);
                close(&format!("{isa:?} E[dx²]"), &edx, &edxe, 1e-13);
            }
        }
    }
}
