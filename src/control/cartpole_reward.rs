//! The cart-pole's reward: PILCO's saturating cost on the pole tip's distance from upright
//! (Deisenroth & Rasmussen 2011), with the track's end folded in (the module docs of
//! [`crate::control::CartPoleSwingUp`]'s file give the task).

use nalgebra::{DMatrix, DVector};

use crate::check::{non_negative, positive};
use crate::error::{Error, Result, check_dim, check_finite};
use crate::task::Reward;

/// `−(1 − exp(−d² / (2σ²)) (1 − b(x)))` on `[x, ẋ, cos θ, sin θ, θ̇, F]` with `d² = (x +
/// l sin θ)² + (l cos θ − l)²`: PILCO's saturating cost, and optionally the track's end
/// folded in as `b(x) = 1 / (1 + exp(−(|x| − L)/w))` (beyond `±L` every step costs 1, as
/// the episode's evaluation charges the steps it does not run); analytic gradient and
/// Hessian.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartPoleReward {
    pole: f64,
    width: f64,
    dim: usize,
    track: Option<(f64, f64)>,
    penalty: f64,
}

impl CartPoleReward {
    /// The reward for a pole of length `pole` and a cost of width `width`, no track.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a non-positive length or width.
    pub fn new(pole: f64, width: f64) -> Result<Self> {
        positive("pole length", pole)?;
        positive("cost width", width)?;
        Ok(CartPoleReward {
            pole,
            width,
            dim: 6,
            track: None,
            penalty: 0.0,
        })
    }

    /// The same with the track's end at `±limit` over a width `width`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a non-positive limit or width.
    pub fn with_track(self, limit: f64, width: f64) -> Result<Self> {
        positive("track limit", limit)?;
        positive("track barrier width", width)?;
        Ok(CartPoleReward {
            track: Some((limit, width)),
            ..self
        })
    }

    /// The same with `penalty · b(x)` more cost (a step beyond the track costs
    /// `1 + penalty`): the planner's reward, which must prefer a hanging pole on the track
    /// to leaving it, where PILCO's cost is 1 either way (module docs).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a negative or non-finite penalty, or no track.
    pub fn with_track_penalty(self, penalty: f64) -> Result<Self> {
        non_negative("track penalty", penalty)?;
        if self.track.is_none() && penalty > 0.0 {
            return Err(Error::invalid("track penalty", "the reward has no track"));
        }
        Ok(CartPoleReward { penalty, ..self })
    }

    /// The same cost on the state alone, `[x, ẋ, cos θ, sin θ, θ̇]`: the terminal reward.
    pub fn on_state(self) -> Self {
        CartPoleReward { dim: 5, ..self }
    }

    /// `f = e g + p (g − 1)` (the reward is `f − 1`) with `e = exp(q d²)`, `g = 1 − b(x)`
    /// and `p` the track penalty: `f`, its gradient and Hessian over `(x, cos θ, sin θ)`.
    fn terms(&self, x: &DVector<f64>) -> Result<(f64, [f64; 3], [[f64; 3]; 3])> {
        check_dim("cart-pole reward input", self.dim, x.len())?;
        check_finite("cart-pole reward input", x.iter())?;
        let l = self.pole;
        let (dx, dy) = (x[0] + l * x[3], l * x[2] - l);
        let q = -0.5 / (self.width * self.width);
        let e = (q * (dx * dx + dy * dy)).exp();
        let gd = [2.0 * dx, 2.0 * l * dy, 2.0 * l * dx]; // ∇d²
        let dd = [
            [2.0, 0.0, 2.0 * l],
            [0.0, 2.0 * l * l, 0.0],
            [2.0 * l, 0.0, 2.0 * l * l],
        ];
        let ge: [f64; 3] = std::array::from_fn(|i| e * q * gd[i]);
        let he: [[f64; 3]; 3] = std::array::from_fn(|i| {
            std::array::from_fn(|j| e * (q * q * gd[i] * gd[j] + q * dd[i][j]))
        });
        // g = 1 − b and its derivatives in x (index 0).
        let (g, gx, gxx) = match self.track {
            Some((limit, w)) => {
                let b = 1.0 / (1.0 + (-(x[0].abs() - limit) / w).exp());
                let s = x[0].signum();
                (
                    1.0 - b,
                    -b * (1.0 - b) * s / w,
                    -b * (1.0 - b) * (1.0 - 2.0 * b) / (w * w),
                )
            }
            None => (1.0, 0.0, 0.0),
        };
        let (dg, p) = ([gx, 0.0, 0.0], self.penalty);
        let grad = std::array::from_fn(|i| g * ge[i] + (e + p) * dg[i]);
        let hess = std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                let own = if i == 0 && j == 0 { (e + p) * gxx } else { 0.0 };
                g * he[i][j] + ge[i] * dg[j] + dg[i] * ge[j] + own
            })
        });
        Ok((e * g + p * (g - 1.0), grad, hess))
    }
}

/// Indices of `x`, `cos θ`, `sin θ` in the reward's input.
const POS: [usize; 3] = [0, 2, 3];

impl Reward for CartPoleReward {
    fn dim(&self) -> usize {
        self.dim
    }

    fn value(&self, x: &DVector<f64>) -> Result<f64> {
        Ok(self.terms(x)?.0 - 1.0)
    }

    fn gradient(&self, x: &DVector<f64>) -> Result<DVector<f64>> {
        let (_, g, _) = self.terms(x)?;
        let mut out = DVector::zeros(self.dim);
        for (i, &p) in POS.iter().enumerate() {
            out[p] = g[i];
        }
        Ok(out)
    }

    fn hessian(&self, x: &DVector<f64>) -> Result<DMatrix<f64>> {
        let (_, _, h3) = self.terms(x)?;
        let mut h = DMatrix::zeros(self.dim, self.dim);
        for i in 0..3 {
            for j in 0..3 {
                h[(POS[i], POS[j])] = h3[i][j];
            }
        }
        Ok(h)
    }
}
