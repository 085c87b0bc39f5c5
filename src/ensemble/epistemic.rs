//! The members' spread at points: what optimistic planning asks of an ensemble
//! ([`crate::rl::Optimism`]). With member means `m_k` and their mean `m̄`, the spread is
//! `σ_j = √((1/K) Σ_k (m_kj − m̄_j)²)` and its Jacobian row
//! `∂σ_j/∂x = Σ_k (m_kj − m̄_j)(J_kj − J̄_j) / (K σ_j)` (zero where `σ_j = 0`).

use nalgebra::{DMatrix, DVector};

use super::{Ensemble, EpistemicPoint, MeanAndSpread, mean_of};
use crate::error::Result;
use crate::model::{Epistemic, LearningModel};

/// The members' mean and their standard deviation about it (the module docs).
impl<M: LearningModel> Epistemic for Ensemble<M> {
    fn epistemic_point(&self, x: &DVector<f64>, with_jacobian: bool) -> Result<EpistemicPoint> {
        let points = self
            .members
            .iter()
            .map(|m| m.predict_point(x, with_jacobian))
            .collect::<Result<Vec<_>>>()?;
        let k = points.len() as f64;
        let mean = mean_of(points.iter().map(|p| &p.mean));
        let var = points.iter().fold(DVector::zeros(mean.len()), |acc, p| {
            acc + (&p.mean - &mean).map(|d| d * d)
        }) / k;
        let std = var.map(f64::sqrt);
        let (mean_jacobian, std_jacobian) = if with_jacobian {
            let jacobians = super::member_jacobians(points.iter().map(|p| p.jacobian.as_ref()))?;
            let jbar = mean_of(jacobians.iter().copied());
            let mut dstd = DMatrix::zeros(jbar.nrows(), jbar.ncols());
            for (p, j) in points.iter().zip(&jacobians) {
                let d = &p.mean - &mean;
                for r in 0..dstd.nrows() {
                    let row = (j.row(r) - jbar.row(r)) * d[r];
                    let mut target = dstd.row_mut(r);
                    target += row;
                }
            }
            for r in 0..dstd.nrows() {
                let scale = if std[r] > 0.0 {
                    1.0 / (k * std[r])
                } else {
                    0.0
                };
                dstd.row_mut(r).scale_mut(scale);
            }
            (Some(jbar), Some(dstd))
        } else {
            (None, None)
        };
        Ok(EpistemicPoint {
            mean,
            std,
            mean_jacobian,
            std_jacobian,
        })
    }

    /// Through each member's batch ([`ProcessModel::predict_points`](crate::ProcessModel::predict_points)):
    /// `m̄` is [`ProcessModel::predict_points`](crate::ProcessModel::predict_points)' mean, bit for bit.
    fn epistemic_points(&self, inputs: &[DVector<f64>]) -> Result<Vec<MeanAndSpread>> {
        let batches = self
            .members
            .iter()
            .map(|m| m.predict_points(inputs))
            .collect::<Result<Vec<_>>>()?;
        let k = batches.len() as f64;
        Ok((0..inputs.len())
            .map(|i| {
                let mean = mean_of(batches.iter().map(|b| &b[i]));
                let var = batches.iter().fold(DVector::zeros(mean.len()), |acc, b| {
                    acc + (&b[i] - &mean).map(|d| d * d)
                }) / k;
                (mean, var.map(f64::sqrt))
            })
            .collect())
    }
}
