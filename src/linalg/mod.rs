//! Small dense kernels for the matrix-vector shapes of moment propagation, and for a
//! training update's thin products ([`thin`]) and optimiser steps ([`optim`]).
//!
//! nalgebra hands large matrix-matrix products to `matrixmultiply`, which picks AVX/FMA
//! kernels at run time. Matrix-vector products (`W x`, `(W ∘ W) v`, Eq. 13-15 for one
//! input) and the thin `Wᵀ Λ`, `(W ∘ W)ᵀ Λ` products of the Jacobian pass (Λ with `D_y`
//! columns, Eq. 19-22 and the exact gradient) would stay on nalgebra's portable loops, which
//! compile to SSE2 for a default build. The kernels here are written with explicit AVX-512
//! and AVX2/FMA intrinsics ([`x86`]), chosen at run time by CPU detection, so users get that
//! speed without `-C target-cpu=native`; other CPUs use the portable loops below.
//!
//! Register blocking (see [`x86`]): `W x` keeps a block of rows of `y` in registers while it
//! walks the columns of `W`; `Wᵀ Λ` takes one column of `W` at a time against up to four
//! columns of `Λ`, so each load of `W` feeds up to eight FMAs. Both keep about eight
//! independent FMA chains in flight to cover the FMA latency.

use nalgebra::DMatrix;

mod gemm;
mod isa;
mod optim;
mod thin;
mod vectorized;
#[cfg(target_arch = "x86_64")]
mod x86;

pub(crate) use gemm::{Op, gemm};
pub(crate) use optim::{AdaDeltaStep, AdamStep, adadelta_update, adam_update};
pub(crate) use thin::{add_w_x, set_wt_e};
pub(crate) use vectorized::{Kernel, vectorized};

/// Rows of every column of a [`Packed`] matrix are padded to a multiple of this.
pub(crate) const PAD: usize = 8;

/// Eight `f64`, 64-byte aligned: one cache line, one AVX-512 vector.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C, align(64))]
struct Line([f64; PAD]);

/// A column-major matrix laid out for the kernels: each column starts on a cache line and
/// is padded with zeros to `ld = ⌈nrows / 8⌉ · 8` rows, so the kernels need no unaligned
/// loads, split cache lines or scalar tails.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct Packed {
    lines: Vec<Line>,
    nrows: usize,
    ncols: usize,
}

impl Packed {
    /// A zero `nrows × ncols` matrix.
    pub(crate) fn zeros(nrows: usize, ncols: usize) -> Self {
        Packed {
            lines: vec![Line::default(); nrows.div_ceil(PAD) * ncols],
            nrows,
            ncols,
        }
    }

    /// The packed copy of `m`.
    pub(crate) fn from_matrix(m: &DMatrix<f64>) -> Self {
        let mut p = Packed::zeros(m.nrows(), m.ncols());
        for (j, col) in m.column_iter().enumerate() {
            p.column_mut(j).copy_from_slice(col.as_slice());
        }
        p
    }

    /// Back to a nalgebra matrix (the padding dropped).
    pub(crate) fn to_matrix(&self) -> DMatrix<f64> {
        DMatrix::from_fn(self.nrows, self.ncols, |r, c| self.column(c)[r])
    }

    pub(crate) fn nrows(&self) -> usize {
        self.nrows
    }

    pub(crate) fn ncols(&self) -> usize {
        self.ncols
    }

    /// The padded column length.
    pub(crate) fn ld(&self) -> usize {
        self.nrows.div_ceil(PAD) * PAD
    }

    /// All columns, padding included (`ld · ncols` values).
    pub(crate) fn as_slice(&self) -> &[f64] {
        // SAFETY: `Line` is `repr(C)` around `[f64; PAD]` with no padding (size 64 = 8 · 8),
        // so `lines` is `lines.len() · PAD` contiguous, initialised `f64`.
        unsafe { std::slice::from_raw_parts(self.lines.as_ptr().cast(), self.lines.len() * PAD) }
    }

    fn as_mut_slice(&mut self) -> &mut [f64] {
        // SAFETY: as in `as_slice`, and the borrow of `self` is exclusive.
        unsafe {
            std::slice::from_raw_parts_mut(self.lines.as_mut_ptr().cast(), self.lines.len() * PAD)
        }
    }

    /// Column `j` without its padding.
    pub(crate) fn column(&self, j: usize) -> &[f64] {
        let ld = self.ld();
        &self.as_slice()[j * ld..j * ld + self.nrows]
    }

    /// Column `j` without its padding, mutably; the padding stays zero.
    pub(crate) fn column_mut(&mut self, j: usize) -> &mut [f64] {
        let (ld, n) = (self.ld(), self.nrows);
        &mut self.as_mut_slice()[j * ld..j * ld + n]
    }
}

#[cfg(test)]
use isa::available;
pub(crate) use isa::{Isa, Kind};

/// `y = W x`; `y` has length `W.nrows()`.
pub(crate) fn gemv(w: &Packed, x: &[f64], y: &mut [f64]) {
    assert!(
        w.ncols() == x.len() && w.nrows() == y.len(),
        "gemv: shapes differ"
    );
    forward(Isa::detect(), w, Some((x, y)), None);
}

/// `y = W x` and `s = (W ∘ W) v` in one pass over `W`, squaring on the fly: the mean and
/// variance products of a diagonal propagation step share the loads of `W`.
pub(crate) fn gemv_mean_var(w: &Packed, x: &[f64], v: &[f64], y: &mut [f64], s: &mut [f64]) {
    assert!(
        w.ncols() == x.len() && x.len() == v.len(),
        "gemv_mean_var: inner dimensions differ"
    );
    assert!(
        w.nrows() == y.len() && y.len() == s.len(),
        "gemv_mean_var: output lengths differ"
    );
    forward(Isa::detect(), w, Some((x, y)), Some((v, s)));
}

/// `s = (W ∘ W) v`.
pub(crate) fn gemv_squared(w: &Packed, v: &[f64], s: &mut [f64]) {
    assert!(
        w.ncols() == v.len() && w.nrows() == s.len(),
        "gemv_squared: shapes differ"
    );
    forward(Isa::detect(), w, None, Some((v, s)));
}

/// Dispatches `y = W x` (for `mean = Some((x, y))`) and `s = (W ∘ W) v` (for
/// `var = Some((v, s))`); shapes checked by the callers.
fn forward(
    isa: Isa,
    w: &Packed,
    mean: Option<(&[f64], &mut [f64])>,
    var: Option<(&[f64], &mut [f64])>,
) {
    let (ws, ld, cols) = (w.as_slice(), w.ld(), w.ncols());
    match isa.kind() {
        // SAFETY: the CPU has the instruction set (an `Isa` exists only after detection:
        // `Isa::detect` or `available`); `ws` is `ld × cols` with `ld` a multiple of 8 and 64-byte aligned
        // columns; `x`, `v` have `cols` values and `y`, `s` have `w.nrows() ≤ ld` (checked
        // by the callers).
        #[cfg(target_arch = "x86_64")]
        Kind::Avx512 => unsafe { x86::avx512::forward(ws, ld, cols, mean, var) },
        #[cfg(target_arch = "x86_64")]
        Kind::Avx2 => unsafe { x86::avx2::forward(ws, ld, cols, mean, var) },
        Kind::Portable => forward_portable(ws, ld, mean, var),
    }
}

fn forward_portable(
    w: &[f64],
    ld: usize,
    mean: Option<(&[f64], &mut [f64])>,
    var: Option<(&[f64], &mut [f64])>,
) {
    // `w` is empty when `ld` is 0 (no rows).
    let columns = || w.chunks_exact(ld.max(1));
    if let Some((x, y)) = mean {
        y.fill(0.0);
        for (col, &xj) in columns().zip(x) {
            for (yi, &wij) in y.iter_mut().zip(col) {
                *yi += wij * xj;
            }
        }
    }
    if let Some((v, s)) = var {
        s.fill(0.0);
        for (col, &vj) in columns().zip(v) {
            for (si, &wij) in s.iter_mut().zip(col) {
                *si += wij * wij * vj;
            }
        }
    }
}

/// `Wᵀ L` for a thin `L` (`W.nrows() × r`), giving `W.ncols() × r`.
pub(crate) fn gemv_t(w: &Packed, l: &Packed) -> Packed {
    assert_eq!(w.nrows(), l.nrows(), "gemv_t: inner dimensions differ");
    let mut out = Packed::zeros(w.ncols(), l.ncols());
    transpose(Isa::detect(), w, l, None, &mut out, None);
    out
}

/// `(Wᵀ L₁, (W ∘ W)ᵀ L₂)` for thin `L₁`, `L₂` of equal shape, in one pass over `W`: the
/// backward step of the exact Jacobian, with both products sharing the loads of `W`.
pub(crate) fn gemv_t_mean_var(w: &Packed, l1: &Packed, l2: &Packed) -> (Packed, Packed) {
    assert!(
        l1.nrows() == l2.nrows() && l1.ncols() == l2.ncols(),
        "gemv_t_mean_var: right-hand sides differ in shape"
    );
    assert_eq!(
        w.nrows(),
        l1.nrows(),
        "gemv_t_mean_var: inner dimensions differ"
    );
    let mut o1 = Packed::zeros(w.ncols(), l1.ncols());
    let mut o2 = Packed::zeros(w.ncols(), l1.ncols());
    transpose(Isa::detect(), w, l1, Some(l2), &mut o1, Some(&mut o2));
    (o1, o2)
}

/// Dispatches `o1 = Wᵀ L₁` (and `o2 = (W ∘ W)ᵀ L₂`); shapes checked by the callers.
fn transpose(
    isa: Isa,
    w: &Packed,
    l1: &Packed,
    l2: Option<&Packed>,
    o1: &mut Packed,
    o2: Option<&mut Packed>,
) {
    let (k, m, r, ld_out) = (w.ld(), w.ncols(), l1.ncols(), o1.ld());
    if k == 0 || m == 0 || r == 0 {
        return;
    }
    let (ws, l1s, l2s) = (w.as_slice(), l1.as_slice(), l2.map(Packed::as_slice));
    let (o1s, o2s) = (o1.as_mut_slice(), o2.map(Packed::as_mut_slice));
    match isa.kind() {
        // SAFETY: the CPU has the instruction set (an `Isa` exists only after detection:
        // `Isa::detect` or `available`); `ws` is `k × m`, `l1s` (and `l2s`) `k × r`, `o1s` (and `o2s`)
        // `ld_out × r` with `ld_out ≥ m`, every column 64-byte aligned and `k` a multiple
        // of 8 (all `Packed`, shapes checked by the callers).
        #[cfg(target_arch = "x86_64")]
        Kind::Avx512 => unsafe { x86::avx512::transpose(ws, k, m, r, l1s, l2s, o1s, o2s, ld_out) },
        #[cfg(target_arch = "x86_64")]
        Kind::Avx2 => unsafe { x86::avx2::transpose(ws, k, m, r, l1s, l2s, o1s, o2s, ld_out) },
        Kind::Portable => transpose_portable(ws, k, r, l1s, l2s, o1s, o2s, ld_out),
    }
}

#[allow(clippy::too_many_arguments)]
fn transpose_portable(
    w: &[f64],
    k: usize,
    r: usize,
    l1: &[f64],
    l2: Option<&[f64]>,
    o1: &mut [f64],
    mut o2: Option<&mut [f64]>,
    ld_out: usize,
) {
    for (j, wc) in w.chunks_exact(k).enumerate() {
        for q in 0..r {
            let lq = &l1[q * k..(q + 1) * k];
            o1[q * ld_out + j] = wc.iter().zip(lq).map(|(a, b)| a * b).sum();
            if let (Some(l2), Some(o2)) = (l2, o2.as_deref_mut()) {
                let lq = &l2[q * k..(q + 1) * k];
                o2[q * ld_out + j] = wc.iter().zip(lq).map(|(a, b)| a * a * b).sum();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(nr: usize, nc: usize, seed: f64) -> DMatrix<f64> {
        DMatrix::from_fn(nr, nc, |r, c| ((r * 31 + c * 17) as f64 * seed).sin())
    }

    fn close(a: &DMatrix<f64>, b: &DMatrix<f64>) -> bool {
        a.shape() == b.shape() && (a - b).amax() < 1e-11 * (1.0 + b.amax())
    }

    #[test]
    fn packing_round_trips_and_pads_with_zeros() {
        let m = sample(13, 3, 0.3);
        let p = Packed::from_matrix(&m);
        assert_eq!((p.nrows(), p.ncols(), p.ld()), (13, 3, 16));
        assert_eq!(p.to_matrix(), m);
        assert!(p.as_slice()[13..16].iter().all(|&v| v == 0.0));
        assert_eq!(p.as_slice().as_ptr() as usize % 64, 0);
    }

    /// Every instruction set this CPU has, against nalgebra, over shapes that exercise each
    /// block size and remainder (rows 1..=201, one to ten right-hand sides).
    #[test]
    fn kernels_match_nalgebra_on_every_instruction_set() {
        for isa in available() {
            for (nr, nc) in [
                (1, 1),
                (3, 5),
                (7, 2),
                (8, 9),
                (9, 8),
                (65, 3),
                (200, 16),
                (13, 201),
            ] {
                check_shapes(isa, nr, nc);
            }
        }
    }

    fn check_shapes(isa: Isa, nr: usize, nc: usize) {
        let w = sample(nr, nc, 0.37);
        let (pw, w_sq) = (Packed::from_matrix(&w), w.component_mul(&w));
        let x = sample(nc, 1, 0.11);
        let v = sample(nc, 1, 0.53).map(f64::abs);
        let column = |y: &[f64]| DMatrix::from_column_slice(nr, 1, y);
        let mut y = vec![0.0; nr];
        forward(isa, &pw, Some((x.as_slice(), &mut y)), None);
        assert!(close(&column(&y), &(&w * &x)), "{isa:?} {nr}x{nc}");
        let (mut y2, mut s2) = (vec![0.0; nr], vec![0.0; nr]);
        forward(
            isa,
            &pw,
            Some((x.as_slice(), &mut y2)),
            Some((v.as_slice(), &mut s2)),
        );
        assert!(close(&column(&y2), &(&w * &x)), "{isa:?} {nr}x{nc}");
        assert!(close(&column(&s2), &(&w_sq * &v)), "{isa:?} {nr}x{nc}");
        let mut s3 = vec![0.0; nr];
        forward(isa, &pw, None, Some((v.as_slice(), &mut s3)));
        assert!(close(&column(&s3), &(&w_sq * &v)), "{isa:?} {nr}x{nc}");
        for r in [1, 2, 3, 4, 5, 6, 7, 10] {
            let (l1, l2) = (sample(nr, r, 0.23), sample(nr, r, 0.71));
            let (p1, p2) = (Packed::from_matrix(&l1), Packed::from_matrix(&l2));
            let mut a = Packed::zeros(nc, r);
            transpose(isa, &pw, &p1, None, &mut a, None);
            assert!(
                close(&a.to_matrix(), &(w.transpose() * &l1)),
                "{isa:?} {nr}x{nc} r {r}"
            );
            let (mut a, mut b) = (Packed::zeros(nc, r), Packed::zeros(nc, r));
            transpose(isa, &pw, &p1, Some(&p2), &mut a, Some(&mut b));
            assert!(
                close(&a.to_matrix(), &(w.transpose() * &l1)),
                "{isa:?} {nr}x{nc} r {r}"
            );
            assert!(
                close(&b.to_matrix(), &(w_sq.transpose() * &l2)),
                "{isa:?} r {r}"
            );
            assert!(a.as_slice()[nc..a.ld()].iter().all(|&v| v == 0.0));
        }
    }

    #[test]
    fn wrappers_agree_with_the_dispatched_kernels() {
        let (w, x, v) = (sample(13, 7, 0.37), sample(7, 1, 0.11), sample(7, 1, 0.5));
        let pw = Packed::from_matrix(&w);
        let (mut y, mut s) = (vec![0.0; 13], vec![0.0; 13]);
        gemv_mean_var(&pw, x.as_slice(), v.as_slice(), &mut y, &mut s);
        let mut s2 = vec![0.0; 13];
        gemv_squared(&pw, v.as_slice(), &mut s2);
        assert_eq!(s, s2);
        let l = Packed::from_matrix(&sample(13, 3, 0.2));
        let (a, _) = gemv_t_mean_var(&pw, &l, &l);
        assert_eq!(a, gemv_t(&pw, &l));
    }
}
