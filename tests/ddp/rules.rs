//! The planner rules (the `nnddp::ddp::Planner` trait's docs), checked for every planner of the
//! crate and for one written here, outside the crate, with the public API only.

use nalgebra::{DVector, dvector};
use nnddp::analytic::{FnModel, LinearModel};
use nnddp::ddp::{
    Actions, CemConfig, CemPlanner, Chain, Criterion, DdpConfig, DdpPlanner, IlqrConfig,
    IlqrPlanner, PhaseKind, PhaseReport, Plan, PlanReport, PlanRequest, Planner, Process, Refined,
    StopReason,
};
use nnddp::lwr::{Lwr, LwrConfig};
use nnddp::task::{ActionBounds, ClosureReward, QuadraticReward, Reward};
use nnddp::{Error, Gaussian, ProcessModel};
use rand::rngs::Xoshiro256PlusPlus;

use super::chain::{bounds, chain, nn_models, rewards};

/// Random search, as a user would write it: the best of `samples` uniform action sequences
/// (and the caller's guesses) under the sum of expected rewards.
struct RandomSearch {
    samples: usize,
}

impl Planner for RandomSearch {
    fn name(&self) -> &'static str {
        "random-search"
    }

    fn criterion(&self) -> Criterion {
        Criterion::Sum
    }

    fn initial_guesses(&self) -> usize {
        self.samples
    }

    // Only the search: `Planner::plan` as provided checks the request, tops the guesses
    // up with random ones, answers random actions while the models cannot predict and
    // checks the plan (the rules).
    fn search(
        &self,
        chain: &Chain<'_>,
        request: &PlanRequest,
        candidates: Vec<Actions>,
        _rng: &mut Xoshiro256PlusPlus,
    ) -> nnddp::Result<Plan> {
        let mut report = PlanReport::new(self.name(), StopReason::IterationLimit);
        let mut best = (f64::NEG_INFINITY, candidates[0].clone());
        for a in &candidates {
            let rollout = chain.rollout(request.stage, &request.state, a, false)?;
            let v = chain.value(self.criterion(), &rollout);
            report.evaluations += 1;
            report.initial_values.push(v);
            if v > best.0 {
                best = (v, a.clone());
            }
        }
        report.iterations = 1;
        report.phases.push(PhaseReport {
            kind: PhaseKind::True,
            values: vec![best.0],
            converged: false,
        });
        Ok(Plan {
            stage: request.stage,
            actions: best.1,
            value: Some(best.0),
            report,
            feedback: None,
        })
    }
}

fn planners() -> Vec<Box<dyn Planner>> {
    let ilqr = || IlqrPlanner::new(IlqrConfig::default()).unwrap();
    vec![
        Box::new(RandomSearch { samples: 40 }),
        Box::new(DdpPlanner::new(DdpConfig::default()).unwrap()),
        Box::new(CemPlanner::new(CemConfig::default()).unwrap()),
        Box::new(ilqr()),
        Box::new(Refined::new(
            CemPlanner::new(CemConfig::default()).unwrap(),
            ilqr(),
        )),
    ]
}

/// Rules 1, 3 and 4 on a nonlinear chain of networks, from every stage.
#[test]
fn plans_are_in_bounds_reproducible_and_no_worse_than_their_guesses() {
    let models = nn_models(21);
    let b = bounds();
    let (q, c) = rewards();
    let chain = chain(&models, &b, &q, &c);
    for planner in planners() {
        let name = planner.name();
        for stage in 0..3 {
            let dim = chain.state_dim(stage).unwrap();
            let x = Gaussian::diagonal(
                DVector::from_element(dim, 0.3),
                &DVector::from_element(dim, 0.01),
            )
            .unwrap();
            let guess: Vec<DVector<f64>> = chain.processes()[stage..]
                .iter()
                .map(|p| DVector::from_element(p.bounds.dim(), 5.0))
                .collect();
            let request = PlanRequest::new(stage, x)
                .with_seed(3)
                .with_guesses(vec![guess]);
            let plan = planner.plan(&chain, &request).unwrap();
            assert_eq!(plan.stage, stage, "{name}");
            assert_eq!(plan.actions.len(), 3 - stage, "{name}");
            for (a, p) in plan.actions.iter().zip(&chain.processes()[stage..]) {
                assert!(p.bounds.contains(a), "{name}: {a:?} outside the bounds");
            }
            assert_eq!(
                plan,
                planner.plan(&chain, &request).unwrap(),
                "{name}: same seed"
            );
            let best_initial = plan
                .report
                .initial_values
                .iter()
                .copied()
                .fold(f64::NEG_INFINITY, f64::max);
            assert!(
                !plan.report.initial_values.is_empty(),
                "{name}: guesses evaluated"
            );
            assert!(
                plan.value.unwrap() >= best_initial,
                "{name}: worse than a guess"
            );
        }
    }
}

/// A downstream model without samples and a single process: models not ready.
fn unready_chain<'a>(
    m0: &'a LinearModel,
    unready: &'a Lwr,
    b: &'a [ActionBounds; 2],
    r: &'a QuadraticReward,
) -> Chain<'a> {
    Chain::new(
        &[1, 1, 1],
        vec![
            Process {
                model: m0,
                bounds: &b[0],
            },
            Process {
                model: unready,
                bounds: &b[1],
            },
        ],
        vec![None, None, Some(r as &dyn Reward)],
    )
    .unwrap()
}

/// Rule 2: random actions inside the bounds, no value, varying with the seed only.
#[test]
fn unready_models_give_seeded_random_plans() {
    let m0 = LinearModel::new(nalgebra::dmatrix![1.0, 1.0], dvector![0.0]).unwrap();
    let unready = Lwr::new(2, 1, LwrConfig::default()).unwrap();
    let b = [
        ActionBounds::from_pairs(&[(-1.0, 1.0)]).unwrap(),
        ActionBounds::from_pairs(&[(0.0, 0.5)]).unwrap(),
    ];
    let r = QuadraticReward::target(dvector![1.0], &dvector![1.0]).unwrap();
    let chain = unready_chain(&m0, &unready, &b, &r);
    for planner in planners() {
        let name = planner.name();
        let firsts: Vec<f64> = (0..5)
            .map(|seed| {
                let request =
                    PlanRequest::new(0, Gaussian::point(dvector![0.0]).unwrap()).with_seed(seed);
                let plan = planner.plan(&chain, &request).unwrap();
                assert_eq!(plan.report.stop, StopReason::ModelsNotReady, "{name}");
                assert!(plan.value.is_none(), "{name}");
                assert!(
                    b[0].contains(&plan.actions[0]) && b[1].contains(&plan.actions[1]),
                    "{name}"
                );
                assert_eq!(plan, planner.plan(&chain, &request).unwrap(), "{name}");
                plan.first()[0]
            })
            .collect();
        assert!(
            firsts.windows(2).any(|w| w[0] != w[1]),
            "{name}: the seed matters"
        );
    }
}

/// Rule 1: a bad request is a typed error from every planner.
#[test]
fn bad_requests_are_typed_errors() {
    let models = nn_models(4);
    let b = bounds();
    let (q, c) = rewards();
    let chain = chain(&models, &b, &q, &c);
    let x0 = || Gaussian::point(dvector![0.1, -0.2]).unwrap();
    let good_guess = || -> Vec<DVector<f64>> {
        chain
            .processes()
            .iter()
            .map(|p| DVector::zeros(p.bounds.dim()))
            .collect()
    };
    let mut nan_guess = good_guess();
    nan_guess[2][1] = f64::NAN;
    let mut short_guess = good_guess();
    short_guess.pop();
    for planner in planners() {
        let name = planner.name();
        let plan = |r: PlanRequest| planner.plan(&chain, &r);
        assert!(
            matches!(
                plan(PlanRequest::new(3, x0())),
                Err(Error::InvalidParameter { .. })
            ),
            "{name}: a stage with nothing to plan"
        );
        assert!(
            matches!(
                plan(PlanRequest::new(0, Gaussian::point(dvector![0.1]).unwrap())),
                Err(Error::DimensionMismatch { .. })
            ),
            "{name}: a state of the wrong size"
        );
        assert!(
            matches!(
                plan(PlanRequest::new(0, x0()).with_guesses(vec![nan_guess.clone()])),
                Err(Error::NonFinite { .. })
            ),
            "{name}: a NaN in a guess"
        );
        assert!(
            matches!(
                plan(PlanRequest::new(0, x0()).with_guesses(vec![short_guess.clone()])),
                Err(Error::DimensionMismatch { .. })
            ),
            "{name}: a guess one stage short"
        );
        assert!(
            matches!(
                plan(PlanRequest::new(0, x0()).with_references(vec![vec![dvector![0.0]]])),
                Err(Error::DimensionMismatch { .. })
            ),
            "{name}: a reference of the wrong length"
        );
    }
}

/// Rule 5: a chain whose value overflows for every candidate is an error, not a plan.
#[test]
fn a_chain_that_overflows_everywhere_is_an_error() {
    let blow_up = FnModel::new(
        2,
        1,
        |x: &DVector<f64>| dvector![1e200 * (2.0 + x[0] + x[1])],
        |_: &DVector<f64>| nalgebra::dmatrix![1e200, 1e200],
    )
    .unwrap();
    let b = [ActionBounds::from_pairs(&[(-1.0, 1.0)]).unwrap()];
    let r = ClosureReward::new(1, |x| -x[0] * x[0], |x| dvector![-2.0 * x[0]]).unwrap();
    let chain = Chain::new(
        &[1, 1],
        vec![Process {
            model: &blow_up as &dyn ProcessModel,
            bounds: &b[0],
        }],
        vec![None, Some(&r as &dyn Reward)],
    )
    .unwrap();
    for planner in planners() {
        let result = planner.plan(
            &chain,
            &PlanRequest::new(0, Gaussian::point(dvector![0.5]).unwrap()),
        );
        assert!(
            matches!(result, Err(Error::NonFinite { .. })),
            "{}: {result:?}",
            planner.name()
        );
    }
}

/// A search that breaks rule 4's bounds, or answers the wrong number of actions: the
/// provided `Planner::plan` turns its plan into a typed error, so no planner's search can
/// hand an out-of-bounds plan to the learner.
struct Reckless {
    push: f64,
    drop_last: bool,
}

impl Planner for Reckless {
    fn name(&self) -> &'static str {
        "reckless"
    }

    fn criterion(&self) -> Criterion {
        Criterion::Sum
    }

    fn search(
        &self,
        _chain: &Chain<'_>,
        request: &PlanRequest,
        mut guesses: Vec<Actions>,
        _rng: &mut Xoshiro256PlusPlus,
    ) -> nnddp::Result<Plan> {
        let mut actions = guesses.swap_remove(0);
        actions[0][0] += self.push;
        if self.drop_last {
            actions.pop();
        }
        Ok(Plan {
            stage: request.stage,
            actions,
            value: Some(0.0),
            report: PlanReport::new(self.name(), StopReason::IterationLimit),
            feedback: None,
        })
    }
}

#[test]
fn a_search_that_leaves_the_bounds_is_an_error() {
    let models = nn_models(5);
    let b = bounds();
    let (q, c) = rewards();
    let chain = chain(&models, &b, &q, &c);
    let x = Gaussian::point(DVector::from_element(chain.state_dim(0).unwrap(), 0.1)).unwrap();
    let request = PlanRequest::new(0, x).with_seed(3);
    let plan = |push, drop_last| Reckless { push, drop_last }.plan(&chain, &request);
    assert!(plan(0.0, false).is_ok());
    match plan(5.0, false) {
        Err(Error::InvalidParameter { name, reason }) => {
            assert_eq!(name, "plan");
            assert!(
                reason.contains("stage 0") && reason.contains("bounds"),
                "{reason}"
            );
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        plan(0.0, true),
        Err(Error::DimensionMismatch { .. })
    ));
    assert!(matches!(
        plan(f64::NAN, false),
        Err(Error::NonFinite { .. })
    ));
}
