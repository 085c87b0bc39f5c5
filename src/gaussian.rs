//! Multivariate Gaussian `N(μ, Σ)`, the currency between models and the planner.
//!
//! A [`Gaussian`] is validated on construction: the mean and covariance are finite, the
//! covariance is square with the mean's dimension, symmetric to a relative tolerance of
//! `1e-9`, and positive semi-definite (smallest eigenvalue `≥ −1e-9 ·` the largest diagonal entry).
//! Within the tolerance the stored covariance is symmetrised exactly, and whether it is
//! zero or diagonal is recorded, so that models can take the deterministic path (`Σ = 0`,
//! the paper's Eq. 1-4) or the cheap diagonal path (Eq. 13-16 with `(W ∘ W) σ²`).
//!
//! One rule bounds magnitudes: every mean and covariance entry is at most
//! [`MAX_MAGNITUDE`] (`1e100`) in absolute value, so that the traces, sums and products
//! that propagation forms (`A Σ Aᵀ`, `(W ∘ W) σ²`, quadratic forms of a few thousand
//! terms) stay far from `f64::MAX` ≈ `1.8e308`. [`Gaussian::new`] refuses more with
//! [`Error::TooLarge`], and every [`ProcessModel`](crate::ProcessModel) of the crate
//! applies the same check to its input (which may have been propagated rather than
//! constructed).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_dim, check_finite};

/// Relative tolerance of the symmetry and positive semi-definiteness checks.
pub const COV_TOLERANCE: f64 = 1e-9;

/// The largest magnitude of a mean or covariance entry (module docs): `1e100`.
pub const MAX_MAGNITUDE: f64 = 1e100;

/// Checks every entry of `x`'s mean and covariance: finite and within [`MAX_MAGNITUDE`]
/// (a NaN entry is refused explicitly: it passes every magnitude comparison).
///
/// # Errors
/// [`Error::NonFinite`] for a NaN or infinite entry, [`Error::TooLarge`] naming the first
/// entry beyond the bound.
pub(crate) fn check_magnitude(what: &str, mean: &DVector<f64>, cov: &DMatrix<f64>) -> Result<()> {
    let bad = |v: &f64| v.is_nan() || v.abs() > MAX_MAGNITUDE;
    let refuse = |name: String, v: f64| {
        Err(if v.is_finite() {
            Error::TooLarge {
                what: name,
                value: v,
                bound: MAX_MAGNITUDE,
            }
        } else {
            Error::NonFinite { what: name }
        })
    };
    if let Some(i) = mean.iter().position(bad) {
        return refuse(format!("{what} mean entry {i}"), mean[i]);
    }
    if let Some(k) = cov.iter().position(bad) {
        let n = cov.nrows();
        return refuse(
            format!("{what} covariance entry ({}, {})", k % n, k / n),
            cov[k],
        );
    }
    Ok(())
}

/// A square, finite, symmetric (symmetrised within [`COV_TOLERANCE`]) and PSD matrix
/// that is not a covariance (e.g. a reward's weight), so without the magnitude bound.
///
/// # Errors
/// As [`Gaussian::new`] but for [`Error::TooLarge`], naming `what`.
pub(crate) fn psd_matrix(what: &str, m: DMatrix<f64>) -> Result<DMatrix<f64>> {
    check_dim(&format!("{what} columns"), m.nrows(), m.ncols())?;
    check_finite(what, m.iter())?;
    let m = symmetrised(m, what)?;
    check_psd(&m, structure_of(&m), what)?;
    Ok(m)
}

/// The nearest positive semi-definite matrix to a symmetric `m` in the Frobenius norm:
/// its negative eigenvalues set to 0 (`m` itself when it is PSD). Used where sums of
/// approximate moments (a state-change model's covariance) or a non-convex cost's
/// curvature (iLQR) must be made PSD.
pub(crate) fn nearest_psd(m: DMatrix<f64>) -> DMatrix<f64> {
    let eig = m.clone().symmetric_eigen();
    if eig.eigenvalues.iter().all(|&l| l >= 0.0) {
        return m;
    }
    let clipped = eig.eigenvalues.map(|l| l.max(0.0));
    &eig.eigenvectors * DMatrix::from_diagonal(&clipped) * eig.eigenvectors.transpose()
}

/// The checks of a point input `x`: finite ("`what` mean"), within [`MAX_MAGNITUDE`].
pub(crate) fn check_point(what: &str, x: &DVector<f64>) -> Result<()> {
    if !x.iter().all(|v| v.is_finite()) {
        return Err(Error::NonFinite {
            what: format!("{what} mean"),
        });
    }
    check_magnitude(what, x, &DMatrix::zeros(0, 0))
}

/// [`check_magnitude`] of a model's input.
pub(crate) fn check_input(what: &str, x: &Gaussian) -> Result<()> {
    check_magnitude(what, &x.mean, &x.cov)
}

/// A validated multivariate normal distribution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawGaussian", into = "RawGaussian")]
pub struct Gaussian {
    mean: DVector<f64>,
    cov: DMatrix<f64>,
    structure: CovStructure,
}

/// What a covariance matrix looks like, found once at construction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CovStructure {
    /// All entries are exactly zero: a point mass.
    Zero,
    /// All off-diagonal entries are exactly zero.
    Diagonal,
    /// A general covariance matrix.
    Full,
}

/// The serialised form: `{"mean": [...], "cov": [[row], ...]}`.
#[derive(Serialize, Deserialize)]
struct RawGaussian {
    mean: Vec<f64>,
    cov: Vec<Vec<f64>>,
}

impl Gaussian {
    /// Builds `N(mean, cov)` after checking dimensions, finiteness, magnitudes, symmetry
    /// and PSD-ness.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`], [`Error::NonFinite`], [`Error::TooLarge`] (an entry
    /// beyond [`MAX_MAGNITUDE`]), [`Error::NotSymmetric`] or [`Error::NotPsd`].
    pub fn new(mean: DVector<f64>, cov: DMatrix<f64>) -> Result<Self> {
        let g = Self::rescaled(mean, cov)?;
        check_psd(&g.cov, g.structure, "covariance")?;
        Ok(g)
    }

    /// [`Self::new`] without the eigenvalue check, for `cov = D Σ Dᵀ` with `D` a positive
    /// diagonal and `Σ` the covariance of a valid Gaussian (an input rescaled to a model's
    /// units: such a scaling keeps `Σ` positive semi-definite).
    pub(crate) fn rescaled(mean: DVector<f64>, cov: DMatrix<f64>) -> Result<Self> {
        let n = mean.len();
        check_finite("Gaussian mean", mean.iter())?;
        check_dim("covariance rows", n, cov.nrows())?;
        check_dim("covariance columns", n, cov.ncols())?;
        check_finite("covariance", cov.iter())?;
        check_magnitude("Gaussian", &mean, &cov)?;
        let cov = symmetrised(cov, "covariance")?;
        let structure = structure_of(&cov);
        Ok(Gaussian {
            mean,
            cov,
            structure,
        })
    }

    /// Builds `N(mean, cov)` from values the crate computed itself (model predictions,
    /// block-diagonal model inputs): symmetrises and classifies, without the eigenvalue check.
    pub(crate) fn trusted(mean: DVector<f64>, mut cov: DMatrix<f64>) -> Self {
        debug_assert_eq!(mean.len(), cov.nrows());
        // (Σ + Σᵀ)/2 as 0.5 Σ_ij + 0.5 Σ_ji, in place.
        for c in 0..cov.ncols() {
            for r in c..cov.nrows() {
                let v = 0.5 * cov[(r, c)] + 0.5 * cov[(c, r)];
                cov[(r, c)] = v;
                cov[(c, r)] = v;
            }
        }
        let structure = structure_of(&cov);
        Gaussian {
            mean,
            cov,
            structure,
        }
    }

    /// A point mass at a `mean` the crate computed itself (finite): [`Self::trusted`] with
    /// a zero covariance.
    pub(crate) fn trusted_point(mean: DVector<f64>) -> Self {
        let n = mean.len();
        Gaussian {
            mean,
            cov: DMatrix::zeros(n, n),
            structure: CovStructure::Zero,
        }
    }

    /// A point mass at `mean` (zero covariance).
    pub fn point(mean: DVector<f64>) -> Result<Self> {
        let n = mean.len();
        Self::new(mean, DMatrix::zeros(n, n))
    }

    /// `N(mean, diag(variances))`; every variance must be finite and non-negative.
    pub fn diagonal(mean: DVector<f64>, variances: &DVector<f64>) -> Result<Self> {
        check_dim("variances", mean.len(), variances.len())?;
        Self::new(mean, DMatrix::from_diagonal(variances))
    }

    /// `N(mean, σ² I)` from the common variance `σ²` (variances, as in [`Self::diagonal`]
    /// and [`Self::new`]).
    ///
    /// # Errors
    /// A variance that is negative or not finite; a non-finite mean.
    pub fn isotropic(mean: DVector<f64>, variance: f64) -> Result<Self> {
        if !variance.is_finite() || variance < 0.0 {
            return Err(Error::invalid(
                "variance",
                format!("{variance} is not a finite, non-negative number"),
            ));
        }
        let n = mean.len();
        Self::new(mean, DMatrix::from_diagonal_element(n, n, variance))
    }

    /// The dimension.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// The mean vector μ.
    pub fn mean(&self) -> &DVector<f64> {
        &self.mean
    }

    /// The covariance matrix Σ (exactly symmetric).
    pub fn cov(&self) -> &DMatrix<f64> {
        &self.cov
    }

    /// The diagonal of Σ.
    pub fn variances(&self) -> DVector<f64> {
        self.cov.diagonal()
    }

    /// Whether Σ is zero, diagonal or full.
    pub fn structure(&self) -> CovStructure {
        self.structure
    }

    /// Splits into mean and covariance.
    pub fn into_parts(self) -> (DVector<f64>, DMatrix<f64>) {
        (self.mean, self.cov)
    }
}

fn symmetrised(cov: DMatrix<f64>, what: &str) -> Result<DMatrix<f64>> {
    let n = cov.nrows();
    let scale = cov.amax();
    for c in 0..n {
        for r in (c + 1)..n {
            let asymmetry = (cov[(r, c)] - cov[(c, r)]).abs();
            if asymmetry > COV_TOLERANCE * scale {
                return Err(Error::NotSymmetric {
                    what: what.to_string(),
                    row: r,
                    col: c,
                    asymmetry,
                });
            }
        }
    }
    // Halves first: `(C + Cᵀ) / 2` overflows for entries near f64::MAX.
    let sym = &cov * 0.5 + cov.transpose() * 0.5;
    check_finite(what, sym.iter())?;
    Ok(sym)
}

fn structure_of(cov: &DMatrix<f64>) -> CovStructure {
    if cov.iter().all(|&v| v == 0.0) {
        return CovStructure::Zero;
    }
    let n = cov.nrows();
    let off_zero = (0..n).all(|c| (0..n).all(|r| r == c || cov[(r, c)] == 0.0));
    if off_zero {
        CovStructure::Diagonal
    } else {
        CovStructure::Full
    }
}

/// Checks positive semi-definiteness of a symmetric matrix.
pub(crate) fn check_psd(cov: &DMatrix<f64>, structure: CovStructure, what: &str) -> Result<()> {
    let min_eigenvalue = match structure {
        CovStructure::Zero => return Ok(()),
        CovStructure::Diagonal => cov.diagonal().min(),
        CovStructure::Full => cov.clone().symmetric_eigenvalues().min(),
    };
    if !min_eigenvalue.is_finite() {
        // The eigen-solver overflowed: entries too large to be a usable covariance.
        return Err(Error::NonFinite {
            what: format!("{what} (its eigenvalues overflow)"),
        });
    }
    let scale = cov.diagonal().amax();
    if min_eigenvalue < -COV_TOLERANCE * scale {
        return Err(Error::NotPsd {
            what: what.to_string(),
            min_eigenvalue,
        });
    }
    Ok(())
}

impl TryFrom<RawGaussian> for Gaussian {
    type Error = Error;
    fn try_from(raw: RawGaussian) -> Result<Self> {
        let n = raw.mean.len();
        check_dim("covariance rows", n, raw.cov.len())?;
        for row in &raw.cov {
            check_dim("covariance row length", n, row.len())?;
        }
        let cov = DMatrix::from_fn(n, n, |r, c| raw.cov[r][c]);
        Gaussian::new(DVector::from_vec(raw.mean), cov)
    }
}

impl From<Gaussian> for RawGaussian {
    fn from(g: Gaussian) -> Self {
        let n = g.dim();
        RawGaussian {
            mean: g.mean.iter().copied().collect(),
            cov: (0..n)
                .map(|r| g.cov.row(r).iter().copied().collect())
                .collect(),
        }
    }
}
