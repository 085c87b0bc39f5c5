//! The checks of what a chain is asked: a start stage, state and actions before a forward
//! pass ([`Chain::check_request`]), and a [`Rollout`] before its gradients are taken. A
//! rollout's parts are read-only outside the crate, so one always holds the moments of
//! its own actions; it may still come from another chain, so [`Chain::gradient`] and
//! [`Chain::total_gradient`] check that the one they are given fits theirs, and their
//! pull references the rollout, before any index or product.

use nalgebra::DVector;

use crate::gaussian::Gaussian;

use crate::ddp::chain::{Chain, Rollout};
use crate::error::{Error, Result, check_dim, check_finite};

impl Chain<'_> {
    /// Checks a start stage and its state.
    ///
    /// # Errors
    /// A stage beyond the last process, or a state of the wrong dimension.
    pub fn check_start(&self, n: usize, x: &Gaussian) -> Result<()> {
        if n >= self.len() {
            return Err(Error::invalid(
                "stage",
                format!(
                    "stage {n} is not below the number of processes {}",
                    self.len()
                ),
            ));
        }
        check_dim(&format!("state {n}"), self.state_dims()[n], x.dim())
    }

    /// Checks a start stage, state and action sequence.
    ///
    /// # Errors
    /// A stage beyond the last process, wrong dimensions, non-finite or out-of-bounds actions.
    pub fn check_request(&self, n: usize, x: &Gaussian, actions: &[DVector<f64>]) -> Result<()> {
        self.check_start(n, x)?;
        check_dim("number of actions", self.len() - n, actions.len())?;
        for (i, (a, p)) in actions.iter().zip(&self.processes()[n..]).enumerate() {
            let what = format!("action {}", n + i);
            check_dim(&what, p.bounds.dim(), a.len())?;
            check_finite(&what, a.iter())?;
            if !p.bounds.contains(a) {
                return Err(Error::invalid(what, "outside the action bounds"));
            }
        }
        Ok(())
    }

    /// Checks `rollout` against the chain (its start, its actions as
    /// [`Chain::check_request`] does, its states' dimensions, one reward record per step,
    /// and with `jacobians` one finite Jacobian of the right shape per step) and `pull`
    /// against the rollout (a finite weight `w ≥ 0`, one finite reference per predicted
    /// state, of its dimension); the number of steps.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`], [`Error::DimensionMismatch`] or [`Error::NonFinite`]
    /// naming what does not fit.
    pub(crate) fn check_rollout(
        &self,
        rollout: &Rollout,
        jacobians: bool,
        pull: Option<&crate::ddp::Pull<'_>>,
    ) -> Result<usize> {
        let start = rollout
            .states
            .first()
            .ok_or_else(|| Error::invalid("rollout", "no states (not even the start state)"))?;
        let n = rollout.start;
        self.check_request(n, start, &rollout.actions)?;
        let steps = rollout.actions.len();
        check_dim("rollout states", steps + 1, rollout.states.len())?;
        for (i, s) in rollout.states.iter().enumerate() {
            check_dim(
                &format!("rollout state {}", n + i),
                self.state_dims()[n + i],
                s.dim(),
            )?;
        }
        check_dim("rollout rewards", steps, rollout.rewards.len())?;
        check_dim("rollout stage rewards", steps, rollout.stage_rewards.len())?;
        let moments = rollout
            .rewards
            .iter()
            .chain(&rollout.stage_rewards)
            .flatten();
        check_finite(
            "rollout reward moments",
            moments
                .flat_map(|m| [m.at_mean, m.mean, m.variance])
                .collect::<Vec<_>>()
                .iter(),
        )?;
        if jacobians {
            check_dim("rollout Jacobians", steps, rollout.jacobians.len())?;
            for (i, j) in rollout.jacobians.iter().enumerate() {
                let k = n + i;
                let what = format!("rollout Jacobian of process {k}");
                check_dim(&what, self.state_dims()[k + 1], j.nrows())?;
                let inputs = self.state_dims()[k] + self.processes()[k].bounds.dim();
                check_dim(&what, inputs, j.ncols())?;
                check_finite(&what, j.iter())?;
            }
        }
        if let Some(pull) = pull {
            pull.check_start(n)?;
        }
        Ok(steps)
    }
}
