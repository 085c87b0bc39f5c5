//! The default Jacobian adjoint of a process model by central differences (see
//! [`ProcessModel::jacobian_adjoint`]): `⟨M, ∂E[y]/∂μ⟩ = Σ_k σ_k u_kᵀ (∂E[y]/∂μ) v_k` over the
//! singular triplets of the weight `M`, each directional derivative a central difference of
//! the adjoint of `u_kᵀ E[y]`.

use nalgebra::DMatrix;

use super::{MomentAdjoint, ProcessModel};
use crate::error::{Result, check_dim};
use crate::gaussian::{CovStructure, Gaussian};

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
