//! Small dense kernels for the matrix-vector shapes of moment propagation.
//!
//! nalgebra hands large matrix-matrix products to `matrixmultiply`, which picks AVX/FMA
//! kernels at run time. Matrix-vector products and the thin `Wᵀ Λ` products of the Jacobian
//! pass (Λ with `D_y ≤ 5` columns) stay on nalgebra's portable loops, which compile to SSE2
//! for a default build. The kernels here are compiled for several instruction sets with
//! `multiversion` and dispatched at run time, so users get AVX2/FMA (or AVX-512) speed
//! without `-C target-cpu=native`.

use multiversion::multiversion;
use multiversion::target::target_cfg;
use nalgebra::DMatrix;

/// `y = W x` for a column-major `W` (`n_out × n_in`); `y` has length `n_out`.
pub(crate) fn gemv(w: &DMatrix<f64>, x: &[f64], y: &mut [f64]) {
    debug_assert_eq!(w.ncols(), x.len());
    debug_assert_eq!(w.nrows(), y.len());
    gemv_kernel(w.as_slice(), w.nrows(), x, y);
}

#[multiversion(targets("x86_64+avx2+fma", "x86_64+avx", "aarch64+neon"))]
fn gemv_kernel(w: &[f64], nrows: usize, x: &[f64], y: &mut [f64]) {
    #[target_cfg(target_feature = "fma")]
    #[inline(always)]
    fn madd(a: f64, b: f64, c: f64) -> f64 {
        a.mul_add(b, c)
    }
    #[target_cfg(not(target_feature = "fma"))]
    #[inline(always)]
    fn madd(a: f64, b: f64, c: f64) -> f64 {
        a * b + c
    }
    y.fill(0.0);
    let col = |j: usize| &w[j * nrows..(j + 1) * nrows];
    let mut j = 0;
    // Four columns per pass over y keeps y's loads and stores to a quarter.
    while j + 4 <= x.len() {
        let (c0, c1, c2, c3) = (col(j), col(j + 1), col(j + 2), col(j + 3));
        let (x0, x1, x2, x3) = (x[j], x[j + 1], x[j + 2], x[j + 3]);
        for i in 0..nrows {
            let acc = madd(c0[i], x0, madd(c1[i], x1, y[i]));
            y[i] = madd(c2[i], x2, madd(c3[i], x3, acc));
        }
        j += 4;
    }
    while j < x.len() {
        let (c0, x0) = (col(j), x[j]);
        for i in 0..nrows {
            y[i] = madd(c0[i], x0, y[i]);
        }
        j += 1;
    }
}

/// `y = W x` and `s = (W ∘ W) v` in one pass over `W`, squaring on the fly: the mean and
/// variance products of a diagonal propagation step share the loads of `W`.
pub(crate) fn gemv_mean_var(w: &DMatrix<f64>, x: &[f64], v: &[f64], y: &mut [f64], s: &mut [f64]) {
    debug_assert!(w.ncols() == x.len() && x.len() == v.len());
    debug_assert!(w.nrows() == y.len() && y.len() == s.len());
    gemv_mean_var_kernel(w.as_slice(), w.nrows(), x, v, y, s);
}

#[multiversion(targets("x86_64+avx2+fma", "x86_64+avx", "aarch64+neon"))]
fn gemv_mean_var_kernel(
    w: &[f64],
    nrows: usize,
    x: &[f64],
    v: &[f64],
    y: &mut [f64],
    s: &mut [f64],
) {
    #[target_cfg(target_feature = "fma")]
    #[inline(always)]
    fn madd(a: f64, b: f64, c: f64) -> f64 {
        a.mul_add(b, c)
    }
    #[target_cfg(not(target_feature = "fma"))]
    #[inline(always)]
    fn madd(a: f64, b: f64, c: f64) -> f64 {
        a * b + c
    }
    y.fill(0.0);
    s.fill(0.0);
    let col = |j: usize| &w[j * nrows..(j + 1) * nrows];
    let mut j = 0;
    // Four columns per pass keeps the loads and stores of y and s to a quarter.
    while j + 4 <= x.len() {
        let (c0, c1, c2, c3) = (col(j), col(j + 1), col(j + 2), col(j + 3));
        let (x0, x1, x2, x3) = (x[j], x[j + 1], x[j + 2], x[j + 3]);
        let (v0, v1, v2, v3) = (v[j], v[j + 1], v[j + 2], v[j + 3]);
        for i in 0..nrows {
            let (a, b, c, d) = (c0[i], c1[i], c2[i], c3[i]);
            y[i] = madd(a, x0, madd(b, x1, madd(c, x2, madd(d, x3, y[i]))));
            s[i] = madd(
                a * a,
                v0,
                madd(b * b, v1, madd(c * c, v2, madd(d * d, v3, s[i]))),
            );
        }
        j += 4;
    }
    while j < x.len() {
        let (c0, x0, v0) = (col(j), x[j], v[j]);
        for i in 0..nrows {
            y[i] = madd(c0[i], x0, y[i]);
            s[i] = madd(c0[i] * c0[i], v0, s[i]);
        }
        j += 1;
    }
}

/// `out = Wᵀ L` for column-major `W` (`n_out × n_in`) and a thin `L` (`n_out × r`), giving
/// `n_in × r`: one dot product of contiguous columns per entry.
///
/// The kernel is bound by streaming `W` from cache, so four columns of `L` share each load
/// of `W`. With AVX2 and FMA (detected at run time) this uses explicit 256-bit intrinsics:
/// the compiler's auto-vectoriser transposes this loop nest into broadcasts instead.
pub(crate) fn gemv_t(w: &DMatrix<f64>, l: &DMatrix<f64>) -> DMatrix<f64> {
    assert_eq!(w.nrows(), l.nrows(), "gemv_t: inner dimensions differ");
    let (k, m, n) = (w.nrows(), w.ncols(), l.ncols());
    let mut out = DMatrix::zeros(m, n);
    let (ws, ls) = (w.as_slice(), l.as_slice());
    let lcol = |r: usize| &ls[r * k..(r + 1) * k];
    for j in 0..m {
        let wc = &ws[j * k..(j + 1) * k];
        let mut r = 0;
        while r + 4 <= n {
            let d = dots4(wc, [lcol(r), lcol(r + 1), lcol(r + 2), lcol(r + 3)]);
            for (q, v) in d.into_iter().enumerate() {
                out[(j, r + q)] = v;
            }
            r += 4;
        }
        while r < n {
            out[(j, r)] = dot(wc, lcol(r));
            r += 1;
        }
    }
    out
}

/// `(Wᵀ L₁, (W ∘ W)ᵀ L₂)` for thin `L₁`, `L₂` of equal shape, in one pass over `W`: the
/// backward step of the exact Jacobian, with both products sharing the loads of `W`.
pub(crate) fn gemv_t_mean_var(
    w: &DMatrix<f64>,
    l1: &DMatrix<f64>,
    l2: &DMatrix<f64>,
) -> (DMatrix<f64>, DMatrix<f64>) {
    assert_eq!(
        l1.shape(),
        l2.shape(),
        "gemv_t_mean_var: right-hand sides differ in shape"
    );
    #[cfg(target_arch = "x86_64")]
    {
        if l1.ncols() == 4
            && std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma")
        {
            let (k, m) = (w.nrows(), w.ncols());
            assert_eq!(l1.nrows(), k, "gemv_t_mean_var: inner dimensions differ");
            let (mut o1, mut o2) = (DMatrix::zeros(m, 4), DMatrix::zeros(m, 4));
            let (ws, a, b) = (w.as_slice(), l1.as_slice(), l2.as_slice());
            for j in 0..m {
                let wc = &ws[j * k..(j + 1) * k];
                let ls: [&[f64]; 4] = std::array::from_fn(|r| &a[r * k..(r + 1) * k]);
                let lv: [&[f64]; 4] = std::array::from_fn(|r| &b[r * k..(r + 1) * k]);
                // SAFETY: the CPU supports AVX2 and FMA, checked just above.
                let (d1, d2) = unsafe { dots4_mean_var_avx2(wc, ls, lv) };
                for q in 0..4 {
                    o1[(j, q)] = d1[q];
                    o2[(j, q)] = d2[q];
                }
            }
            return (o1, o2);
        }
    }
    let w_sq = w.component_mul(w);
    (gemv_t(w, l1), gemv_t(&w_sq, l2))
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn dots4_mean_var_avx2(wc: &[f64], ls: [&[f64]; 4], lv: [&[f64]; 4]) -> ([f64; 4], [f64; 4]) {
    use std::arch::x86_64::{
        __m256d, _mm256_fmadd_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_setzero_pd,
        _mm256_storeu_pd,
    };
    let n = wc.len();
    assert!(
        ls.iter().chain(&lv).all(|l| l.len() == n),
        "dots4_mean_var: lengths differ"
    );
    let body = n - n % 4;
    let mut acc1: [__m256d; 4] = [_mm256_setzero_pd(); 4];
    let mut acc2: [__m256d; 4] = [_mm256_setzero_pd(); 4];
    let mut i = 0;
    while i < body {
        // SAFETY: i + 4 <= body <= n, and every slice has length n.
        unsafe {
            let w = _mm256_loadu_pd(wc.as_ptr().add(i));
            let w2 = _mm256_mul_pd(w, w);
            for q in 0..4 {
                acc1[q] = _mm256_fmadd_pd(w, _mm256_loadu_pd(ls[q].as_ptr().add(i)), acc1[q]);
                acc2[q] = _mm256_fmadd_pd(w2, _mm256_loadu_pd(lv[q].as_ptr().add(i)), acc2[q]);
            }
        }
        i += 4;
    }
    let horizontal = |v: __m256d| {
        let mut lanes = [0.0; 4];
        // SAFETY: `lanes` holds four f64.
        unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), v) };
        lanes.iter().sum::<f64>()
    };
    let (mut o1, mut o2) = ([0.0; 4], [0.0; 4]);
    for q in 0..4 {
        o1[q] = horizontal(acc1[q]) + (body..n).map(|t| wc[t] * ls[q][t]).sum::<f64>();
        o2[q] = horizontal(acc2[q]) + (body..n).map(|t| wc[t] * wc[t] * lv[q][t]).sum::<f64>();
    }
    (o1, o2)
}

/// Four dot products `wc · ls[q]` (all slices of one length).
fn dots4(wc: &[f64], ls: [&[f64]; 4]) -> [f64; 4] {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU supports AVX2 and FMA, checked just above.
            return unsafe { dots4_avx2(wc, ls) };
        }
    }
    [
        dot(wc, ls[0]),
        dot(wc, ls[1]),
        dot(wc, ls[2]),
        dot(wc, ls[3]),
    ]
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn dots4_avx2(wc: &[f64], ls: [&[f64]; 4]) -> [f64; 4] {
    use std::arch::x86_64::{
        __m256d, _mm256_add_pd, _mm256_fmadd_pd, _mm256_loadu_pd, _mm256_setzero_pd,
        _mm256_storeu_pd,
    };
    let n = wc.len();
    assert!(ls.iter().all(|l| l.len() == n), "dots4: lengths differ");
    // Two accumulators per column of L: eight independent FMA chains cover the latency.
    let body = n - n % 8;
    let mut acc: [[__m256d; 2]; 4] = [[_mm256_setzero_pd(); 2]; 4];
    let mut i = 0;
    while i < body {
        // SAFETY: i + 8 <= body <= n, and every slice has length n.
        unsafe {
            let w0 = _mm256_loadu_pd(wc.as_ptr().add(i));
            let w1 = _mm256_loadu_pd(wc.as_ptr().add(i + 4));
            for q in 0..4 {
                let p = ls[q].as_ptr().add(i);
                acc[q][0] = _mm256_fmadd_pd(w0, _mm256_loadu_pd(p), acc[q][0]);
                acc[q][1] = _mm256_fmadd_pd(w1, _mm256_loadu_pd(p.add(4)), acc[q][1]);
            }
        }
        i += 8;
    }
    let mut out = [0.0; 4];
    for q in 0..4 {
        let mut lanes = [0.0; 4];
        // SAFETY: `lanes` holds four f64.
        unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), _mm256_add_pd(acc[q][0], acc[q][1])) };
        out[q] = lanes.iter().sum::<f64>() + (body..n).map(|t| wc[t] * ls[q][t]).sum::<f64>();
    }
    out
}

/// One dot product with independent accumulators (vectorisable without reassociation).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    const LANES: usize = 8;
    let mut acc = [0.0; LANES];
    for (x, y) in a.chunks_exact(LANES).zip(b.chunks_exact(LANES)) {
        for i in 0..LANES {
            acc[i] += x[i] * y[i];
        }
    }
    let body = a.len() - a.len() % LANES;
    acc.iter().sum::<f64>()
        + a[body..]
            .iter()
            .zip(&b[body..])
            .map(|(x, y)| x * y)
            .sum::<f64>()
}

/// `W X` choosing the kernel: [`gemv`] for one column, nalgebra (matrixmultiply) otherwise.
pub(crate) fn matmul(w: &DMatrix<f64>, x: &DMatrix<f64>) -> DMatrix<f64> {
    if x.ncols() == 1 {
        let mut y = DMatrix::zeros(w.nrows(), 1);
        gemv(w, x.as_slice(), y.as_mut_slice());
        y
    } else {
        w * x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(nr: usize, nc: usize, seed: f64) -> DMatrix<f64> {
        DMatrix::from_fn(nr, nc, |r, c| ((r * 31 + c * 17) as f64 * seed).sin())
    }

    #[test]
    fn kernels_match_nalgebra() {
        for (nr, nc) in [(1, 1), (3, 5), (7, 2), (200, 16), (13, 201)] {
            let w = sample(nr, nc, 0.37);
            let x = sample(nc, 1, 0.11);
            let mut y = vec![0.0; nr];
            gemv(&w, x.as_slice(), &mut y);
            let expect = &w * &x;
            for (a, b) in y.iter().zip(expect.iter()) {
                assert!((a - b).abs() < 1e-12 * (1.0 + b.abs()));
            }
            let l = sample(nr, 4, 0.23);
            let got = gemv_t(&w, &l);
            let expect = w.transpose() * &l;
            assert!((got - &expect).amax() < 1e-11);
            let l2 = sample(nr, 4, 0.71);
            let w_sq = w.component_mul(&w);
            let (a, b) = gemv_t_mean_var(&w, &l, &l2);
            assert!((a - expect).amax() < 1e-11);
            assert!((b - w_sq.transpose() * &l2).amax() < 1e-11);
            let v = sample(nc, 1, 0.53);
            let (mut y2, mut s2) = (vec![0.0; nr], vec![0.0; nr]);
            gemv_mean_var(&w, x.as_slice(), v.as_slice(), &mut y2, &mut s2);
            let (ey, es) = (&w * &x, &w_sq * &v);
            for i in 0..nr {
                assert!((y2[i] - ey[i]).abs() < 1e-12 && (s2[i] - es[i]).abs() < 1e-12);
            }
        }
    }
}
