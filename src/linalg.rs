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

#[multiversion(targets(
    "x86_64+avx512f+avx2+fma",
    "x86_64+avx2+fma",
    "x86_64+avx",
    "aarch64+neon"
))]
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

/// `out = Wᵀ L` for column-major `W` (`n_out × n_in`) and `L` (`n_out × r`): `out` is
/// `n_in × r`, each entry a dot product of two contiguous columns.
pub(crate) fn gemv_t(w: &DMatrix<f64>, l: &DMatrix<f64>) -> DMatrix<f64> {
    debug_assert_eq!(w.nrows(), l.nrows());
    let mut out = DMatrix::zeros(w.ncols(), l.ncols());
    for (r, lcol) in l.column_iter().enumerate() {
        let lcol = lcol.as_slice();
        let ocol = out.column_mut(r);
        gemv_t_kernel(w.as_slice(), w.nrows(), lcol, ocol.data.into_slice_mut());
    }
    out
}

#[multiversion(targets(
    "x86_64+avx512f+avx2+fma",
    "x86_64+avx2+fma",
    "x86_64+avx",
    "aarch64+neon"
))]
fn gemv_t_kernel(w: &[f64], nrows: usize, l: &[f64], out: &mut [f64]) {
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
    const LANES: usize = 8;
    for (o, col) in out.iter_mut().zip(w.chunks_exact(nrows)) {
        // Independent accumulators let the compiler vectorise without reassociating.
        let mut acc = [0.0; LANES];
        let (body, tail) = col.split_at(nrows - nrows % LANES);
        for (wc, lc) in body.chunks_exact(LANES).zip(l.chunks_exact(LANES)) {
            for k in 0..LANES {
                acc[k] = madd(wc[k], lc[k], acc[k]);
            }
        }
        let mut sum = acc.iter().sum::<f64>();
        for (a, b) in tail.iter().zip(&l[body.len()..]) {
            sum = madd(*a, *b, sum);
        }
        *o = sum;
    }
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
            assert!((got - expect).amax() < 1e-11);
        }
    }
}
