//! `OnlineLearner::plan_stage`: the plan the loop would make, made outside it, without
//! changing the learner; its executable actions under optimism; its refusals.

use nalgebra::dvector;
use nnddp::ddp::{CemConfig, CemPlanner, Chain, Criterion, Plan, PlanRequest, Planner};
use nnddp::rl::{LearnerConfig, ModelKind, OnlineLearner, Optimism};
use nnddp::task::DecomposedTask;

use super::ToyTask;

/// CEM with every request's seed replaced by one, so that a plan depends on the learner
/// and the state only.
struct OneSeed(CemPlanner);

impl Planner for OneSeed {
    fn name(&self) -> &'static str {
        "cem"
    }
    fn criterion(&self) -> Criterion {
        self.0.criterion()
    }
    fn plan(&self, chain: &Chain<'_>, request: &PlanRequest) -> nnddp::Result<Plan> {
        let request = PlanRequest {
            seed: 1,
            ..request.clone()
        };
        self.0.plan(chain, &request)
    }
}

fn learner(optimism: bool) -> OnlineLearner {
    let task = ToyTask::scaled(1.0);
    let config = LearnerConfig {
        seed: 4,
        mean_propagation: true,
        optimism: optimism.then(Optimism::default),
        ..LearnerConfig::paper()
    };
    let kind = if optimism {
        ModelKind::lwr()
    } else {
        ModelKind::nn()
    };
    OnlineLearner::new(&task, &kind, config).unwrap()
}

#[test]
fn a_stage_plan_is_the_plan_the_loop_makes_and_changes_nothing() {
    let planner = OneSeed(CemPlanner::new(CemConfig::default()).unwrap());
    for optimism in [false, true] {
        let (mut a, mut b) = (learner(optimism), learner(optimism));
        let mut task = ToyTask::scaled(1.0);
        for _ in 0..4 {
            a.run_episode(&mut task, &planner).unwrap();
            b.run_episode(&mut task, &planner).unwrap();
        }
        let before = b.history().to_vec();
        let record = a.run_episode(&mut task, &planner).unwrap();
        let x0 = nalgebra::DVector::from_vec(record.states[0].clone());
        let plan = b.plan_stage(&task, &planner, 0, &x0, 9, None).unwrap();
        assert_eq!(plan.stage(), 0);
        assert_eq!(plan.first().as_slice(), record.actions[0].as_slice());
        assert!(plan.report().is_some());
        // Executable actions only, one per stage from 0, within their bounds.
        assert_eq!(plan.actions().len(), task.action_bounds().len());
        for (act, bounds) in plan.actions().iter().zip(task.action_bounds()) {
            assert_eq!(act.len(), bounds.dim());
            assert!(bounds.contains(act), "{act}");
        }
        assert_eq!(b.history(), &before[..]);
        // The same seed, the same plan.
        let again = b.plan_stage(&task, &planner, 0, &x0, 9, None).unwrap();
        assert_eq!(again.actions(), plan.actions());
    }
}

#[test]
fn bad_stage_plan_requests_get_typed_errors() {
    let planner = CemPlanner::new(CemConfig::default()).unwrap();
    let l = learner(false);
    let task = ToyTask::scaled(1.0);
    let x = dvector![0.1];
    let first = l.plan_stage(&task, &planner, 0, &x, 1, None).unwrap();
    assert!(first.report().is_none(), "a random episode's action");
    for (n, x) in [
        (2, dvector![0.1]),
        (0, dvector![0.1, 0.2]),
        (0, dvector![f64::NAN]),
    ] {
        let e = l.plan_stage(&task, &planner, n, &x, 1, None).unwrap_err();
        assert!(
            matches!(
                e,
                nnddp::Error::InvalidParameter { .. }
                    | nnddp::Error::DimensionMismatch { .. }
                    | nnddp::Error::NonFinite { .. }
            ),
            "{e}"
        );
    }
    let later = l.plan_stage(&task, &planner, 1, &x, 1, None).unwrap();
    let e = l
        .plan_stage(&task, &planner, 1, &x, 1, Some(&later))
        .unwrap_err();
    assert!(e.to_string().contains("previous plan"), "{e}");
}
