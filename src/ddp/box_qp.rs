//! A small box-constrained quadratic program, the control step of box-constrained iLQR
//! (Tassa, Mansard & Todorov 2014, "Control-limited differential dynamic programming"):
//!
//! ```text
//! minimise  ½ kᵀ H k + gᵀ k   subject to  lo ≤ k ≤ hi      (H positive definite)
//! ```
//!
//! by projected Newton (Bertsekas 1982). At the current point a coordinate is *clamped*
//! when it sits on a bound and the gradient `g + H k` pushes it outwards; the Newton step
//! is taken on the free coordinates with the clamped ones held, projected onto the box and
//! shortened (Armijo, factor 0.6) until it decreases the objective. It stops when the free
//! gradient vanishes, every coordinate is clamped, or a step gains less than 1e-12 of the
//! objective. What iLQR needs besides `k` is the free set and the Cholesky
//! factor of `H` on it: the feedback gain of a clamped control is zero (the bound holds it
//! whatever the state does), that of a free one `−H_ff⁻¹ Q_ux,f`.

use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

/// The solution of the box QP: the step, which coordinates are free at it, and the
/// Cholesky factor of `H` restricted to them (`None` when none is free).
pub(crate) struct BoxStep {
    pub step: DVector<f64>,
    pub free: Vec<bool>,
    pub free_factor: Option<Cholesky<f64, Dyn>>,
}

/// The problem `min ½ kᵀ H k + gᵀ k` over `lo ≤ k ≤ hi`.
pub(crate) struct BoxQp<'a> {
    pub h: &'a DMatrix<f64>,
    pub g: &'a DVector<f64>,
    pub lo: &'a DVector<f64>,
    pub hi: &'a DVector<f64>,
}

const MAX_ITERATIONS: usize = 100;
const MIN_GRADIENT: f64 = 1e-10;
const MIN_RELATIVE_IMPROVEMENT: f64 = 1e-12;
const ARMIJO: f64 = 0.1;
const SHRINK: f64 = 0.6;
const MIN_STEP: f64 = 1e-22;

/// `H` restricted to the rows `rows` and columns `cols`.
fn restrict(h: &DMatrix<f64>, rows: &[usize], cols: &[usize]) -> DMatrix<f64> {
    DMatrix::from_fn(rows.len(), cols.len(), |i, j| h[(rows[i], cols[j])])
}

impl BoxQp<'_> {
    fn objective(&self, k: &DVector<f64>) -> f64 {
        0.5 * k.dot(&(self.h * k)) + self.g.dot(k)
    }

    fn clamp(&self, k: &DVector<f64>) -> DVector<f64> {
        DVector::from_fn(k.len(), |i, _| k[i].clamp(self.lo[i], self.hi[i]))
    }

    /// The gradient `g + H k` and the coordinates it does not push against their bound.
    fn free_coordinates(&self, k: &DVector<f64>) -> (DVector<f64>, Vec<usize>) {
        let grad = self.g + self.h * k;
        let (lo, hi) = (self.lo, self.hi);
        let free = (0..k.len())
            .filter(|&i| !((k[i] <= lo[i] && grad[i] > 0.0) || (k[i] >= hi[i] && grad[i] < 0.0)))
            .collect();
        (grad, free)
    }

    /// The projected step `clamp(k + t·search)` with the largest `t ∈ {1, 0.6, 0.36, …}`
    /// that decreases the objective by at least `ARMIJO · t · slope`, and its objective.
    fn armijo(
        &self,
        k: &DVector<f64>,
        value: f64,
        search: &DVector<f64>,
        slope: f64,
    ) -> Option<(DVector<f64>, f64)> {
        let mut t = 1.0;
        while t >= MIN_STEP {
            let trial = self.clamp(&(k + search * t));
            let v = self.objective(&trial);
            if v - value <= ARMIJO * t * slope {
                return Some((trial, v));
            }
            t *= SHRINK;
        }
        None
    }

    /// Solves the problem from `start` (clamped into the box); `None` when `H` is not
    /// positive definite on the free coordinates.
    pub fn solve(&self, start: &DVector<f64>) -> Option<BoxStep> {
        let n = self.g.len();
        let mut k = self.clamp(start);
        let mut value = self.objective(&k);
        for _ in 0..MAX_ITERATIONS {
            let (grad, f) = self.free_coordinates(&k);
            if f.is_empty() {
                break;
            }
            let chol = restrict(self.h, &f, &f).cholesky()?;
            let grad_f = DVector::from_fn(f.len(), |i, _| grad[f[i]]);
            if grad_f.norm() < MIN_GRADIENT {
                break;
            }
            // The Newton step on the free coordinates, the clamped ones held.
            let newton = -chol.solve(&grad_f);
            let mut search = DVector::zeros(n);
            for (i, &c) in f.iter().enumerate() {
                search[c] = newton[i];
            }
            let Some((next, v)) = self.armijo(&k, value, &search, grad.dot(&search)) else {
                break;
            };
            let improvement = value - v;
            (k, value) = (next, v);
            if improvement < MIN_RELATIVE_IMPROVEMENT * value.abs().max(1.0) {
                break;
            }
        }
        let (_, f) = self.free_coordinates(&k);
        let free_factor = match f.is_empty() {
            true => None,
            false => Some(restrict(self.h, &f, &f).cholesky()?),
        };
        Some(BoxStep {
            step: k,
            free: (0..n).map(|i| f.contains(&i)).collect(),
            free_factor,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The exact optimum of a box QP by enumerating which coordinates sit on which bound
    /// (3ⁿ cases) and solving the rest.
    fn brute_force(
        h: &DMatrix<f64>,
        g: &DVector<f64>,
        lo: &DVector<f64>,
        hi: &DVector<f64>,
    ) -> f64 {
        let n = g.len();
        let mut best = f64::INFINITY;
        for code in 0..3usize.pow(n as u32) {
            let mut k = DVector::zeros(n);
            let mut f = Vec::new();
            let mut c = code;
            for i in 0..n {
                match c % 3 {
                    0 => f.push(i),
                    1 => k[i] = lo[i],
                    _ => k[i] = hi[i],
                }
                c /= 3;
            }
            if !f.is_empty() {
                let hf = restrict(h, &f, &f);
                let rhs = DVector::from_fn(f.len(), |i, _| {
                    g[f[i]]
                        + (0..n)
                            .filter(|j| !f.contains(j))
                            .map(|j| h[(f[i], j)] * k[j])
                            .sum::<f64>()
                });
                let x = -hf.cholesky().expect("positive definite").solve(&rhs);
                for (i, &c) in f.iter().enumerate() {
                    k[c] = x[i];
                }
            }
            if (0..n).all(|i| k[i] >= lo[i] - 1e-12 && k[i] <= hi[i] + 1e-12) {
                best = best.min(BoxQp { h, g, lo, hi }.objective(&k));
            }
        }
        best
    }

    #[test]
    fn projected_newton_reaches_the_enumerated_optimum() {
        let mut seed = 1u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for n in 1..=4 {
            for _ in 0..50 {
                let a = DMatrix::from_fn(n, n, |_, _| next());
                let h = &a * a.transpose() + DMatrix::identity(n, n) * 0.1;
                let g = DVector::from_fn(n, |_, _| 3.0 * next());
                let lo = DVector::from_fn(n, |_, _| -0.5 - next().abs());
                let hi = DVector::from_fn(n, |_, _| 0.5 + next().abs());
                let start = DVector::from_fn(n, |_, _| next());
                let s = BoxQp {
                    h: &h,
                    g: &g,
                    lo: &lo,
                    hi: &hi,
                }
                .solve(&start)
                .expect("positive definite");
                let exact = brute_force(&h, &g, &lo, &hi);
                let got = BoxQp {
                    h: &h,
                    g: &g,
                    lo: &lo,
                    hi: &hi,
                }
                .objective(&s.step);
                assert!(
                    got - exact <= 1e-9 * exact.abs().max(1.0),
                    "n {n}: {got} vs {exact}"
                );
                for i in 0..n {
                    assert!(s.step[i] >= lo[i] && s.step[i] <= hi[i]);
                }
            }
        }
    }

    #[test]
    fn an_inactive_box_gives_the_newton_step_and_every_coordinate_free() {
        let h = DMatrix::from_row_slice(2, 2, &[2.0, 0.5, 0.5, 1.0]);
        let g = DVector::from_vec(vec![0.3, -0.2]);
        let big = DVector::from_element(2, 1e3);
        let s = BoxQp {
            h: &h,
            g: &g,
            lo: &(-&big),
            hi: &big,
        }
        .solve(&DVector::zeros(2))
        .expect("pd");
        let newton = -h.clone().cholesky().expect("pd").solve(&g);
        assert!((s.step - newton).norm() < 1e-12);
        assert_eq!(s.free, vec![true, true]);
    }

    #[test]
    fn a_pushed_coordinate_is_clamped_and_reported() {
        let h = DMatrix::from_row_slice(1, 1, &[1.0]);
        let g = DVector::from_vec(vec![-5.0]);
        let (lo, hi) = (DVector::from_vec(vec![-1.0]), DVector::from_vec(vec![1.0]));
        let s = BoxQp {
            h: &h,
            g: &g,
            lo: &lo,
            hi: &hi,
        }
        .solve(&DVector::zeros(1))
        .expect("pd");
        assert_eq!(s.step[0], 1.0);
        assert_eq!(s.free, vec![false]);
        assert!(s.free_factor.is_none());
    }
}
