//! The planner's rewards in units of the returns seen so far, so that the learner is the
//! same for a task whose rewards are multiplied by any positive constant.
//!
//! With the returns `R_1 … R_m` of the past episodes, the scale is their standard
//! deviation `S` (the largest `|R_i|` when they are all equal, 1 when they are all 0 or
//! there are none), and the planner maximises `J / S`, every reward (and the exploration
//! bonus) divided by `S`. Everything the planners compare in absolute terms then is in
//! units of `S`: the gain tolerances of DDP and iLQR, iLQR's regularisation, the pull of
//! the multi-criteria scheme's reference states (`0.1 ‖x_ref − F(x, a)‖²`, docs/method.md
//! §7) and the exploration's caution. A reward `c r` gives returns `c R_i`, the scale
//! `c S` and the same `J / S`: the same plans (bit for bit when `c` is a power of two,
//! as then every product and the square root are exact; to rounding otherwise).

use nalgebra::{DMatrix, DVector};

use crate::error::Result;
use crate::gaussian::Gaussian;
use crate::task::{Reward, RewardMoments};

/// The scale `S` of past returns (module docs).
pub fn return_scale(returns: &[f64]) -> f64 {
    let finite: Vec<f64> = returns.iter().copied().filter(|r| r.is_finite()).collect();
    if finite.is_empty() {
        return 1.0;
    }
    let n = finite.len() as f64;
    let mean = finite.iter().sum::<f64>() / n;
    let std = (finite.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n).sqrt();
    let largest = finite.iter().fold(0.0_f64, |m, r| m.max(r.abs()));
    match (std, largest) {
        (s, _) if s > 0.0 && s.is_finite() => s,
        (_, l) if l > 0.0 && l.is_finite() => l,
        _ => 1.0,
    }
}

/// A reward multiplied by a positive `factor` (`1 / S`), with its moments and derivatives.
pub(crate) struct ScaledReward<'a> {
    pub(crate) inner: &'a dyn Reward,
    pub(crate) factor: f64,
}

impl Reward for ScaledReward<'_> {
    fn dim(&self) -> usize {
        self.inner.dim()
    }

    fn value(&self, x: &DVector<f64>) -> Result<f64> {
        Ok(self.factor * self.inner.value(x)?)
    }

    fn gradient(&self, x: &DVector<f64>) -> Result<DVector<f64>> {
        Ok(self.inner.gradient(x)? * self.factor)
    }

    fn hessian(&self, x: &DVector<f64>) -> Result<DMatrix<f64>> {
        Ok(self.inner.hessian(x)? * self.factor)
    }

    fn expected(&self, x: &Gaussian) -> Result<RewardMoments> {
        let m = self.inner.expected(x)?;
        Ok(RewardMoments {
            at_mean: self.factor * m.at_mean,
            mean: self.factor * m.mean,
            variance: self.factor * self.factor * m.variance,
        })
    }

    fn expected_gradient(&self, x: &Gaussian) -> Result<(DVector<f64>, DVector<f64>)> {
        let (d_mean, d_var) = self.inner.expected_gradient(x)?;
        Ok((d_mean * self.factor, d_var * (self.factor * self.factor)))
    }

    fn expected_cov_gradient(&self, x: &Gaussian) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
        let (d_mean, d_var) = self.inner.expected_cov_gradient(x)?;
        Ok((d_mean * self.factor, d_var * (self.factor * self.factor)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::QuadraticReward;

    #[test]
    fn the_scale_is_the_returns_spread_and_never_zero() {
        assert_eq!(return_scale(&[]), 1.0);
        assert_eq!(return_scale(&[0.0, 0.0]), 1.0);
        assert_eq!(return_scale(&[-4.0, -4.0]), 4.0);
        assert_eq!(return_scale(&[-1.0, 1.0]), 1.0);
        assert_eq!(return_scale(&[f64::NAN, -2.0, 2.0]), 2.0);
        // Multiplying the returns by a power of two multiplies the scale exactly.
        let r = [-9.3, -0.01, -4.1, -7.7];
        let scaled: Vec<f64> = r.iter().map(|v| v * 128.0).collect();
        assert_eq!(return_scale(&scaled), 128.0 * return_scale(&r));
    }

    #[test]
    fn a_scaled_reward_scales_its_moments_and_derivatives() {
        let inner = QuadraticReward::target(
            DVector::from_vec(vec![1.0, -0.5]),
            &DVector::from_vec(vec![2.0, 0.5]),
        )
        .unwrap();
        let r = ScaledReward {
            inner: &inner,
            factor: 0.25,
        };
        let x = Gaussian::new(
            DVector::from_vec(vec![0.2, 0.4]),
            DMatrix::from_row_slice(2, 2, &[0.3, 0.1, 0.1, 0.2]),
        )
        .unwrap();
        let (a, b) = (inner.expected(&x).unwrap(), r.expected(&x).unwrap());
        assert_eq!(b.mean, 0.25 * a.mean);
        assert_eq!(b.variance, 0.0625 * a.variance);
        let (ga, gb) = (
            inner.expected_gradient(&x).unwrap(),
            r.expected_gradient(&x).unwrap(),
        );
        assert_eq!(gb.0, ga.0 * 0.25);
        assert_eq!(gb.1, ga.1 * 0.0625);
        let (ca, cb) = (
            inner.expected_cov_gradient(&x).unwrap(),
            r.expected_cov_gradient(&x).unwrap(),
        );
        assert_eq!(cb.0, ca.0 * 0.25);
        assert_eq!(cb.1, ca.1 * 0.0625);
        assert_eq!(
            r.hessian(x.mean()).unwrap(),
            inner.hessian(x.mean()).unwrap() * 0.25
        );
        assert_eq!(r.dim(), 2);
    }
}
