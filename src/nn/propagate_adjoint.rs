//! Reverse mode through the diagonal propagation of a network (Eq. 5-16): the
//! sensitivities of a scalar `J` to the input's `(μ, Σ)` from those to the output moments
//! `(E[y], cov[y])`, every path included.
//!
//! With the forward recursion of [`crate::nn::propagate`] (`p_i = W_i μ_{i−1} + b_i`,
//! `s_1 = diag(W_1 Σ W_1ᵀ)`, `s_i = (W_i ∘ W_i) v_{i−1}`, `(μ_i, v_i) = (Erelu, Vrelu)(p_i,
//! s_i)`, `E[y] = W μ_n + b`, `cov[y] = W diag(v_n) Wᵀ`) and `(g, G)` the output
//! sensitivities:
//!
//! ```text
//! λ_μn = Wᵀ g,   λ_vn[j] = w_jᵀ G w_j                          (w_j: column j of W)
//! λ_p = λ_μ ∘ ∂Erelu/∂p + λ_v ∘ ∂Vrelu/∂p,   λ_s = λ_μ ∘ ∂Erelu/∂s + λ_v ∘ ∂Vrelu/∂s
//! λ_μ(i−1) = W_iᵀ λ_p,   λ_v(i−1) = (W_i ∘ W_i)ᵀ λ_s             (i ≥ 2)
//! ∂J/∂μ = W_1ᵀ λ_p1,   ∂J/∂Σ = W_1ᵀ diag(λ_s1) W_1
//! ```
//!
//! One backward pass with a single column: cheaper than the `D_y`-column Jacobian. A point
//! input runs the same recursion at `s = 0` (where the rectified moments are `relu`'s and
//! their `s`-slopes the one-sided limits), which gives the exact `∂E[y]/∂μ` and the
//! small-variance limit of `∂J/∂Σ`.

use nalgebra::DVector;

use crate::gaussian::Gaussian;
use crate::linalg::{self, Packed};
use crate::model::MomentAdjoint;
use crate::nn::mlp::{Layer, Mlp};
use crate::nn::propagate::{diagonal_hidden_single, first_layer_variances};
use crate::rectified::MomentColumns;

impl Mlp {
    /// The diagonal mode's adjoint (module docs); `x` has the network's input width.
    pub(crate) fn diagonal_adjoint(&self, x: &Gaussian, out: &MomentAdjoint) -> MomentAdjoint {
        let (hidden, last) = self.split();
        if hidden.is_empty() {
            return affine_adjoint(last, out);
        }
        let s1 = first_layer_variances(&hidden[0], x);
        let (top, below) = diagonal_hidden_single(hidden, x.mean().as_slice(), s1);
        let mut lam_mu = wt_times(last, out.mean.as_slice());
        let mut lam_var = DVector::from_iterator(
            last.n_in(),
            last.w.column_iter().map(|w| w.dot(&(&out.cov * w))),
        );
        for (i, layer) in hidden.iter().enumerate().rev() {
            let m: &MomentColumns = if i + 1 == hidden.len() {
                &top
            } else {
                &below[i]
            };
            let lam_p = chain(&lam_mu, &lam_var, &m.dmean_dmu, &m.dvar_dmu);
            let lam_s = chain(&lam_mu, &lam_var, &m.dmean_ds, &m.dvar_ds);
            if i == 0 {
                return first_layer_adjoint(layer, &lam_p, &lam_s);
            }
            let (p, s) = (column(&lam_p), column(&lam_s));
            let (mu, var) = linalg::gemv_t_mean_var(&layer.packed, &p, &s);
            lam_mu = DVector::from_column_slice(mu.column(0));
            lam_var = DVector::from_column_slice(var.column(0));
        }
        unreachable!("the loop returns at the first layer")
    }

    /// `∂F/∂xᵀ v` at a point (the deterministic network), by one backward pass.
    pub(crate) fn point_vjp(&self, x: &DVector<f64>, v: &DVector<f64>) -> DVector<f64> {
        let (hidden, last) = self.split();
        let mut h = x.as_slice().to_vec();
        let mut active = Vec::with_capacity(hidden.len());
        for layer in hidden {
            let mut p = vec![0.0; layer.n_out()];
            linalg::gemv(&layer.packed, &h, &mut p);
            for (pk, bk) in p.iter_mut().zip(layer.b.iter()) {
                *pk += bk;
            }
            active.push(p.iter().map(|&v| v > 0.0).collect::<Vec<bool>>());
            h = p.iter().map(|&v| v.max(0.0)).collect();
        }
        let mut back = wt_times(last, v.as_slice());
        for (layer, on) in hidden.iter().zip(&active).rev() {
            for (b, &a) in back.iter_mut().zip(on) {
                if !a {
                    *b = 0.0;
                }
            }
            back = wt_times(layer, back.as_slice());
        }
        back
    }
}

/// `Wᵀ v` through the packed kernels.
fn wt_times(layer: &Layer, v: &[f64]) -> DVector<f64> {
    let out = linalg::gemv_t(&layer.packed, &column(&DVector::from_column_slice(v)));
    DVector::from_column_slice(out.column(0))
}

/// A vector as a one-column packed matrix.
fn column(v: &DVector<f64>) -> Packed {
    let mut p = Packed::zeros(v.len(), 1);
    p.column_mut(0).copy_from_slice(v.as_slice());
    p
}

/// `λ_μ ∘ a + λ_v ∘ b`.
fn chain(lam_mu: &DVector<f64>, lam_var: &DVector<f64>, a: &[f64], b: &[f64]) -> DVector<f64> {
    DVector::from_iterator(
        a.len(),
        (0..a.len()).map(|k| lam_mu[k] * a[k] + lam_var[k] * b[k]),
    )
}

/// `(W_1ᵀ λ_p, W_1ᵀ diag(λ_s) W_1)`.
fn first_layer_adjoint(layer: &Layer, lam_p: &DVector<f64>, lam_s: &DVector<f64>) -> MomentAdjoint {
    let mut scaled = layer.w.clone();
    for (mut row, &l) in scaled.row_iter_mut().zip(lam_s.iter()) {
        row *= l;
    }
    MomentAdjoint {
        mean: layer.w.tr_mul(lam_p),
        cov: crate::adjoint::symmetric(layer.w.tr_mul(&scaled)),
    }
}

/// A network without hidden layers: `E[y] = W μ + b`, `cov[y] = W Σ Wᵀ`.
fn affine_adjoint(layer: &Layer, out: &MomentAdjoint) -> MomentAdjoint {
    MomentAdjoint {
        mean: layer.w.tr_mul(&out.mean),
        cov: crate::adjoint::symmetric(layer.w.tr_mul(&(&out.cov * &layer.w))),
    }
}
