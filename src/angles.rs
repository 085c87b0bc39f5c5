//! [`UnitCircle`]: a process model whose output holds angles as `(cos θ, sin θ)` pairs,
//! with each predicted pair put back on the unit circle.
//!
//! A learned model predicts `cos θ` and `sin θ` as two free outputs, so its prediction
//! leaves the circle (by a few per cent a step on the cart-pole), and a chain of such
//! predictions feeds the next model inputs it never saw in training. For an output
//! `y ~ N(m, S)` with Jacobian `J = ∂m/∂μ` and a pair `p = (m_i, m_{i+1})`, `r = ‖p‖`:
//!
//! ```text
//! m'_pair = p / r                                   (the nearest point of the circle)
//! P       = ∂(p/r)/∂p = (I − n nᵀ) / r,  n = p / r
//! T       = I with the pair's block replaced by P
//! E[y'] = m',   cov[y'] = T S Tᵀ,   ∂E[y']/∂μ = T J
//! ```
//!
//! the first-order (delta-method) propagation of the projection; exact for a point input.
//! The radial direction's variance goes to 0: the projected state is on the circle.
//!
//! Adjoint ([`ProcessModel::adjoint`]), for output sensitivities `(g', G')`: the inner
//! model's adjoint of `(g, G) = (Tᵀ g' + c, Tᵀ G' T)`, where `c_j = 2 ⟨G', (∂T/∂m_j) S Tᵀ⟩`
//! (the covariance's dependence on the mean through `T`) and
//! `∂P/∂p_j = −(p_j I + e_j pᵀ + p e_jᵀ) / r³ + 3 p_j p pᵀ / r⁵`.

use nalgebra::{DMatrix, DVector, Matrix2, Vector2};

use crate::error::{Error, Result, check_dim};
use crate::gaussian::Gaussian;
use crate::model::{MomentAdjoint, PointPrediction, Prediction, ProcessModel};

/// Radii below this are not projected: the pair has no direction (an error, not a
/// silent NaN).
const MIN_RADIUS: f64 = 1e-9;

/// A model whose outputs at `angles[k], angles[k] + 1` are `(cos θ_k, sin θ_k)`, projected
/// onto the unit circle (module docs).
#[derive(Debug, Clone)]
pub struct UnitCircle<M> {
    inner: M,
    angles: Vec<usize>,
}

impl<M: ProcessModel> UnitCircle<M> {
    /// Wraps `inner`, whose outputs `a, a + 1` for each `a` in `angles` are a cosine and
    /// a sine.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a pair beyond the output or pairs that overlap.
    pub fn new(inner: M, angles: &[usize]) -> Result<Self> {
        check_angles(angles, inner.output_dim())?;
        Ok(UnitCircle {
            inner,
            angles: angles.to_vec(),
        })
    }

    /// The wrapped model.
    pub fn inner(&self) -> &M {
        &self.inner
    }

    /// The positions of the cosines.
    pub fn angles(&self) -> &[usize] {
        &self.angles
    }
}

/// Checks that every `(a, a + 1)` lies within `dim` and no two pairs overlap.
///
/// # Errors
/// [`Error::InvalidParameter`] as above.
pub fn check_angles(angles: &[usize], dim: usize) -> Result<()> {
    let mut used = vec![false; dim];
    for &a in angles {
        if a + 1 >= dim {
            return Err(Error::invalid(
                "angles",
                format!("the pair at {a} does not fit a state of dimension {dim}"),
            ));
        }
        if used[a] || used[a + 1] {
            return Err(Error::invalid(
                "angles",
                format!("the pair at {a} overlaps another"),
            ));
        }
        used[a] = true;
        used[a + 1] = true;
    }
    Ok(())
}

/// The pair at `a` of `m`, its radius (checked) and `P` (module docs).
fn pair(m: &DVector<f64>, a: usize) -> Result<(Vector2<f64>, f64, Matrix2<f64>)> {
    let p = Vector2::new(m[a], m[a + 1]);
    let r = p.norm();
    if r.is_nan() || r <= MIN_RADIUS {
        return Err(Error::invalid(
            "predicted angle",
            format!("(cos, sin) = ({}, {}) has no direction", p[0], p[1]),
        ));
    }
    let n = p / r;
    Ok((p, r, (Matrix2::identity() - n * n.transpose()) / r))
}

/// `T` of the module docs at the mean `m`.
fn linearisation(m: &DVector<f64>, angles: &[usize]) -> Result<DMatrix<f64>> {
    let mut t = DMatrix::identity(m.len(), m.len());
    for &a in angles {
        let (_, _, p) = pair(m, a)?;
        t.view_mut((a, a), (2, 2)).copy_from(&p);
    }
    Ok(t)
}

/// Projects a prediction's mean, covariance and Jacobian (module docs), in place: `T`
/// differs from `I` only in each pair's block, so `T S Tᵀ` and `T J` change only the pairs'
/// rows and columns.
///
/// # Errors
/// [`Error::InvalidParameter`] for a pair of radius 0 or an output of the wrong size.
pub fn project_prediction(p: Prediction, angles: &[usize]) -> Result<Prediction> {
    check_angles(angles, p.mean.len())?;
    project_checked(p, angles)
}

/// [`project_prediction`] for pairs checked already against the model's output (a
/// prediction shorter than that is still an error, not a panic).
fn project_checked(mut p: Prediction, angles: &[usize]) -> Result<Prediction> {
    check_room(angles, p.mean.len())?;
    let has_cov = p.cov.iter().any(|&c| c != 0.0);
    let cov = has_cov.then_some(&mut p.cov);
    project_parts(&mut p.mean, cov, p.jacobian.as_mut(), angles)?;
    if has_cov {
        let n = p.cov.nrows();
        for r in 0..n {
            for c in r + 1..n {
                let v = 0.5 * (p.cov[(r, c)] + p.cov[(c, r)]);
                p.cov[(r, c)] = v;
                p.cov[(c, r)] = v;
            }
        }
    }
    Ok(p)
}

/// A prediction of length `len` that holds every pair.
fn check_room(angles: &[usize], len: usize) -> Result<()> {
    let needed = angles.iter().map(|a| a + 2).max().unwrap_or(0);
    if len < needed {
        return Err(Error::DimensionMismatch {
            what: "prediction holding the angles".into(),
            expected: needed,
            got: len,
        });
    }
    Ok(())
}

/// The projection of the mean, and of the covariance's rows and columns and the
/// Jacobian's rows when given, pair by pair (the covariance not yet symmetrised).
fn project_parts(
    mean: &mut DVector<f64>,
    mut cov: Option<&mut DMatrix<f64>>,
    mut jacobian: Option<&mut DMatrix<f64>>,
    angles: &[usize],
) -> Result<()> {
    for &a in angles {
        let (v, r, block) = pair(mean, a)?;
        mean[a] = v[0] / r;
        mean[a + 1] = v[1] / r;
        if let Some(cov) = cov.as_deref_mut() {
            let rows = block * cov.fixed_rows::<2>(a);
            cov.fixed_rows_mut::<2>(a).copy_from(&rows);
            let cols = cov.fixed_columns::<2>(a) * block.transpose();
            cov.fixed_columns_mut::<2>(a).copy_from(&cols);
        }
        if let Some(j) = jacobian.as_deref_mut() {
            let rows = block * j.fixed_rows::<2>(a);
            j.fixed_rows_mut::<2>(a).copy_from(&rows);
        }
    }
    Ok(())
}

impl<M: ProcessModel> ProcessModel for UnitCircle<M> {
    fn input_dim(&self) -> usize {
        self.inner.input_dim()
    }

    fn output_dim(&self) -> usize {
        self.inner.output_dim()
    }

    fn can_predict(&self) -> bool {
        self.inner.can_predict()
    }

    fn predict(&self, x: &Gaussian, with_jacobian: bool) -> Result<Prediction> {
        project_checked(self.inner.predict(x, with_jacobian)?, &self.angles)
    }

    fn predict_point(&self, x: &DVector<f64>, with_jacobian: bool) -> Result<PointPrediction> {
        let mut p = self.inner.predict_point(x, with_jacobian)?;
        check_room(&self.angles, p.mean.len())?;
        project_parts(&mut p.mean, None, p.jacobian.as_mut(), &self.angles)?;
        Ok(p)
    }

    fn predict_points(&self, inputs: &[DVector<f64>]) -> Result<Vec<DVector<f64>>> {
        let mut means = self.inner.predict_points(inputs)?;
        for m in &mut means {
            check_room(&self.angles, m.len())?;
            project_parts(m, None, None, &self.angles)?;
        }
        Ok(means)
    }

    fn predict_batch(&self, inputs: &[Gaussian]) -> Result<Vec<Prediction>> {
        self.inner
            .predict_batch(inputs)?
            .into_iter()
            .map(|p| project_checked(p, &self.angles))
            .collect()
    }

    fn has_adjoint(&self) -> bool {
        self.inner.has_adjoint()
    }

    fn adjoint(&self, x: &Gaussian, output: &MomentAdjoint) -> Result<MomentAdjoint> {
        let dy = self.output_dim();
        check_dim("adjoint of the output mean", dy, output.mean.len())?;
        check_dim("adjoint of the output covariance", dy, output.cov.nrows())?;
        let p = self.inner.predict(x, false)?;
        let t = linearisation(&p.mean, &self.angles)?;
        let mut mean = t.transpose() * &output.mean;
        // c_j = ⟨G' + G'ᵀ, (∂T/∂m_j) S Tᵀ⟩ for the pair's components j.
        let st = &p.cov * t.transpose();
        let g = &output.cov + output.cov.transpose();
        for &a in &self.angles {
            let (v, r, _) = pair(&p.mean, a)?;
            for j in 0..2 {
                let e = if j == 0 {
                    Vector2::new(1.0, 0.0)
                } else {
                    Vector2::new(0.0, 1.0)
                };
                let dp = -(Matrix2::identity() * v[j] + e * v.transpose() + v * e.transpose())
                    / r.powi(3)
                    + v * v.transpose() * (3.0 * v[j] / r.powi(5));
                // (∂T/∂m_j) S Tᵀ has rows a, a+1 only: dp · (S Tᵀ)[a..a+2, :].
                let dp = DMatrix::from_column_slice(2, 2, dp.as_slice());
                let rows = dp * st.rows(a, 2);
                mean[a + j] += g.rows(a, 2).dot(&rows);
            }
        }
        let cov = t.transpose() * &output.cov * &t;
        self.inner.adjoint(x, &MomentAdjoint { mean, cov })
    }
}
