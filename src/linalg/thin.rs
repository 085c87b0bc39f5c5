//! Products of a layer's weights with a thin matrix (a minibatch: few columns), the two
//! products of a training update that involve `W`: `P ← P + W X` (forward) and
//! `D ← Wᵀ E` (back-propagation).
//!
//! `matrixmultiply` copies ("packs") both operands into its blocked layout at every call;
//! for a 200 × 200 `W` against 10 columns that copy of `W`, twice per layer and update, cost
//! as much as a third of its arithmetic (`BENCHMARKS.md`). The AVX-512 kernels here read `W`
//! in place, in chunks of at most [`CHUNK`] columns of the thin operand:
//!
//! * `W X`: a block of 16 rows of `P` for all columns of the chunk stays in registers (up to
//!   20 accumulators) while the kernel walks the columns of `W`: per column two loads of `W`
//!   and one broadcast of `X` per chunk column feed up to 20 FMAs, so the FMA units, not the
//!   loads, set the speed. Left-over rows go 8 at a time, the last with a masked load.
//! * `Wᵀ E`: four columns of `W` against up to five columns of `E`, 8 rows at a time
//!   (masked at the end): 9 loads per 20 FMAs; then one horizontal sum per output.
//!
//! Each output is a sum over the inner index in order, with fused multiply-adds; `W X` starts
//! from `P`'s values (the bias). Other CPUs use [`gemm`](super::gemm).

use nalgebra::DMatrix;

use super::{Isa, Kind, Op, gemm};

/// The most columns of the thin operand one kernel pass takes.
pub(crate) const CHUNK: usize = 10;

/// `p ← p + w x`.
///
/// # Panics
/// If the shapes do not agree (an internal invariant of the callers).
pub(crate) fn add_w_x(isa: Isa, w: &DMatrix<f64>, x: &DMatrix<f64>, p: &mut DMatrix<f64>) {
    let (m, k, n) = (w.nrows(), w.ncols(), x.ncols());
    assert_eq!(x.nrows(), k, "add_w_x: inner dimensions differ");
    assert_eq!((p.nrows(), p.ncols()), (m, n), "add_w_x: output shape");
    match isa.kind() {
        // SAFETY: the CPU has AVX-512F (an `Isa` exists only after detection); `w` is
        // m × k, `x` k × n and `p` m × n, column-major (asserted above).
        #[cfg(target_arch = "x86_64")]
        Kind::Avx512 => unsafe {
            x86::w_x(w.as_slice(), m, k, x.as_slice(), n, p.as_mut_slice());
        },
        _ => gemm(1.0, w, Op::N, x, Op::N, 1.0, p),
    }
}

/// `d ← wᵀ e`.
///
/// # Panics
/// If the shapes do not agree (an internal invariant of the callers).
pub(crate) fn set_wt_e(isa: Isa, w: &DMatrix<f64>, e: &DMatrix<f64>, d: &mut DMatrix<f64>) {
    let (m, k, n) = (w.nrows(), w.ncols(), e.ncols());
    assert_eq!(e.nrows(), m, "set_wt_e: inner dimensions differ");
    assert_eq!((d.nrows(), d.ncols()), (k, n), "set_wt_e: output shape");
    match isa.kind() {
        // SAFETY: as in `add_w_x`, with `e` m × n and `d` k × n.
        #[cfg(target_arch = "x86_64")]
        Kind::Avx512 => unsafe {
            x86::wt_e(w.as_slice(), m, k, e.as_slice(), n, d.as_mut_slice());
        },
        _ => gemm(1.0, w, Op::T, e, Op::N, 0.0, d),
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::{
        __mmask8, _MM_HINT_T0, _mm_prefetch, _mm512_fmadd_pd, _mm512_mask_storeu_pd,
        _mm512_maskz_loadu_pd, _mm512_reduce_add_pd, _mm512_set1_pd, _mm512_setzero_pd,
    };

    use super::CHUNK;

    /// How many columns of `W` ahead `W X` prefetches.
    const PREFETCH: usize = 6;

    /// The lanes of the 8 rows from `r` that are inside `m` rows.
    fn lanes(m: usize, r: usize) -> __mmask8 {
        let left = m - r;
        if left >= 8 { 0xff } else { (1u8 << left) - 1 }
    }

    /// Runs `pass::<N>(j0)` for the chunks of at most `$chunk` (≤ `CHUNK`) columns of `n`.
    macro_rules! by_chunks {
        ($n:expr, $chunk:expr, $pass:ident, ($($arg:expr),*)) => {{
            let mut j0 = 0;
            while j0 < $n {
                let cols = ($n - j0).min($chunk);
                match cols {
                    1 => $pass::<1>($($arg,)* j0),
                    2 => $pass::<2>($($arg,)* j0),
                    3 => $pass::<3>($($arg,)* j0),
                    4 => $pass::<4>($($arg,)* j0),
                    5 => $pass::<5>($($arg,)* j0),
                    6 => $pass::<6>($($arg,)* j0),
                    7 => $pass::<7>($($arg,)* j0),
                    8 => $pass::<8>($($arg,)* j0),
                    9 => $pass::<9>($($arg,)* j0),
                    _ => $pass::<CHUNK>($($arg,)* j0),
                }
                j0 += cols;
            }
        }};
    }

    /// `p ← p + w x` with `w` m × k, `x` k × n, `p` m × n, column-major.
    ///
    /// # Safety
    /// The CPU supports AVX-512F.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn w_x(w: &[f64], m: usize, k: usize, x: &[f64], n: usize, p: &mut [f64]) {
        assert!(w.len() == m * k && x.len() == k * n && p.len() == m * n);
        by_chunks!(n, CHUNK, w_x_chunk, (w, m, k, x, p));
    }

    /// Columns `j0 .. j0 + N` of `p ← p + w x`.
    #[target_feature(enable = "avx512f")]
    fn w_x_chunk<const N: usize>(
        w: &[f64],
        m: usize,
        k: usize,
        x: &[f64],
        p: &mut [f64],
        j0: usize,
    ) {
        assert!(x.len() >= k * (j0 + N) && p.len() >= m * (j0 + N));
        let mut r = 0;
        while r + 16 <= m {
            rows::<N, 2>(w, m, k, x, p, j0, r, [0xff, 0xff]);
            r += 16;
        }
        while r < m {
            rows::<N, 1>(w, m, k, x, p, j0, r, [lanes(m, r), 0]);
            r += 8;
        }
    }

    /// Rows `r .. r + 8R` (lanes `mask`) of columns `j0 .. j0 + N` of `p ← p + w x`.
    #[target_feature(enable = "avx512f")]
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn rows<const N: usize, const R: usize>(
        w: &[f64],
        m: usize,
        k: usize,
        x: &[f64],
        p: &mut [f64],
        j0: usize,
        r: usize,
        mask: [__mmask8; 2],
    ) {
        // Every lane a mask enables is a row below `m`; every column index below `j0 + N`,
        // whose columns `x` and `p` hold (asserted by the caller).
        assert!(r < m && R <= 2 && (R == 1 || r + 16 <= m));
        assert!(x.len() >= k * (j0 + N) && p.len() >= m * (j0 + N));
        let mut acc = [[_mm512_setzero_pd(); R]; N];
        for (j, a) in acc.iter_mut().enumerate() {
            for (v, a) in a.iter_mut().enumerate() {
                // SAFETY: the enabled lanes are rows r + 8v + l < m of column j0 + j of `p`.
                *a = unsafe {
                    _mm512_maskz_loadu_pd(mask[v], p.as_ptr().add((j0 + j) * m + r + 8 * v))
                };
            }
        }
        for c in 0..k {
            // The rows of `w` a few columns on, from L2: 1.6 kB apart for a 200-row `W`,
            // a stride the hardware prefetchers pick up too late.
            let ahead = (c + PREFETCH).min(k - 1) * m + r;
            for v in 0..R {
                // SAFETY: a prefetch only hints; its address, row r + 8v < m of a column
                // below k, lies inside `w` anyway.
                unsafe { _mm_prefetch::<_MM_HINT_T0>(w.as_ptr().add(ahead + 8 * v).cast()) };
            }
            let mut wv = [_mm512_setzero_pd(); R];
            for (v, wv) in wv.iter_mut().enumerate() {
                // SAFETY: the enabled lanes are rows r + 8v + l < m of column c < k of `w`.
                *wv = unsafe { _mm512_maskz_loadu_pd(mask[v], w.as_ptr().add(c * m + r + 8 * v)) };
            }
            for (j, a) in acc.iter_mut().enumerate() {
                // SAFETY: (j0 + j) k + c < (j0 + N) k ≤ x.len() (asserted by the caller).
                let b = _mm512_set1_pd(unsafe { *x.get_unchecked((j0 + j) * k + c) });
                for (a, &wv) in a.iter_mut().zip(&wv) {
                    *a = _mm512_fmadd_pd(wv, b, *a);
                }
            }
        }
        for (j, a) in acc.iter().enumerate() {
            for (v, &a) in a.iter().enumerate() {
                // SAFETY: as for the loads of `p` above.
                unsafe {
                    _mm512_mask_storeu_pd(p.as_mut_ptr().add((j0 + j) * m + r + 8 * v), mask[v], a)
                };
            }
        }
    }

    /// `d ← wᵀ e` with `w` m × k, `e` m × n, `d` k × n, column-major.
    ///
    /// # Safety
    /// The CPU supports AVX-512F.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn wt_e(w: &[f64], m: usize, k: usize, e: &[f64], n: usize, d: &mut [f64]) {
        assert!(w.len() == m * k && e.len() == m * n && d.len() == k * n);
        by_chunks!(n, 5, wt_e_chunk, (w, m, k, e, d));
    }

    /// Columns `j0 .. j0 + N` of `d ← wᵀ e`.
    #[target_feature(enable = "avx512f")]
    fn wt_e_chunk<const N: usize>(
        w: &[f64],
        m: usize,
        k: usize,
        e: &[f64],
        d: &mut [f64],
        j0: usize,
    ) {
        let mut c = 0;
        while c + 4 <= k {
            cols::<N, 4>(w, m, k, e, d, j0, c);
            c += 4;
        }
        while c < k {
            cols::<N, 1>(w, m, k, e, d, j0, c);
            c += 1;
        }
    }

    /// Rows `c .. c + C` of columns `j0 .. j0 + N` of `d ← wᵀ e`.
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn cols<const N: usize, const C: usize>(
        w: &[f64],
        m: usize,
        k: usize,
        e: &[f64],
        d: &mut [f64],
        j0: usize,
        c: usize,
    ) {
        // Columns c .. c + C of `w` and j0 .. j0 + N of `e` exist (the callers' loops).
        assert!(c + C <= k && e.len() >= m * (j0 + N) && d.len() >= k * (j0 + N));
        let mut acc = [[_mm512_setzero_pd(); N]; C];
        let mut r = 0;
        while r < m {
            let mask = lanes(m, r);
            let mut wv = [_mm512_setzero_pd(); C];
            for (i, wv) in wv.iter_mut().enumerate() {
                // SAFETY: the enabled lanes are rows r + l < m of column c + i < k of `w`.
                *wv = unsafe { _mm512_maskz_loadu_pd(mask, w.as_ptr().add((c + i) * m + r)) };
            }
            for j in 0..N {
                // SAFETY: the enabled lanes are rows r + l < m of column j0 + j of `e`.
                let ev = unsafe { _mm512_maskz_loadu_pd(mask, e.as_ptr().add((j0 + j) * m + r)) };
                for (a, &wv) in acc.iter_mut().zip(&wv) {
                    a[j] = _mm512_fmadd_pd(wv, ev, a[j]);
                }
            }
            r += 8;
        }
        for (i, a) in acc.iter().enumerate() {
            for (j, &a) in a.iter().enumerate() {
                d[(j0 + j) * k + c + i] = _mm512_reduce_add_pd(a);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(nr: usize, nc: usize, seed: f64) -> DMatrix<f64> {
        DMatrix::from_fn(nr, nc, |i, j| {
            ((i * 31 + j * 17) as f64 * 0.37 + seed).sin()
        })
    }

    #[test]
    fn thin_products_match_nalgebra_on_every_instruction_set() {
        for isa in crate::linalg::available() {
            for (m, k) in [
                (1, 1),
                (4, 200),
                (200, 16),
                (200, 200),
                (7, 9),
                (17, 3),
                (33, 31),
            ] {
                for n in [1, 2, 5, 9, 10, 11, 23, 40] {
                    let (w, x) = (sample(m, k, 0.1), sample(k, n, 0.7));
                    let bias = sample(m, n, 1.3);
                    let mut p = bias.clone();
                    add_w_x(isa, &w, &x, &mut p);
                    let want = &bias + &w * &x;
                    let tol = 1e-12 * (k as f64);
                    assert!((&p - &want).amax() <= tol, "{isa:?} W X {m}x{k}x{n}");
                    let e = sample(m, n, 2.1);
                    let mut d = DMatrix::from_element(k, n, f64::NAN);
                    set_wt_e(isa, &w, &e, &mut d);
                    let want = w.transpose() * &e;
                    let tol = 1e-12 * (m as f64);
                    assert!((&d - &want).amax() <= tol, "{isa:?} Wᵀ E {m}x{k}x{n}");
                }
            }
        }
    }
}
