//! Property tests (proptest, seeded) of the entry points beside the models and chains:
//! rewards built and evaluated from drawn values, step tasks stepped with drawn actions
//! from drawn states, batches of predictions, differenced gradients and the learner's
//! configuration. The property is the same: a typed error or a finite result, never a
//! panic and never a non-finite value inside `Ok`.

use nalgebra::{DMatrix, DVector, dvector};
use nnddp::control::{CartPoleSwingUp, MountainCar, Pendulum, PendulumConfig};
use nnddp::ddp::Criterion;
use nnddp::rl::{LearnerConfig, ModelKind, OnlineLearner};
use nnddp::task::{QuadraticReward, Reward, StepTask};
use nnddp::{Gaussian, ProcessModel};
use proptest::prelude::*;

use super::properties::{all_finite, float, runner, vector};
use crate::ddp::adjoint::trained_nn;
use crate::ddp::chain::{bounds, chain, rewards};

/// A reward's value and derivatives at `x`, and its moments at `N(x, diag |x|)`, are
/// errors or finite.
fn check_reward(r: &dyn Reward, x: &DVector<f64>) -> Result<(), TestCaseError> {
    if let Ok(v) = r.value(x) {
        prop_assert!(v.is_finite(), "value {v}");
    }
    if let Ok(g) = r.gradient(x) {
        prop_assert!(all_finite(g.iter()));
    }
    if let Ok(h) = r.hessian(x) {
        prop_assert!(all_finite(h.iter()));
    }
    if let Ok(g) = Gaussian::diagonal(x.clone(), &x.map(|v| v.abs()))
        && let Ok(m) = r.expected(&g)
    {
        prop_assert!(m.mean.is_finite() && m.variance.is_finite(), "{m:?}");
    }
    Ok(())
}

#[test]
fn rewards_built_and_evaluated_from_any_values_are_errors_or_finite() {
    let cases = (vector(0..=3), vector(0..=3), vector(0..=3), float());
    runner(11, 256)
        .run(&cases, |(target, weights, x, offset)| {
            let built = [
                QuadraticReward::target(target.clone(), &weights),
                QuadraticReward::quadratic(target.clone(), DMatrix::from_diagonal(&weights)),
                QuadraticReward::linear(offset, weights.clone()),
                QuadraticReward::new(offset, weights.clone(), target, DMatrix::identity(3, 3)),
            ];
            for r in built.iter().flatten() {
                check_reward(r, &x)?;
            }
            let (swing, terminal) = CartPoleSwingUp::new(Default::default())
                .unwrap()
                .planning_rewards();
            check_reward(&swing, &x)?;
            check_reward(&terminal, &x)?;
            Ok(())
        })
        .unwrap();
}

#[test]
fn step_tasks_stepped_with_any_action_from_any_state_are_errors_or_finite() {
    let cases = (float(), float(), vector(0..=2), any::<u64>());
    runner(12, 256)
        .run(&cases, |(p, v, action, seed)| {
            let mut pendulum = Pendulum::new(PendulumConfig::default()).unwrap();
            let mut car = MountainCar::gymnasium();
            let mut cart = CartPoleSwingUp::new(Default::default()).unwrap();
            let starts = [
                pendulum.reset_to(p, v).is_ok(),
                car.reset_to(p, v).is_ok(),
                cart.reset_to([p, v, p, v]).is_ok(),
            ];
            let tasks: [&mut dyn StepTask; 3] = [&mut pendulum, &mut car, &mut cart];
            for (task, started) in tasks.into_iter().zip(starts) {
                // A start outside the task's state space is refused; a drawn one is used.
                if !started {
                    task.reset(seed).unwrap();
                }
                if let Ok(s) = task.step(&action) {
                    prop_assert!(all_finite(s.state.iter()), "{:?}", s.state);
                }
                for (_, value) in task.outcome() {
                    prop_assert!(value.is_finite());
                }
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn batches_and_differenced_gradients_are_errors_or_finite() {
    let nn = trained_nn(3, 2, 61);
    let models = crate::ddp::chain::trained_nns(70);
    let b = bounds();
    let (q, c) = rewards();
    let chain = chain(&models, &b, &q, &c);
    let x0 = Gaussian::diagonal(dvector![0.1, -0.3], &dvector![0.01, 0.02]).unwrap();
    let cases = (
        prop::collection::vec(vector(0..=4), 0..=3),
        (vector(0..=2), vector(0..=3)),
        float(),
    );
    runner(13, 192)
        .run(&cases, |(inputs, (a0, a2), step)| {
            if let Ok(points) = nn.predict_points(&inputs) {
                prop_assert!(points.iter().all(|p| all_finite(p.iter())));
            }
            let gaussians: Vec<Gaussian> = inputs
                .iter()
                .filter_map(|x| Gaussian::diagonal(x.clone(), &x.map(|v| v.abs())).ok())
                .collect();
            if let Ok(ps) = nn.predict_batch(&gaussians) {
                prop_assert!(
                    ps.iter()
                        .all(|p| all_finite(p.mean.iter()) && all_finite(p.cov.iter()))
                );
            }
            let actions = vec![a0, dvector![], a2];
            for criterion in [Criterion::Sum, Criterion::Lcb { kappa: 1.0 }] {
                if let Ok((g, _)) =
                    chain.differenced_gradient(criterion, 0, &x0, &actions, None, step)
                {
                    prop_assert!(g.iter().all(|v| all_finite(v.iter())));
                }
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn any_learner_configuration_is_refused_or_builds_a_learner() {
    let task = crate::rl::ToyTask::new();
    let count = || prop_oneof![Just(0usize), Just(1), 2usize..50, Just(usize::MAX)];
    let cases = (
        (count(), count(), count()),
        (proptest::option::of(count()), any::<bool>(), any::<bool>()),
        float(),
    );
    runner(14, 256)
        .run(
            &cases,
            |((horizon, replan, random), (refit, mean, change), coverage)| {
                let base = LearnerConfig::default();
                let config = LearnerConfig {
                    horizon: Some(horizon),
                    replan_every: replan,
                    random_episodes: random,
                    refit_every: refit,
                    mean_propagation: mean,
                    predict_change: change,
                    calibration: base
                        .calibration
                        .map(|c| nnddp::rl::Calibration { coverage, ..c }),
                    ..base
                };
                match OnlineLearner::new(&task, &ModelKind::Lwr(Default::default()), config) {
                    Ok(_) => prop_assert!(config.validate().is_ok()),
                    Err(e) => prop_assert!(!e.to_string().is_empty()),
                }
                Ok(())
            },
        )
        .unwrap();
}

/// Found by the properties above: values that overflowed inside `Ok`.
#[test]
fn overflowing_rewards_and_task_steps_are_typed_errors() {
    let huge = QuadraticReward::linear(1e308, dvector![1e308]).unwrap();
    let e = huge.value(&dvector![2.0]).unwrap_err();
    assert!(e.to_string().contains("quadratic reward value"), "{e}");
    // A pendulum set spinning beyond its top speed (an infinite cost after one step).
    let mut pendulum = Pendulum::new(PendulumConfig::default()).unwrap();
    let e = pendulum.reset_to(0.0, 1e308).unwrap_err();
    assert!(e.to_string().contains("pendulum speed"), "{e}");
    // Gymnasium charges −0.1 u² before clipping u: an action whose cost overflows.
    let mut car = MountainCar::gymnasium();
    assert!(car.reset_to(0.7, 0.0).is_err() && car.reset_to(-0.5, 0.08).is_err());
    car.reset_to(-0.5, 0.0).unwrap();
    let e = car.step(&dvector![1e308]).unwrap_err();
    assert!(e.to_string().contains("action cost"), "{e}");
    assert!(
        car.step(&dvector![5.0]).is_ok(),
        "a clipped action is still Gymnasium's"
    );
    // A cart set moving at 1e308 m/s: the integration gives NaN; the task keeps its state.
    let mut cart = CartPoleSwingUp::new(Default::default()).unwrap();
    cart.reset_to([0.0, 1e308, 0.0, 1e308]).unwrap();
    let e = cart.step(&dvector![1.0]).unwrap_err();
    assert!(e.to_string().contains("after the step"), "{e}");
    assert_eq!(cart.physical_state(), [0.0, 1e308, 0.0, 1e308]);
}
