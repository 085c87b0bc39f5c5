//! [`Feedback`]: the time-varying linear feedback law around a plan that iLQR's last
//! backward pass gives (Li & Todorov 2004), `u_i = clip(ū_i + K_i (μ_i − μ̄_i))`, with
//! `μ̄_i` the plan's predicted state means and `ū_i` its actions.
//!
//! In receding-horizon control the previous plan, shifted by the steps executed since, is
//! the next plan's warm start. Shifted open-loop, its actions are those planned for the
//! predicted states; when the state reached differs from the prediction (a learned
//! model's one-step error), an unstable system (an inverted pendulum) rolls them out to a
//! far worse value than the plan had. Rolled out through the feedback law instead, the
//! warm start corrects for the difference as the plan's own local controller would
//! (Tassa, Erez & Todorov 2012 warm-start their MPC the same way); with `K = 0` the two are
//! the same.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::ddp::chain::{Actions, Chain};
use crate::ddp::forward::stage_input;
use crate::error::{Result, check_dim};
use crate::gaussian::Gaussian;

/// The feedback law around a plan: per step the predicted state mean `μ̄_i` the plan
/// passes through and the gain `K_i` (`D_u × D_x`, zero rows for controls held at a
/// bound).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Feedback {
    /// `μ̄_i`, the plan's predicted state mean before its action `i`.
    pub states: Vec<DVector<f64>>,
    /// `K_i`.
    pub gains: Vec<DMatrix<f64>>,
}

impl Feedback {
    /// The actions of the plan `actions` (from `skip` on, the first `skip` executed
    /// already) rolled out through the law on `chain`'s models from `state` at `stage`,
    /// for `chain.len() − stage` steps: step `j` applies
    /// `clip(ū_{j+skip} + K_{j+skip} (μ_j − μ̄_{j+skip}))`, and past the plan's end its last
    /// action, without feedback.
    ///
    /// # Errors
    /// A law whose length differs from the plan's, a gain or state of the wrong
    /// dimension, or the models' errors.
    pub fn roll_out(
        &self,
        chain: &Chain<'_>,
        stage: usize,
        state: &Gaussian,
        actions: &[DVector<f64>],
        skip: usize,
    ) -> Result<Actions> {
        if actions.is_empty() {
            return Err(crate::error::Error::invalid(
                "feedback",
                "a plan with no actions",
            ));
        }
        check_dim("feedback gains", actions.len(), self.gains.len())?;
        check_dim("feedback states", actions.len(), self.states.len())?;
        chain.check_start(stage, state)?;
        let steps = chain.len() - stage;
        let mut out = Vec::with_capacity(steps);
        let mut x = state.clone();
        for j in 0..steps {
            let k = stage + j;
            let process = &chain.processes()[k];
            let mut u = match actions.get(j + skip) {
                Some(a) => self.applied(j + skip, a, x.mean())?,
                None => out
                    .last()
                    .cloned()
                    .unwrap_or_else(|| actions[actions.len() - 1].clone()),
            };
            check_dim("feedback action", process.bounds.dim(), u.len())?;
            process.bounds.clip_fitted(&mut u);
            if j + 1 < steps {
                let input = stage_input(x.mean(), x.cov(), &u);
                x = chain.step(k, &input, false, None)?.0;
            }
            out.push(u);
        }
        Ok(out)
    }

    /// `ū_i + K_i (μ − μ̄_i)`.
    fn applied(&self, i: usize, a: &DVector<f64>, mean: &DVector<f64>) -> Result<DVector<f64>> {
        let (gain, nominal) = (&self.gains[i], &self.states[i]);
        check_dim("feedback gain rows", a.len(), gain.nrows())?;
        check_dim("feedback state", gain.ncols(), mean.len())?;
        check_dim("feedback nominal state", mean.len(), nominal.len())?;
        Ok(a + gain * (mean - nominal))
    }
}
