//! General matrix products `C ← α op(A) op(B) + β C` on nalgebra's column-major storage,
//! handed to `matrixmultiply` with the strides that express a transpose, so `Wᵀ δ` and
//! `δ Xᵀ` of back-propagation need no transposed copy.

use nalgebra::DMatrix;

/// Whether an operand enters a product as it is or transposed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Op {
    /// `A`.
    N,
    /// `Aᵀ`.
    T,
}

/// Rows, columns and (row, column) strides of `op(a)` over `a`'s column-major storage.
fn view(a: &DMatrix<f64>, op: Op) -> (usize, usize, isize, isize) {
    let ld = a.nrows() as isize;
    match op {
        Op::N => (a.nrows(), a.ncols(), 1, ld),
        Op::T => (a.ncols(), a.nrows(), ld, 1),
    }
}

/// `c ← alpha · op(a) · op(b) + beta · c`.
///
/// # Panics
/// If the shapes do not agree (an internal invariant of the callers, checked here so the
/// product never reads or writes outside the three matrices).
pub(crate) fn gemm(
    alpha: f64,
    a: &DMatrix<f64>,
    op_a: Op,
    b: &DMatrix<f64>,
    op_b: Op,
    beta: f64,
    c: &mut DMatrix<f64>,
) {
    let (m, k, rsa, csa) = view(a, op_a);
    let (kb, n, rsb, csb) = view(b, op_b);
    assert_eq!(k, kb, "gemm: inner dimensions differ");
    assert_eq!((c.nrows(), c.ncols()), (m, n), "gemm: output shape");
    let rsc = 1;
    let csc = c.nrows() as isize;
    // SAFETY: the views above describe exactly the column-major storage of `a`, `b` and `c`
    // (element (i, j) of op(a) at i·rsa + j·csa < a.len(), likewise for b and c), the shapes
    // were asserted to agree, and `c` is borrowed mutably, so it aliases neither input.
    unsafe {
        matrixmultiply::dgemm(
            m,
            k,
            n,
            alpha,
            a.as_ptr(),
            rsa,
            csa,
            b.as_ptr(),
            rsb,
            csb,
            beta,
            c.as_mut_ptr(),
            rsc,
            csc,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_transpose_combination_matches_nalgebra() {
        let a = DMatrix::from_fn(5, 3, |i, j| (i as f64) - 0.7 * j as f64);
        let b = DMatrix::from_fn(3, 4, |i, j| 0.3 * (i * j) as f64 - 1.0);
        let cases = [
            (a.clone(), Op::N, b.clone(), Op::N),
            (a.transpose(), Op::T, b.clone(), Op::N),
            (a.clone(), Op::N, b.transpose(), Op::T),
            (a.transpose(), Op::T, b.transpose(), Op::T),
        ];
        let want = &a * &b * 2.0 + DMatrix::from_element(5, 4, 0.5);
        for (x, ox, y, oy) in cases {
            let mut c = DMatrix::from_element(5, 4, 1.0);
            gemm(2.0, &x, ox, &y, oy, 0.5, &mut c);
            assert!((c - &want).abs().max() < 1e-12);
        }
    }
}
