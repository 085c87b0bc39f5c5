//! Calibration of the models' error bars against the run's own one-step checks.
//!
//! The error network `ΔF` (Eq. 23) and the LWR residual variance say how large a model's
//! error is at an input, but neither is checked against data the model has not seen: `ΔF`'s
//! cross-fitted targets come from copies trained on fewer samples (so they overstate the
//! error of a model that copies its input exactly), LWR's local variance ignores that the
//! next query is drawn where the planner goes. The on-line loop has held-out data for free:
//! before a sample is learnt, the model predicted it ([`crate::rl::StepCheck`]).
//!
//! After each episode and for each process `n`, [`Calibration::noise_scale`] takes the
//! checks of the last [`Calibration::window`] episodes in which process `n`'s model
//! predicted and their scores `r = |y − E[y]| / σ`, one per output dimension, with `σ`
//! the model's own std-dev (the logged one divided by the scale that prediction used). With
//! the `m` pooled scores sorted, `r_(1) ≤ … ≤ r_(m)`, and `k = ⌈(m + 1) c⌉` for the target
//! coverage `c`, the scale of the next predictions is
//!
//! ```text
//! s = r_(k) / 2,   clamped to [MIN_NOISE_SCALE, MAX_NOISE_SCALE],
//! ```
//!
//! and the model's error std-dev becomes `s σ` (the model-error part of the covariance is
//! scaled by `s²`; the propagated input uncertainty of Eq. 5-8 is not). This is split
//! conformal prediction on the normalised score: were the scores exchangeable, a fresh one
//! would fall at or below `r_(k)` with probability at least `c` (and at most
//! `c + 1/(m + 1)`), so the calibrated ±2σ would cover between `c` and `c + 1/(m + 1)` of
//! the next observations. They are not quite exchangeable (the models improve and the
//! planner moves), which is why only a recent window counts. With fewer than
//! `c / (1 − c)` scores (19 for `c = 0.95`) `k > m` and the scale stays 1.
//!
//! Widening is guarded against rare events. When `r_(k) / 2 > 1` (the tail says the bars
//! are too narrow) the scale is the smaller of that and the bulk's estimate
//!
//! ```text
//! s_bulk = r_(j) / z_b,   j = ⌈(m + 1) b⌉,   z_b = Φ⁻¹((1 + b) / 2),   b = WIDENING_QUANTILE = 0.8,
//! ```
//!
//! (at least 1): the scale that would put the `b` quantile of the scores where a calibrated
//! Gaussian has it (`z_0.8 = 1.2816`). A model overconfident by a factor `f` everywhere
//! has both estimates near `f` and is widened by `f`; a model calibrated but for a few
//! outliers (under `1 − b` of the scores) keeps `s_bulk ≤ 1` and is left as it is. Without
//! the guard, on the default pouring run one episode in which the gripper pushed the
//! receiver (four of process 1's five dimensions off by 38 to 38 000 σ at once) held
//! process 1's scale at the clamp of 10 for the rest of the run, and the planner, trusting
//! its models less, poured worse. [`Calibration::max_scale`] caps the widening (1: only
//! tighten).
//!
//! The paper trusts `ΔF` as it is ([`crate::rl::LearnerConfig::paper`] turns calibration
//! off); `docs/model-learning.md` has the measurements behind the default.

use serde::{Deserialize, Serialize};

use crate::check::{Interval, UNIT_OPEN, at_least, in_range};
use crate::error::Result;
use crate::rl::log::EpisodeRecord;

/// The smallest scale calibration sets (a run of exact predictions cannot zero σ out).
pub const MIN_NOISE_SCALE: f64 = 0.1;
/// The largest scale calibration sets.
pub const MAX_NOISE_SCALE: f64 = 10.0;
/// The quantile `b` of the scores whose estimate guards a widening (module docs).
pub const WIDENING_QUANTILE: f64 = 0.8;
/// `Φ⁻¹((1 + b) / 2)` for `b =` [`WIDENING_QUANTILE`]: where a calibrated Gaussian's `b`
/// quantile of `|e| / σ` lies.
const WIDENING_Z: f64 = 1.281_551_565_544_600_5;

/// Settings of the on-line calibration of the models' error bars (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// How many of the latest checked episodes set the scale (20).
    pub window: usize,
    /// The share of the next observations the calibrated ±2σ should contain (0.95).
    pub coverage: f64,
    /// The largest scale set ([`MAX_NOISE_SCALE`]; 1: calibration only tightens the
    /// models' error bars).
    pub max_scale: f64,
}

impl Default for Calibration {
    fn default() -> Self {
        Calibration {
            window: 20,
            coverage: 0.95,
            max_scale: MAX_NOISE_SCALE,
        }
    }
}

impl Calibration {
    /// Checks the settings.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`](crate::Error::InvalidParameter) for a zero window or a coverage outside `(0, 1)`.
    pub fn validate(&self) -> Result<()> {
        at_least("calibration.window", self.window, 1)?;
        in_range("calibration.coverage", self.coverage, UNIT_OPEN)?;
        in_range(
            "calibration.max_scale",
            self.max_scale,
            Interval::closed(MIN_NOISE_SCALE, MAX_NOISE_SCALE),
        )
    }

    /// The scale of process `process`'s next predictions after `records` (1 while there
    /// are too few checks).
    pub fn noise_scale(&self, records: &[EpisodeRecord], process: usize) -> f64 {
        self.noise_scale_of(records, &[process])
    }

    /// The scale of the next predictions of a model that learns `processes` (a model
    /// shared by several processes): the scores of all their checks in the last
    /// [`Self::window`] episodes with any check, pooled (1 while there are too few).
    pub fn noise_scale_of(&self, records: &[EpisodeRecord], processes: &[usize]) -> f64 {
        let mut scores: Vec<f64> = records
            .iter()
            .rev()
            .map(|r| {
                processes
                    .iter()
                    .filter_map(|&n| r.step_check(n))
                    .collect::<Vec<_>>()
            })
            .filter(|checks| !checks.is_empty())
            .take(self.window)
            .flatten()
            .flat_map(|c| c.model_z)
            .filter(|z| !z.is_nan())
            .collect();
        let m = scores.len();
        let k = ((m + 1) as f64 * self.coverage).ceil() as usize;
        if k == 0 || k > m {
            return 1.0;
        }
        let tail = *scores.select_nth_unstable_by(k - 1, f64::total_cmp).1 / 2.0;
        if tail <= 1.0 {
            return tail.clamp(MIN_NOISE_SCALE, self.max_scale);
        }
        let j = ((m + 1) as f64 * WIDENING_QUANTILE).ceil() as usize;
        let bulk = *scores.select_nth_unstable_by(j - 1, f64::total_cmp).1 / WIDENING_Z;
        tail.min(bulk).max(1.0).min(self.max_scale)
    }
}
