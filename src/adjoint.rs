//! Reverse-mode helpers shared by the models' [`ProcessModel::adjoint`] implementations.
//!
//! Conventions (see [`crate::model`]): for a scalar `J` and a symmetric matrix argument
//! `Σ`, `∂J/∂Σ` is the symmetric `G` with `dJ = ⟨G, dΣ⟩` for symmetric `dΣ`. So for
//! `C = A Σ Aᵀ`, `∂J/∂Σ = Aᵀ (∂J/∂C) A`; for `C = A Σ Bᵀ + B Σ Aᵀ`,
//! `∂J/∂Σ = Aᵀ G B + Bᵀ G A` and `∂J/∂A = 2 G B Σ` (with `G` symmetric).
//!
//! The projection onto the PSD cone `P(C) = V max(Λ, 0) Vᵀ` (`C = V Λ Vᵀ`) has the
//! adjoint `V (F ∘ (Vᵀ G V)) Vᵀ` with `F_ij = (f(λ_i) − f(λ_j)) / (λ_i − λ_j)` and
//! `F_ii = f′(λ_i)`, `f = max(·, 0)` (the Daleckii-Krein formula).

use nalgebra::{DMatrix, DVector};

use crate::model::MomentAdjoint;

/// `(G + Gᵀ) / 2`.
pub(crate) fn symmetric(g: DMatrix<f64>) -> DMatrix<f64> {
    (&g + g.transpose()) * 0.5
}

/// The adjoint of [`crate::gaussian::nearest_psd`] at the symmetric `m`: the output
/// sensitivity `g` mapped back to `m` (module docs). `g` itself when `m` is PSD.
pub(crate) fn nearest_psd_adjoint(m: &DMatrix<f64>, g: &DMatrix<f64>) -> DMatrix<f64> {
    let eig = m.clone().symmetric_eigen();
    if eig.eigenvalues.iter().all(|&l| l >= 0.0) {
        return g.clone();
    }
    let (l, v) = (&eig.eigenvalues, &eig.eigenvectors);
    let f = |x: f64| x.max(0.0);
    let mut inner = v.transpose() * g * v;
    let n = l.len();
    for j in 0..n {
        for i in 0..n {
            let gap = l[i] - l[j];
            let w = if gap.abs() > 1e-12 * (l[i].abs() + l[j].abs()).max(1e-300) {
                (f(l[i]) - f(l[j])) / gap
            } else if l[i] > 0.0 {
                1.0
            } else {
                0.0
            };
            inner[(i, j)] *= w;
        }
    }
    symmetric(v * inner * v.transpose())
}

/// Splits the sensitivity to a stage input `N([μ; a], blockdiag(Σ, 0))` into that to the
/// state `(μ, Σ)` (the first `dx` components) and that to the action `a`.
pub(crate) fn split_stage_input(input: &MomentAdjoint, dx: usize) -> (MomentAdjoint, DVector<f64>) {
    let da = input.mean.len() - dx;
    let state = MomentAdjoint {
        mean: input.mean.rows(0, dx).into_owned(),
        cov: input.cov.view((0, 0), (dx, dx)).into_owned(),
    };
    (state, input.mean.rows(dx, da).into_owned())
}
