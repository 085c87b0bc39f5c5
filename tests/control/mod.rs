//! The control benchmarks against Gymnasium's own trajectories, their rewards' and true
//! models' derivatives against central differences.

mod angles;
mod learner;
mod mountain_car;
mod planning_reward;
mod point;
mod user_model;
mod warm_start;

use nalgebra::{DMatrix, DVector, dvector};
use nnddp::ProcessModel;
use nnddp::control::{
    CartPoleConfig, CartPoleReward, CartPoleSwingUp, Pendulum, PendulumReward, angle_normalize,
};
use nnddp::task::{Reward, StepTask};

use crate::support::finite_difference;

/// The numeric rows of a fixture (comment and header lines skipped).
fn fixture(text: &str) -> Vec<Vec<f64>> {
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("start"))
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

#[test]
fn pendulum_matches_gymnasium_step_for_step() {
    let rows = fixture(include_str!("pendulum_v1_gymnasium.csv"));
    assert_eq!(rows.len(), 180);
    let starts = [(3.0, -0.5), (-2.5, 0.9), (0.1, 7.9)];
    let mut p = Pendulum::gymnasium();
    for row in &rows {
        let (start, t, u) = (row[0] as usize, row[1] as usize, row[2]);
        if t == 0 {
            p.reset_to(starts[start].0, starts[start].1).unwrap();
        }
        let (th, thd) = p.angle_state();
        let cost_before = p.outcome()[0].1;
        let obs = p.step(&dvector![u]).unwrap().state;
        let (th1, thd1) = p.angle_state();
        assert!(
            (th1 - row[3]).abs() < 1e-12 && (thd1 - row[4]).abs() < 1e-12,
            "{row:?}"
        );
        // Gymnasium's observation is float32.
        for (a, b) in obs.iter().zip(&row[5..8]) {
            assert!((a - b).abs() < 1e-6 * b.abs().max(1.0), "{row:?}");
        }
        let reward = cost_before - p.outcome()[0].1;
        assert!((reward - row[8]).abs() < 1e-12, "{reward} vs {row:?}");
        // The planner's reward gives the same on the observation before the step.
        let input = dvector![th.cos(), th.sin(), thd, u.clamp(-2.0, 2.0)];
        let planned = PendulumReward.value(&input).unwrap();
        assert!((planned - row[8]).abs() < 1e-9 * row[8].abs().max(1.0));
    }
    assert!(p.step(&dvector![0.0]).is_ok());
    assert!((angle_normalize(3.5) - (3.5 - 2.0 * std::f64::consts::PI)).abs() < 1e-15);
}

#[test]
fn cartpole_matches_gymnasium_step_for_step() {
    let rows = fixture(include_str!("cartpole_v1_gymnasium.csv"));
    let starts = [
        [0.0, 0.0, std::f64::consts::PI, 0.0],
        [0.5, -1.0, 0.3, 2.0],
        [-1.0, 0.5, -2.0, -3.0],
    ];
    let config = CartPoleConfig {
        substeps: 1,
        steps: 50,
        track_limit: 1e9,
        ..CartPoleConfig::default()
    };
    let mut c = CartPoleSwingUp::new(config).unwrap();
    for row in &rows {
        if row[1] == 0.0 {
            c.reset_to(starts[row[0] as usize]).unwrap();
        }
        c.step(&dvector![row[2]]).unwrap();
        for (a, b) in c.physical_state().iter().zip(&row[3..7]) {
            assert!((a - b).abs() < 1e-12 * b.abs().max(1.0), "{row:?}");
        }
    }
}

#[test]
fn cartpole_ends_off_the_track_and_charges_the_rest() {
    let mut c = CartPoleSwingUp::new(CartPoleConfig::default()).unwrap();
    c.reset_to([2.3, 3.0, 0.0, 0.0]).unwrap();
    let step = c.step(&dvector![10.0]).unwrap();
    assert!(step.done);
    let out = c.outcome();
    assert_eq!(out[3], ("left_track".to_string(), 1.0));
    assert!(out[0].1 >= 39.0, "{out:?}");
    assert!(c.step(&dvector![0.0]).is_err());
}

#[test]
fn the_track_penalty_shapes_the_plan_not_the_episode_cost() {
    let cost = |track_penalty: f64| {
        let config = CartPoleConfig {
            track_penalty,
            ..CartPoleConfig::default()
        };
        let mut c = CartPoleSwingUp::new(config).unwrap();
        c.reset_to([2.2, 1.5, 0.3, 0.0]).unwrap();
        // Near the track's end: the step's reward has a barrier term, the plan's more.
        let input = dvector![2.2, 1.5, 0.3f64.cos(), 0.3f64.sin(), 0.0, 5.0];
        let planned = c.step_reward().value(&input).unwrap();
        while !c.step(&dvector![5.0]).unwrap().done {}
        (c.outcome()[0].1, planned)
    };
    let (plain, plain_planned) = cost(0.0);
    let (penalised, penalised_planned) = cost(1.0);
    assert_eq!(plain, penalised);
    assert!(
        penalised_planned < plain_planned,
        "{penalised_planned} {plain_planned}"
    );
    let bad = CartPoleConfig {
        track_barrier: 0.0,
        ..CartPoleConfig::default()
    };
    assert!(CartPoleSwingUp::new(bad).is_err());
}

fn check_reward_derivatives(r: &dyn Reward, x: &DVector<f64>) {
    let g = r.gradient(x).unwrap();
    let value = |v: &DVector<f64>| dvector![r.value(v).unwrap()];
    let fd = finite_difference(value, x, 1e-6);
    let err = (fd.transpose() - DMatrix::from_column_slice(g.len(), 1, g.as_slice())).amax();
    assert!(err < 1e-7 * g.amax().max(1.0), "gradient {g} vs {fd}");
    let h = r.hessian(x).unwrap();
    let grad = |v: &DVector<f64>| r.gradient(v).unwrap();
    let fd = finite_difference(grad, x, 1e-6);
    assert!(
        (&h - &fd).amax() < 1e-6 * h.amax().max(1.0),
        "Hessian {h} vs {fd}"
    );
}

#[test]
fn rewards_have_exact_gradients_and_hessians() {
    for x in [
        dvector![0.3, 0.9, -1.2, 1.5],
        dvector![-0.99, -0.1, 4.0, -2.0],
    ] {
        check_reward_derivatives(&PendulumReward, &x);
    }
    let r = CartPoleReward::new(1.0, 0.25).unwrap();
    let tracked = r.with_track(2.4, 0.05).unwrap();
    let penalised = tracked.with_track_penalty(1.0).unwrap();
    for x in [
        dvector![0.1, 0.5, 0.9, 0.2, -1.0, 3.0],
        dvector![-0.4, 0.0, -0.6, -0.8, 2.0, -9.0],
        dvector![2.35, 0.5, 0.95, 0.1, 0.0, 0.0],
        dvector![-2.42, 0.5, 0.99, -0.2, 0.0, 0.0],
    ] {
        check_reward_derivatives(&r, &x);
        check_reward_derivatives(&tracked, &x);
        check_reward_derivatives(&penalised, &x);
    }
    // Beyond the track every step costs (nearly) the most; well inside, PILCO's cost.
    let off = tracked
        .value(&dvector![2.8, 0.0, 1.0, 0.0, 0.0, 0.0])
        .unwrap();
    assert!((off + 1.0).abs() < 1e-3, "{off}");
    let inside = dvector![0.5, 0.0, 1.0, 0.0, 0.0, 0.0];
    assert!((tracked.value(&inside).unwrap() - r.value(&inside).unwrap()).abs() < 1e-12);
    assert!(PendulumReward.value(&dvector![1.0, 0.0, 0.0]).is_err());
    assert!(
        PendulumReward
            .value(&dvector![f64::NAN, 0.0, 0.0, 0.0])
            .is_err()
    );
    assert!(CartPoleReward::new(0.0, 0.25).is_err());
    // The planner's penalty: a step beyond the track costs 1 + penalty, so that leaving
    // it is worse than a hanging pole on it; inside, nothing changes.
    let hanging = dvector![0.0, 0.0, -1.0, 0.0, 0.0, 0.0];
    let left = dvector![2.8, 0.0, -1.0, 0.0, 0.0, 0.0];
    assert!((penalised.value(&left).unwrap() + 2.0).abs() < 1e-3);
    assert!(penalised.value(&left).unwrap() < penalised.value(&hanging).unwrap() - 0.9);
    assert!((penalised.value(&inside).unwrap() - r.value(&inside).unwrap()).abs() < 1e-12);
    assert!(r.with_track_penalty(1.0).is_err());
    assert!(tracked.with_track_penalty(-1.0).is_err());
}

#[test]
fn true_models_predict_the_step_with_their_jacobian() {
    let mut p = Pendulum::gymnasium();
    let model = p.true_model();
    for (th, thd, u) in [(2.0, -1.0, 0.7), (-0.3, 3.0, -1.9), (1.0, 7.9, 2.0)] {
        let x0 = p.reset_to(th, thd).unwrap();
        let next = p.step(&dvector![u]).unwrap().state;
        let input = dvector![x0[0], x0[1], x0[2], u];
        let pred = model
            .predict(&nnddp::Gaussian::point(input.clone()).unwrap(), true)
            .unwrap();
        assert!((&pred.mean - &next).amax() < 1e-12);
        let f = |v: &DVector<f64>| {
            model
                .predict(&nnddp::Gaussian::point(v.clone()).unwrap(), false)
                .unwrap()
                .mean
        };
        let fd = finite_difference(f, &input, 1e-6);
        assert!((pred.jacobian.unwrap() - fd).amax() < 1e-6);
    }
    let mut c = CartPoleSwingUp::new(CartPoleConfig::default()).unwrap();
    let model = c.true_model();
    let x0 = c.reset_to([0.2, -0.5, 2.5, 1.0]).unwrap();
    let next = c.step(&dvector![3.0]).unwrap().state;
    let mut input = x0.as_slice().to_vec();
    input.push(3.0);
    let pred = model
        .predict(
            &nnddp::Gaussian::point(DVector::from_vec(input)).unwrap(),
            false,
        )
        .unwrap();
    assert!((&pred.mean - &next).amax() < 1e-12);
}
