//! [`Refined`]: one planner's plan refined by another (e.g. the paper's gradient ascent,
//! whose normalised steps make headway where a saturating reward is flat, then iLQR, whose
//! second-order steps settle the plan precisely): the second starts from the first's
//! actions, ahead of the request's own guesses, and the better plan of the two is returned.

use crate::ddp::chain::Chain;
use crate::ddp::criterion::Criterion;
use crate::ddp::plan::{Plan, PlanRequest, Planner};
use crate::error::Result;

/// `first`, then `second` from `first`'s plan (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Refined<A, B> {
    first: A,
    second: B,
}

impl<A: Planner, B: Planner> Refined<A, B> {
    /// `first`, refined by `second`.
    pub fn new(first: A, second: B) -> Self {
        Refined { first, second }
    }
}

impl<A: Planner, B: Planner> Planner for Refined<A, B> {
    fn name(&self) -> &'static str {
        "refined"
    }

    /// The second planner's criterion (the one the returned plan is compared on).
    fn criterion(&self) -> Criterion {
        self.second.criterion()
    }

    fn plan(&self, chain: &Chain<'_>, request: &PlanRequest) -> Result<Plan> {
        let first = self.first.plan(chain, request)?;
        if first.value.is_none() {
            return Ok(first); // models not ready: random actions
        }
        let mut again = request.clone();
        again.guesses.insert(0, first.actions.clone());
        let mut second = self.second.plan(chain, &again)?;
        let criterion = self.second.criterion();
        let value = |p: &Plan| -> Result<f64> {
            let r = chain.rollout(request.stage, &request.state, &p.actions, false)?;
            Ok(chain.value(criterion, &r))
        };
        let mut best = if value(&first)? > value(&second)? {
            first.clone()
        } else {
            second.clone()
        };
        // One report of both: the first's phases, then the second's.
        best.report.iterations = first.report.iterations + second.report.iterations;
        best.report.evaluations = first.report.evaluations + second.report.evaluations + 2;
        let mut phases = first.report.phases;
        phases.append(&mut second.report.phases);
        best.report.phases = phases;
        best.report.planner = format!("{}+{}", first.report.planner, second.report.planner);
        Ok(best)
    }
}
