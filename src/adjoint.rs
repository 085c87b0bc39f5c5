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

use crate::error::{Result, check_dim};
use crate::gaussian::{CovStructure, Gaussian};
use crate::model::{MomentAdjoint, ProcessModel};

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

/// The default [`ProcessModel::jacobian_adjoint`]: central differences of the adjoint of
/// `u_kᵀ E[y]` along the right singular vectors `v_k` of the weight (see the trait).
pub(crate) fn differenced_jacobian_adjoint<M: ProcessModel + ?Sized>(
    model: &M,
    x: &Gaussian,
    weight: &DMatrix<f64>,
) -> Result<MomentAdjoint> {
    check_dim("Jacobian weight rows", model.output_dim(), weight.nrows())?;
    check_dim("Jacobian weight columns", model.input_dim(), weight.ncols())?;
    differenced_weight_adjoint(x, weight, |at, seed| model.adjoint(at, seed))
}

/// The sensitivities of `⟨M, ∂E[y]/∂μ⟩` from an adjoint `adjoint(x, seed)` of `E[y]`, by
/// central differences along the right singular vectors of `M` (`weight`, `D_y × D_x`).
pub(crate) fn differenced_weight_adjoint(
    x: &Gaussian,
    weight: &DMatrix<f64>,
    adjoint: impl Fn(&Gaussian, &MomentAdjoint) -> Result<MomentAdjoint>,
) -> Result<MomentAdjoint> {
    let (dy, dx) = weight.shape();
    let mut total = MomentAdjoint::zeros(dx);
    let largest = weight.amax();
    if largest == 0.0 {
        return Ok(total);
    }
    let svd = weight.clone().svd(true, true);
    let (u, vt) = (svd.u.expect("requested U"), svd.v_t.expect("requested Vᵀ"));
    for (k, &sigma) in svd.singular_values.iter().enumerate() {
        if sigma <= 1e-14 * largest {
            continue;
        }
        let direction = vt.row(k).transpose();
        let spread = direction.dot(&(x.cov() * &direction)).max(0.0).sqrt();
        let h = if x.structure() == CovStructure::Zero || spread == 0.0 {
            1e-6 * x.mean().amax().max(1.0)
        } else {
            1e-4 * spread
        };
        let seed = MomentAdjoint {
            mean: u.column(k).into_owned(),
            cov: DMatrix::zeros(dy, dy),
        };
        let at = |t: f64| -> Result<MomentAdjoint> {
            let shifted = Gaussian::trusted(x.mean() + &direction * t, x.cov().clone());
            adjoint(&shifted, &seed)
        };
        let (plus, minus) = (at(h)?, at(-h)?);
        let scale = sigma / (2.0 * h);
        total.mean += (plus.mean - minus.mean) * scale;
        total.cov += (plus.cov - minus.cov) * scale;
    }
    Ok(total)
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
