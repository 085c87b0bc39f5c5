//! The planners: a linear-quadratic chain with a closed-form optimum, a multimodal chain
//! over 50 seeds, bounds, zero-dimensional stages, determinism, random plans while models
//! cannot predict, typed errors.

use nalgebra::{DMatrix, DVector, dmatrix, dvector};
use nnddp::analytic::{FnModel, LinearModel};
use nnddp::ddp::{
    CemConfig, CemPlanner, Chain, Criterion, DdpConfig, DdpPlanner, GradientMode, MultiCriteria,
    PlanRequest, Planner, Process, StepRule, StopReason,
};
use nnddp::lwr::{Lwr, LwrConfig};
use nnddp::task::{ActionBounds, ClosureReward, QuadraticReward, Reward};
use nnddp::{Error, Gaussian, ProcessModel};

use super::chain::{bounds, chain, nn_models, rewards};

/// x1 = A0 [x0; a0] + b0 (2-D state, 2-D action); x2 = A1 [x1; a1] + b1 (1-D, 1-D action).
struct Lq {
    models: [LinearModel; 2],
    bounds: [ActionBounds; 2],
    rewards: [QuadraticReward; 2],
    x0: DVector<f64>,
}

fn lq(noise: f64) -> Lq {
    let a0 = dmatrix![0.9, 0.1, 1.0, 0.2; -0.2, 0.8, 0.3, -0.7];
    let a1 = dmatrix![0.5, -0.4, 1.3];
    let q0 = DMatrix::identity(2, 2) * noise;
    let q1 = DMatrix::identity(1, 1) * noise;
    Lq {
        models: [
            LinearModel::with_noise(a0, dvector![0.1, -0.05], q0).unwrap(),
            LinearModel::with_noise(a1, dvector![0.02], q1).unwrap(),
        ],
        bounds: [
            ActionBounds::from_pairs(&[(-2.0, 2.0), (-2.0, 2.0)]).unwrap(),
            ActionBounds::from_pairs(&[(-3.0, 3.0)]).unwrap(),
        ],
        rewards: [
            QuadraticReward::quadratic(dvector![0.4, -0.3], dmatrix![1.0, 0.2; 0.2, 0.6]).unwrap(),
            QuadraticReward::target(dvector![0.7], &dvector![2.0]).unwrap(),
        ],
        x0: dvector![0.3, -0.2],
    }
}

impl Lq {
    fn chain(&self) -> Chain<'_> {
        let procs = (0..2)
            .map(|k| Process {
                model: &self.models[k] as &dyn ProcessModel,
                bounds: &self.bounds[k],
            })
            .collect();
        let r: Vec<Option<&dyn Reward>> =
            vec![None, Some(&self.rewards[0]), Some(&self.rewards[1])];
        Chain::new(&[2, 2, 1], procs, r).unwrap()
    }

    /// The optimum of Σ R(μ_k) over a = [a0; a1] from the normal equations: μ_k = c_k + M_k a.
    fn optimum(&self) -> DVector<f64> {
        let a0 = dmatrix![0.9, 0.1, 1.0, 0.2; -0.2, 0.8, 0.3, -0.7];
        let a1 = dmatrix![0.5, -0.4, 1.3];
        let (a0x, a0a) = (a0.columns(0, 2).into_owned(), a0.columns(2, 2).into_owned());
        let (a1x, a1a) = (a1.columns(0, 2).into_owned(), a1.columns(2, 1).into_owned());
        let c1 = &a0x * &self.x0 + dvector![0.1, -0.05];
        let mut m1 = DMatrix::zeros(2, 3);
        m1.columns_mut(0, 2).copy_from(&a0a);
        let c2 = &a1x * &c1 + dvector![0.02];
        let mut m2 = DMatrix::zeros(1, 3);
        m2.columns_mut(0, 2).copy_from(&(&a1x * &a0a));
        m2.columns_mut(2, 1).copy_from(&a1a);
        let w1 = dmatrix![1.0, 0.2; 0.2, 0.6];
        let w2 = dmatrix![2.0];
        let h = m1.transpose() * &w1 * &m1 + m2.transpose() * &w2 * &m2;
        let rhs = m1.transpose() * &w1 * (dvector![0.4, -0.3] - c1)
            + m2.transpose() * &w2 * (dvector![0.7] - c2);
        h.lu().solve(&rhs).unwrap()
    }
}

fn flatten(a: &[DVector<f64>]) -> DVector<f64> {
    DVector::from_iterator(
        a.iter().map(|v| v.len()).sum(),
        a.iter().flat_map(|v| v.iter().copied()),
    )
}

fn line_search_config() -> DdpConfig {
    DdpConfig {
        step: StepRule::LINE_SEARCH,
        tolerance: 0.0,
        max_iterations: 500,
        ..DdpConfig::default()
    }
}

#[test]
fn linear_quadratic_chain_reaches_the_closed_form_optimum() {
    let task = lq(0.0);
    let chain = task.chain();
    let best = task.optimum();
    let best_actions = vec![best.rows(0, 2).into_owned(), best.rows(2, 1).into_owned()];
    let x0 = Gaussian::point(task.x0.clone()).unwrap();
    let best_value = chain.value(
        Criterion::Sum,
        &chain.rollout(0, &x0, &best_actions, false).unwrap(),
    );
    for config in [
        line_search_config(),
        DdpConfig {
            multi_criteria: None,
            phases: 1,
            ..line_search_config()
        },
    ] {
        let planner = DdpPlanner::new(config).unwrap();
        for seed in 0..5 {
            let plan = planner
                .plan(&chain, &PlanRequest::new(0, x0.clone()).with_seed(seed))
                .unwrap();
            let err = (flatten(&plan.actions) - &best).amax();
            let gap = best_value - plan.value.unwrap();
            assert!(err < 1e-3, "seed {seed}: actions {err:e} from the optimum");
            assert!(
                gap.abs() < 1e-6,
                "seed {seed}: criterion {gap:e} below the optimum"
            );
        }
    }
    // The paper's fixed normalised steps (0.03 of the range, halved after failures, stop at
    // a gain below 1e-4) get close.
    let plan = DdpPlanner::new(DdpConfig::default())
        .unwrap()
        .plan(&chain, &PlanRequest::new(0, x0).with_seed(3))
        .unwrap();
    let gap = best_value - plan.value.unwrap();
    assert!(
        (0.0..1e-2).contains(&gap),
        "normalised steps: {gap:e} below the optimum"
    );
}

#[test]
fn expected_criteria_on_a_noisy_linear_chain() {
    // Output noise makes the states uncertain; with linear models the covariances do not
    // depend on the actions, so ESum and Lcb share the Sum optimum, and the total
    // (differenced) gradient mode agrees with the backward pass.
    let task = lq(0.05);
    let chain = task.chain();
    let best = task.optimum();
    let x0 = Gaussian::isotropic(task.x0.clone(), 0.01).unwrap();
    for criterion in [Criterion::ESum, Criterion::Lcb { kappa: 1.0 }] {
        for gradient in [GradientMode::MeanPath, GradientMode::Total] {
            let config = DdpConfig {
                criterion,
                gradient,
                ..line_search_config()
            };
            let plan = DdpPlanner::new(config)
                .unwrap()
                .plan(&chain, &PlanRequest::new(0, x0.clone()).with_seed(1))
                .unwrap();
            let err = (flatten(&plan.actions) - &best).amax();
            let tol = if matches!(criterion, Criterion::ESum) {
                1e-3
            } else {
                0.1
            };
            assert!(err < tol, "{criterion:?}/{gradient:?}: {err:e}");
        }
    }
    // ESum = Sum + ½ Σ_k tr(H_k Σ_k) exactly for quadratic rewards.
    let a = vec![dvector![0.1, -0.2], dvector![0.3]];
    let roll = chain.rollout(0, &x0, &a, false).unwrap();
    let correction: f64 = (0..2)
        .map(|k| {
            let h = task.rewards[k]
                .hessian(roll.states()[k + 1].mean())
                .unwrap();
            0.5 * (h * roll.states()[k + 1].cov()).trace()
        })
        .sum();
    let diff = chain.value(Criterion::ESum, &roll) - chain.value(Criterion::Sum, &roll);
    assert!((diff - correction).abs() < 1e-12 && correction < 0.0);
}

/// x1 = a + 0.3 sin(3a), a ∈ [−2, 2]; R(x1) = cos(4 x1) + 0.4 x1: four local maxima.
fn multimodal() -> (FnModel, ActionBounds, ClosureReward) {
    let model = FnModel::new(
        2,
        1,
        |x| dvector![x[0] * 0.0 + x[1] + 0.3 * (3.0 * x[1]).sin()],
        |x| dmatrix![0.0, 1.0 + 0.9 * (3.0 * x[1]).cos()],
    )
    .unwrap();
    let reward = ClosureReward::new(
        1,
        |x| (4.0 * x[0]).cos() + 0.4 * x[0],
        |x| dvector![-4.0 * (4.0 * x[0]).sin() + 0.4],
    )
    .unwrap();
    (
        model,
        ActionBounds::from_pairs(&[(-2.0, 2.0)]).unwrap(),
        reward,
    )
}

fn success_rate(planner: &dyn Planner, chain: &Chain<'_>, global: f64) -> f64 {
    let x0 = Gaussian::point(dvector![0.0]).unwrap();
    let found = (0..50)
        .filter(|&seed| {
            let plan = planner
                .plan(chain, &PlanRequest::new(0, x0.clone()).with_seed(seed))
                .unwrap();
            plan.value.unwrap() > global - 1e-3
        })
        .count();
    found as f64 / 50.0
}

#[test]
fn multi_criteria_planner_finds_the_global_optimum_more_often() {
    let (model, bounds, reward) = multimodal();
    let chain = Chain::new(
        &[1, 1],
        vec![Process {
            model: &model,
            bounds: &bounds,
        }],
        vec![None, Some(&reward)],
    )
    .unwrap();
    let x0 = Gaussian::point(dvector![0.0]).unwrap();
    let global = (0..=40_000)
        .map(|i| {
            let a = vec![dvector![-2.0 + 4.0 * i as f64 / 40_000.0]];
            chain.value(Criterion::Sum, &chain.rollout(0, &x0, &a, false).unwrap())
        })
        .fold(f64::NEG_INFINITY, f64::max);
    let rate = |config: DdpConfig| success_rate(&DdpPlanner::new(config).unwrap(), &chain, global);
    let plain = rate(DdpConfig::plain());
    let full = rate(DdpConfig::default());
    // The pull toward the reference states is in reward units; this reward's barriers are
    // about 2, so the paper's pull of 0.1 · distance² cannot cross them and only a stronger
    // one adds to the multiple starts and jumps.
    let pulled = rate(DdpConfig {
        multi_criteria: Some(MultiCriteria {
            pull_weight: 3.0,
            ..MultiCriteria::default()
        }),
        ..DdpConfig::default()
    });
    let cem = success_rate(
        &CemPlanner::new(CemConfig::default()).unwrap(),
        &chain,
        global,
    );
    println!(
        "global optimum found: plain {plain:.2}, multi-criteria {full:.2}, pull 3 {pulled:.2}, CEM {cem:.2}"
    );
    assert!(plain <= 0.5, "plain gradient ascent: {plain}");
    assert!(full >= 0.85, "multi-criteria planner: {full}");
    assert!(
        pulled >= 0.95 && pulled > full,
        "with a strong pull: {pulled}"
    );
}

#[test]
fn plans_stay_in_bounds_and_are_reproducible() {
    let models = nn_models(21);
    let b = bounds();
    let (q, c) = rewards();
    let chain = chain(&models, &b, &q, &c);
    let planners: Vec<Box<dyn Planner>> = vec![
        Box::new(DdpPlanner::new(DdpConfig::default()).unwrap()),
        Box::new(
            DdpPlanner::new(DdpConfig {
                criterion: Criterion::Ucb { kappa: 1.0 },
                ..line_search_config()
            })
            .unwrap(),
        ),
        Box::new(CemPlanner::new(CemConfig::default()).unwrap()),
    ];
    let x0 = Gaussian::diagonal(dvector![0.5, -0.5], &dvector![0.01, 0.01]).unwrap();
    for planner in &planners {
        for stage in 0..3 {
            let x = Gaussian::point(DVector::from_element(chain.state_dim(stage).unwrap(), 0.3))
                .unwrap();
            let x = if stage == 0 { x0.clone() } else { x };
            for seed in 0..4 {
                let request = PlanRequest::new(stage, x.clone()).with_seed(seed);
                let plan = planner.plan(&chain, &request).unwrap();
                assert_eq!(plan.actions.len(), 3 - stage);
                for (a, p) in plan.actions.iter().zip(&chain.processes()[stage..]) {
                    assert!(p.bounds.contains(a), "{}: {a:?} outside", planner.name());
                }
                assert!(
                    plan.report.iterations > 0 || plan.report.stop == StopReason::NothingToOptimise
                );
                let again = planner.plan(&chain, &request).unwrap();
                assert_eq!(plan, again, "{}: same seed, same plan", planner.name());
                let best_initial = plan
                    .report
                    .initial_values
                    .iter()
                    .cloned()
                    .fold(f64::NEG_INFINITY, f64::max);
                assert!(plan.value.unwrap() >= best_initial);
            }
        }
    }
}

#[test]
fn stages_without_actions_and_unready_models() {
    // x1 = x0 + a0, x2 = 2 x1 (no action): planning from stage 1 has nothing to optimise.
    let m0 = LinearModel::new(dmatrix![1.0, 1.0], dvector![0.0]).unwrap();
    let m1 = LinearModel::new(dmatrix![2.0], dvector![0.0]).unwrap();
    let (b0, b1) = (
        ActionBounds::from_pairs(&[(-1.0, 1.0)]).unwrap(),
        ActionBounds::none(),
    );
    let r2 = QuadraticReward::target(dvector![1.0], &dvector![1.0]).unwrap();
    let chain = Chain::new(
        &[1, 1, 1],
        vec![
            Process {
                model: &m0,
                bounds: &b0,
            },
            Process {
                model: &m1,
                bounds: &b1,
            },
        ],
        vec![None, None, Some(&r2 as &dyn Reward)],
    )
    .unwrap();
    let planner = DdpPlanner::new(line_search_config()).unwrap();
    let plan = planner
        .plan(
            &chain,
            &PlanRequest::new(0, Gaussian::point(dvector![0.0]).unwrap()).with_seed(1),
        )
        .unwrap();
    assert!((plan.first()[0] - 0.5).abs() < 1e-4, "{:?}", plan.actions);
    assert_eq!(plan.actions[1].len(), 0);
    let plan = planner
        .plan(
            &chain,
            &PlanRequest::new(1, Gaussian::point(dvector![0.2]).unwrap()).with_seed(1),
        )
        .unwrap();
    assert_eq!(plan.report.stop, StopReason::NothingToOptimise);
    assert!((plan.value.unwrap() + 0.36).abs() < 1e-12);

    // A downstream model without samples: random actions inside the bounds.
    let unready = Lwr::new(1, 1, LwrConfig::default()).unwrap();
    let chain = Chain::new(
        &[1, 1, 1],
        vec![
            Process {
                model: &m0,
                bounds: &b0,
            },
            Process {
                model: &unready,
                bounds: &b1,
            },
        ],
        vec![None, None, Some(&r2 as &dyn Reward)],
    )
    .unwrap();
    for planner in [
        &planner as &dyn Planner,
        &CemPlanner::new(CemConfig::default()).unwrap(),
    ] {
        let seeds: Vec<f64> = (0..5)
            .map(|seed| {
                let plan = planner
                    .plan(
                        &chain,
                        &PlanRequest::new(0, Gaussian::point(dvector![0.0]).unwrap())
                            .with_seed(seed),
                    )
                    .unwrap();
                assert_eq!(plan.report.stop, StopReason::ModelsNotReady);
                assert!(plan.value.is_none() && b0.contains(plan.first()));
                plan.first()[0]
            })
            .collect();
        assert!(
            seeds.windows(2).any(|w| w[0] != w[1]),
            "random actions vary with the seed"
        );
    }
}

#[test]
fn bad_configs_and_requests_give_typed_errors() {
    let bad = [
        DdpConfig {
            phases: 0,
            ..DdpConfig::default()
        },
        DdpConfig {
            initial_guesses: 0,
            ..DdpConfig::default()
        },
        DdpConfig {
            tolerance: f64::NAN,
            ..DdpConfig::default()
        },
        DdpConfig {
            step: StepRule::Normalized { size: 0.0 },
            ..DdpConfig::default()
        },
        DdpConfig {
            step: StepRule::LineSearch {
                initial: 0.2,
                shrink: 1.5,
                max_backtracks: 3,
            },
            ..DdpConfig::default()
        },
        DdpConfig {
            criterion: Criterion::Lcb {
                kappa: f64::INFINITY,
            },
            ..DdpConfig::default()
        },
    ];
    for config in bad {
        assert!(
            matches!(DdpPlanner::new(config), Err(Error::InvalidParameter { .. })),
            "{config:?}"
        );
    }
    for config in [
        CemConfig {
            elites: 50,
            ..CemConfig::default()
        },
        CemConfig {
            smoothing: 1.0,
            ..CemConfig::default()
        },
        CemConfig {
            population: 0,
            ..CemConfig::default()
        },
    ] {
        assert!(matches!(
            CemPlanner::new(config),
            Err(Error::InvalidParameter { .. })
        ));
    }
    let task = lq(0.0);
    let chain = task.chain();
    let planner = DdpPlanner::new(DdpConfig::default()).unwrap();
    let x0 = Gaussian::point(task.x0.clone()).unwrap();
    let wrong_guess = PlanRequest::new(0, x0.clone())
        .with_seed(1)
        .with_guesses(vec![vec![dvector![0.0], dvector![0.0]]]);
    assert!(matches!(
        planner.plan(&chain, &wrong_guess),
        Err(Error::DimensionMismatch { .. })
    ));
    let wrong_ref = PlanRequest::new(0, x0.clone())
        .with_seed(1)
        .with_references(vec![vec![dvector![0.0]]]);
    assert!(matches!(
        planner.plan(&chain, &wrong_ref),
        Err(Error::DimensionMismatch { .. })
    ));
    let wrong_state = PlanRequest::new(0, Gaussian::point(dvector![0.0]).unwrap()).with_seed(1);
    assert!(matches!(
        planner.plan(&chain, &wrong_state),
        Err(Error::DimensionMismatch { .. })
    ));
    assert!(matches!(
        planner.plan(&chain, &PlanRequest::new(2, x0).with_seed(1)),
        Err(Error::InvalidParameter { .. })
    ));
}

#[test]
fn guesses_are_used_and_cem_gets_close_on_the_linear_chain() {
    let task = lq(0.0);
    let chain = task.chain();
    let best = task.optimum();
    let x0 = Gaussian::point(task.x0.clone()).unwrap();
    let guess = vec![best.rows(0, 2).into_owned(), best.rows(2, 1).into_owned()];
    let request = PlanRequest::new(0, x0.clone())
        .with_seed(4)
        .with_guesses(vec![guess]);
    let plan = DdpPlanner::new(DdpConfig::default())
        .unwrap()
        .plan(&chain, &request)
        .unwrap();
    assert!(
        (plan.report.initial_values[0] - plan.value.unwrap()).abs() < 1e-9,
        "the optimum given as a guess stays best"
    );
    let cem = CemPlanner::new(CemConfig {
        max_iterations: 30,
        ..CemConfig::default()
    })
    .unwrap();
    let plan = cem
        .plan(&chain, &PlanRequest::new(0, x0).with_seed(4))
        .unwrap();
    assert!(
        (flatten(&plan.actions) - &best).amax() < 0.05,
        "{:?}",
        plan.actions
    );
}

/// The default planner's steps do not depend on the scale of the action bounds:
/// `x1 = x0 + 0.5 a`, `R = −(x1 − 0.3)²`, `x0 = 0.1`, optimum `a = 0.4`, bounds `±w`.
#[test]
fn the_default_planner_finds_the_optimum_at_every_bound_width() {
    let model = nnddp::analytic::LinearModel::new(
        DMatrix::from_row_slice(1, 2, &[1.0, 0.5]),
        DVector::zeros(1),
    )
    .unwrap();
    let reward = nnddp::task::QuadraticReward::target(dvector![0.3], &dvector![1.0]).unwrap();
    let plan_at = |config: DdpConfig, width: f64| {
        let bounds = ActionBounds::from_pairs(&[(-width, width)]).unwrap();
        let chain = crate::support::one_stage_chain(&model, &bounds, &reward);
        let request = PlanRequest::new(0, Gaussian::point(dvector![0.1]).unwrap()).with_seed(3);
        DdpPlanner::new(config)
            .unwrap()
            .plan(&chain, &request)
            .unwrap()
            .actions[0][0]
    };
    // The planner stops when a step gains less than its tolerance 1e-4; missing the
    // optimum by δ costs 0.25 δ², so its resolution in `a` is δ = 0.02, whatever the width.
    for width in [1.0, 10.0, 100.0, 1e3, 1e4] {
        let a = plan_at(DdpConfig::default(), width);
        println!("bounds ±{width}: a = {a}");
        assert!((a - 0.4).abs() < 0.02, "bounds ±{width}: a = {a}");
    }
    // The authors' fixed step in range units is why the default differs from it: at wide
    // bounds it misses by more than the resolution.
    let misses: Vec<f64> = [1e3, 1e4]
        .iter()
        .map(|&w| (plan_at(DdpConfig::paper(), w) - 0.4).abs())
        .collect();
    println!("the paper's step rule misses by {misses:?} at ±1e3, ±1e4");
    assert!(misses.iter().all(|&m| m > 0.02), "{misses:?}");
}

/// CEM evaluates its population on rayon's pool: the plan is the same for any number of
/// threads (and the same as the serial build's: candidates are drawn in order and taken in
/// order).
#[cfg(feature = "parallel")]
#[test]
fn cem_plans_the_same_on_any_number_of_threads() {
    let models = nn_models(8);
    let b = bounds();
    let (q, c) = rewards();
    let chain = chain(&models, &b, &q, &c);
    let planner = CemPlanner::new(CemConfig::default()).unwrap();
    let x0 = Gaussian::diagonal(dvector![0.5, -0.5], &dvector![0.01, 0.01]).unwrap();
    let request = PlanRequest::new(0, x0).with_seed(11);
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| planner.plan(&chain, &request).unwrap())
    };
    let one = on(1);
    assert!(one.report.evaluations > 100);
    for threads in [2, 3, 8] {
        assert_eq!(on(threads), one, "{threads} threads");
    }
}

/// CEM's correlated noise (`CemConfig::correlation`) samples sustained pushes: on 40
/// stages of `x' = x + 0.05 a`, `|a| ≤ 1`, with a reward only for `x_40 ≥ 1.5` (a sum of
/// actions of at least 30), independent noise never finds the reward and correlated noise
/// does; the plan is the same on every call with the same seed.
#[test]
fn correlated_cem_noise_finds_a_reward_that_needs_a_sustained_push() {
    let model = LinearModel::new(dmatrix![1.0, 0.05], DVector::zeros(1)).unwrap();
    let bounds = ActionBounds::from_pairs(&[(-1.0, 1.0)]).unwrap();
    let goal = ClosureReward::new(
        1,
        |x| if x[0] >= 1.5 { 1.0 } else { 0.0 },
        |_| DVector::zeros(1),
    )
    .unwrap();
    let steps = 40;
    let processes = (0..steps)
        .map(|_| Process {
            model: &model as &dyn ProcessModel,
            bounds: &bounds,
        })
        .collect();
    let mut rewards: Vec<Option<&dyn Reward>> = vec![None; steps + 1];
    rewards[steps] = Some(&goal);
    let chain = Chain::new(&vec![1; steps + 1], processes, rewards)
        .unwrap()
        .with_mean_propagation();
    let plan_with = |correlation: f64| {
        let cem = CemPlanner::new(CemConfig {
            population: 64,
            max_iterations: 3,
            initial_guesses: 1,
            init_std: 0.5,
            correlation,
            ..CemConfig::default()
        })
        .unwrap();
        let request = PlanRequest::new(0, Gaussian::point(dvector![0.0]).unwrap()).with_seed(9);
        cem.plan(&chain, &request).unwrap()
    };
    assert_eq!(plan_with(0.0).value, Some(0.0));
    let plan = plan_with(0.95);
    assert_eq!(plan.value, Some(1.0));
    assert!(plan.actions.iter().map(|a| a[0]).sum::<f64>() >= 30.0);
    assert_eq!(plan_with(0.95).actions, plan.actions);
    for bad in [1.0, -0.1, f64::NAN] {
        let config = CemConfig {
            correlation: bad,
            ..CemConfig::default()
        };
        assert!(CemPlanner::new(config).is_err(), "{bad}");
    }
}
