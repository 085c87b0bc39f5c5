//! Property tests (proptest, seeded): inputs drawn over dimensions (0, 1, mismatched) and
//! floats (NaN, ±∞, ±1e308, subnormals, −0) get a typed error or a finite result from
//! Gaussians, action bounds, models' predictions and samples, and both gradients of
//! rollouts of any actions, and models read from mangled JSON, never a panic and never a non-finite value
//! inside `Ok`.

use nalgebra::{DMatrix, DVector, dvector};
use nnddp::ddp::Criterion;
use nnddp::lwr::{Lwr, LwrConfig};
use nnddp::task::ActionBounds;
use nnddp::{Gaussian, LearningModel, ProcessModel};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

use crate::ddp::adjoint::trained_nn;
use crate::ddp::chain::{STATE_DIMS, bounds, chain, rewards};

/// A seeded runner of `cases` cases that writes no regression files.
pub fn runner(seed: u8, cases: u32) -> TestRunner {
    let config = Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    };
    TestRunner::new_with_rng(
        config,
        TestRng::from_seed(RngAlgorithm::ChaCha, &[seed; 32]),
    )
}

/// Floats a user can build: ordinary ones and every edge.
pub fn float() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -3.0..3.0f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(1e308),
        1 => Just(-1e308),
        1 => Just(5e-324),
        1 => Just(-0.0),
    ]
}

pub fn vector(dims: std::ops::RangeInclusive<usize>) -> impl Strategy<Value = DVector<f64>> {
    prop::collection::vec(float(), dims).prop_map(DVector::from_vec)
}

pub fn all_finite<'a>(values: impl IntoIterator<Item = &'a f64>) -> bool {
    values.into_iter().all(|v| v.is_finite())
}

#[test]
fn gaussians_and_bounds_are_typed_errors_or_finite() {
    let cases = (
        vector(0..=3),
        prop::collection::vec(float(), 0..=9),
        0usize..=3,
    );
    runner(1, 256)
        .run(&cases, |(mean, cov, rows)| {
            let cols = cov.len().checked_div(rows).unwrap_or(0);
            let cov = DMatrix::from_row_slice(rows, cols, &cov[..rows * cols]);
            if let Ok(g) = Gaussian::new(mean.clone(), cov) {
                prop_assert!(all_finite(g.mean().iter()) && all_finite(g.cov().iter()));
            }
            if let Ok(g) = Gaussian::point(mean.clone()) {
                prop_assert!(all_finite(g.mean().iter()));
            }
            let upper = mean.map(|v| v + 1.0);
            if let Ok(b) = ActionBounds::new(mean.clone(), upper) {
                prop_assert!(all_finite(b.lower().iter()) && all_finite(b.upper().iter()));
                let mut a = b.centre();
                prop_assert!(b.contains(&a));
                if b.clip(&mut a).is_ok() {
                    prop_assert!(b.contains(&a) && all_finite(a.iter()));
                }
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn model_predictions_and_samples_are_typed_errors_or_finite() {
    let nn = trained_nn(3, 2, 41);
    let mut lwr = Lwr::new(3, 2, LwrConfig::default()).unwrap();
    for i in 0..10 {
        let x = dvector![i as f64 * 0.1, 0.5 - i as f64 * 0.05, (i as f64).sin()];
        lwr.add_sample(&x, &dvector![x[0] + x[1], x[2]]).unwrap();
    }
    lwr.fit().unwrap();
    let cases = (vector(0..=4), vector(0..=3), any::<bool>());
    runner(2, 256)
        .run(&cases, |(x, y, jac)| {
            for model in [&nn as &dyn ProcessModel, &lwr] {
                if let Ok(p) = model.predict_point(&x, jac) {
                    prop_assert!(all_finite(p.mean.iter()));
                    prop_assert!(p.jacobian.iter().all(|j| all_finite(j.iter())));
                }
                if let Ok(g) = Gaussian::diagonal(x.clone(), &x.map(|v| v.abs()))
                    && let Ok(p) = model.predict(&g, jac)
                {
                    prop_assert!(all_finite(p.mean.iter()) && all_finite(p.cov.iter()));
                }
            }
            let mut fresh = lwr.clone();
            if fresh.add_sample(&x, &y).is_ok() {
                prop_assert!(all_finite(x.iter()) && all_finite(y.iter()));
                prop_assert!(fresh.fit().is_ok() || x.iter().chain(&y).any(|v| v.abs() > 1e150));
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn rollouts_of_any_actions_and_their_gradients_are_typed_errors_or_finite() {
    let models = crate::ddp::chain::trained_nns(50);
    let b = bounds();
    let (q, c) = rewards();
    let chain = chain(&models, &b, &q, &c);
    let x0 = Gaussian::diagonal(dvector![0.1, -0.3], &dvector![0.01, 0.02]).unwrap();
    let actions = vec![dvector![0.3], dvector![], dvector![-0.1, 0.8]];
    let cases = (
        0usize..=3,
        vector(0..=2),
        0usize..=3,
        float(),
        prop::collection::vec(vector(0..=3), 0..=4),
    );
    runner(3, 192)
        .run(&cases, |(stage, action, start, weight, refs)| {
            let mut drawn = actions.clone();
            if let Some(a) = drawn.get_mut(stage) {
                *a = action;
            }
            let x = if start == 0 {
                x0.clone()
            } else {
                Gaussian::point(DVector::from_element(STATE_DIMS[start.min(3)], 0.1)).unwrap()
            };
            let Ok(r) = chain.rollout(start, &x, &drawn[start.min(3)..], true) else {
                return Ok(());
            };
            // A pull is checked where it is made; a drawn one that passes reaches both
            // gradients.
            let pulled = chain.pull(start.min(3), weight, &refs).ok();
            for pull in [None, pulled.as_ref()] {
                let grads = [
                    chain.gradient(Criterion::Sum, &r, pull),
                    chain.total_gradient(Criterion::Ucb { kappa: 1.0 }, &r, pull),
                ];
                for g in grads.into_iter().flatten() {
                    prop_assert!(g.iter().all(|v| all_finite(v.iter())));
                }
            }
            Ok(())
        })
        .unwrap();
}

/// `text` with `edits` applied: each cuts it at a position or puts a token there (a
/// number out of range, a NaN, a bracket, a quote).
fn mutated(text: &str, edits: &[(usize, usize)]) -> String {
    const TOKENS: [&str; 8] = [
        "",
        "1e999",
        "NaN",
        "-",
        "[",
        "}",
        "\"",
        "18446744073709551616",
    ];
    let mut out = text.to_string();
    for &(at, token) in edits {
        let at = at % (out.len() + 1);
        let at = (0..=at)
            .rev()
            .find(|&i| out.is_char_boundary(i))
            .unwrap_or(0);
        if token == 0 {
            out.truncate(at);
        } else {
            out.insert_str(at, TOKENS[token % TOKENS.len()]);
        }
    }
    out
}

#[test]
fn models_read_from_mangled_json_are_typed_errors_or_predict_finitely() {
    let nn = trained_nn(2, 1, 43).to_json().unwrap();
    let mut lwr = Lwr::new(2, 1, LwrConfig::default()).unwrap();
    for i in 0..4 {
        let x = dvector![i as f64 * 0.3, 1.0 - i as f64 * 0.2];
        lwr.add_sample(&x, &dvector![x[0] * x[1]]).unwrap();
    }
    let lwr = lwr.to_json().unwrap();
    let edits = prop::collection::vec((any::<usize>(), 0usize..8), 1..=3);
    let x = dvector![0.2, 0.4];
    runner(4, 256)
        .run(&edits, |edits| {
            if let Ok(m) = nnddp::nn::NnModel::from_json(&mutated(&nn, &edits))
                && let Ok(p) = m.predict_point(&x, true)
            {
                prop_assert!(all_finite(p.mean.iter()));
            }
            if let Ok(m) = Lwr::from_json(&mutated(&lwr, &edits))
                && let Ok(p) = m.predict_point(&x, true)
            {
                prop_assert!(all_finite(p.mean.iter()));
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn planner_configs_are_refused_or_plan_finitely() {
    use nnddp::ddp::{
        CemConfig, CemPlanner, DdpConfig, DdpPlanner, IlqrConfig, IlqrPlanner, PlanRequest, Planner,
    };
    let model = nnddp::analytic::LinearModel::new(
        DMatrix::from_row_slice(1, 2, &[1.0, 0.5]),
        DVector::zeros(1),
    )
    .unwrap();
    let bounds = ActionBounds::from_pairs(&[(-1.0, 1.0)]).unwrap();
    let target = nnddp::task::QuadraticReward::target(dvector![0.3], &dvector![1.0]).unwrap();
    let chain = crate::support::one_stage_chain(&model, &bounds, &target);
    let request = PlanRequest::new(0, Gaussian::point(dvector![0.1]).unwrap());
    let count = || prop_oneof![Just(0usize), Just(1), 2usize..40, Just(100_000)];
    let cases = (
        (count(), count(), count(), count()),
        (float(), float(), float(), float(), float()),
    );
    runner(5, 192)
        .run(
            &cases,
            |((population, elites, iterations, guesses), (s0, s1, sm, corr, tol))| {
                let cem = CemConfig {
                    population: population.min(200),
                    elites,
                    max_iterations: iterations.min(20),
                    initial_guesses: guesses.min(20),
                    init_std: s0,
                    min_std: s1,
                    smoothing: sm,
                    correlation: corr,
                    ..CemConfig::default()
                };
                if let Ok(p) = CemPlanner::new(cem) {
                    let plan = p.plan(&chain, &request);
                    prop_assert!(plan.is_ok(), "a valid CEM config failed: {plan:?}");
                    prop_assert!(plan.unwrap().actions.iter().all(|a| all_finite(a.iter())));
                }
                let ilqr = IlqrConfig {
                    max_iterations: iterations.min(50),
                    initial_guesses: guesses.min(20),
                    regularization: s0,
                    tolerance: tol,
                    line_search_steps: population.min(30),
                    ..IlqrConfig::default()
                };
                if let Ok(p) = IlqrPlanner::new(ilqr) {
                    let plan = p.plan(&chain, &request);
                    prop_assert!(plan.is_ok(), "a valid iLQR config failed: {plan:?}");
                    prop_assert!(plan.unwrap().actions.iter().all(|a| all_finite(a.iter())));
                }
                let ddp = DdpConfig {
                    max_iterations: iterations.min(50),
                    initial_guesses: guesses.min(20),
                    tolerance: tol,
                    jump_scale: sm,
                    ..DdpConfig::default()
                };
                if let Ok(p) = DdpPlanner::new(ddp) {
                    let plan = p.plan(&chain, &request);
                    prop_assert!(plan.is_ok(), "a valid DDP config failed: {plan:?}");
                    prop_assert!(plan.unwrap().actions.iter().all(|a| all_finite(a.iter())));
                }
                Ok(())
            },
        )
        .unwrap();
}

/// Found by the property above: a jump scale of 1e308 passed validation and overflowed to
/// an infinite standard deviation, which panicked inside the planner.
#[test]
fn a_jump_scale_that_overflows_is_refused_when_validated() {
    use nnddp::ddp::{DdpConfig, DdpPlanner};
    for jump_scale in [1e308, 10.5, f64::INFINITY, -0.1] {
        let e = DdpPlanner::new(DdpConfig {
            jump_scale,
            ..DdpConfig::default()
        })
        .unwrap_err();
        assert!(e.to_string().contains("jump_scale"), "{e}");
    }
    DdpPlanner::new(DdpConfig {
        jump_scale: 10.0,
        ..DdpConfig::default()
    })
    .unwrap();
}
