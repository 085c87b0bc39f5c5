//! The bookkeeping of one training call ([`crate::nn::train`]): minibatches drawn without
//! replacement and reshuffled at every pass, and the state of a [`StopRule`] (the authors'
//! loss-spread stop or the plateau rule).

use rand::seq::SliceRandom;

use crate::model::FitStopReason;
use crate::nn::stop::StopRule;

/// Minibatches drawn without replacement, reshuffled at every pass over the data.
pub(crate) struct Batches {
    pub(crate) order: Vec<usize>,
    pub(crate) cursor: usize,
    pub(crate) size: usize,
}

impl Batches {
    pub(crate) fn new(n: usize, size: usize) -> Self {
        Batches {
            order: (0..n).collect(),
            cursor: n,
            size: size.min(n),
        }
    }

    pub(crate) fn next<R: rand::Rng + ?Sized>(&mut self, rng: &mut R) -> &[usize] {
        if self.cursor + self.size > self.order.len() {
            self.order.shuffle(rng);
            self.cursor = 0;
        }
        self.cursor += self.size;
        &self.order[self.cursor - self.size..self.cursor]
    }
}

/// The state of a [`StopRule`] during one training call.
pub(crate) struct Stopper {
    pub(crate) rule: StopRule,
    /// Moving mean (spread rule) or best objective so far (plateau rule).
    pub(crate) level: Option<f64>,
    /// Running variance of the spread rule.
    pub(crate) var: f64,
    /// Halvings so far (plateau rule).
    pub(crate) halvings: u32,
    /// The optimiser's step multiplier.
    pub(crate) step_scale: f64,
}

impl Stopper {
    pub(crate) fn new(rule: &StopRule) -> Self {
        let var = match *rule {
            StopRule::LossSpread {
                stop_std,
                init_std_factor,
                ..
            } => (init_std_factor * stop_std).powi(2),
            _ => 0.0,
        };
        Stopper {
            rule: *rule,
            level: None,
            var,
            halvings: 0,
            step_scale: 1.0,
        }
    }

    /// Feeds one window's mean data loss `loss` and objective `m` (the loss plus weight
    /// decay); `Some` when training should stop.
    pub(crate) fn update(&mut self, loss: f64, m: f64) -> Option<FitStopReason> {
        match self.rule {
            StopRule::None => None,
            StopRule::LossSpread {
                ema_alpha,
                stop_std,
                ..
            } => {
                if let Some(old) = self.level {
                    self.var = (1.0 - ema_alpha) * self.var + ema_alpha * (m - old).powi(2);
                    self.level = Some((1.0 - ema_alpha) * old + ema_alpha * m);
                } else {
                    self.level = Some(m);
                }
                (self.var.sqrt() < stop_std).then_some(FitStopReason::LossFlat)
            }
            StopRule::Plateau {
                rel_tol,
                halvings,
                abs_tol,
            } => {
                if loss < abs_tol {
                    return Some(FitStopReason::Converged);
                }
                let best = self.level.unwrap_or(f64::INFINITY);
                if m < best * (1.0 - rel_tol) {
                    self.level = Some(m);
                    return None;
                }
                self.level = Some(best.min(m));
                if self.halvings >= halvings {
                    return Some(FitStopReason::Converged);
                }
                self.halvings += 1;
                self.step_scale *= 0.5;
                None
            }
        }
    }
}
