//! `MountainCarContinuous-v0` against Gymnasium's own trajectories (written by
//! `mountain_car_continuous_v0_gymnasium.py`), its true model's Jacobian against central
//! differences, and its episode's return and end through `Stepwise`.

use nalgebra::{DVector, dvector};
use nnddp::ProcessModel;
use nnddp::control::MountainCar;
use nnddp::control::mountain_car::GoalReward;
use nnddp::task::{DecomposedTask, Reward, StepTask, Stepwise};

use super::fixture;

#[test]
fn mountain_car_matches_gymnasium_step_for_step() {
    let rows = fixture(include_str!("mountain_car_continuous_v0_gymnasium.csv"));
    assert_eq!(rows.len(), 285);
    let starts = [(-0.5, 0.0), (-0.45, 0.0), (-1.1, -0.05), (0.3, 0.02)];
    let mut car = MountainCar::gymnasium();
    let (mut walls, mut goals) = (0, 0);
    for row in &rows {
        let (start, t, u) = (row[0] as usize, row[1] as usize, row[2]);
        if t == 0 {
            car.reset_to(starts[start].0, starts[start].1).unwrap();
        }
        let before = car.state();
        let return_before = car.outcome()[0].1;
        let step = car.step(&dvector![u]).unwrap();
        let (p, v) = car.state();
        // The internal state is Gymnasium's float32 state, bit for bit.
        assert_eq!((p, v), (row[3], row[4]), "{row:?}");
        assert_eq!((step.state[0], step.state[1]), (row[5], row[6]), "{row:?}");
        let reward = car.outcome()[0].1 - return_before;
        assert!((reward - row[7]).abs() < 1e-12, "{reward} vs {row:?}");
        assert_eq!(step.done, row[8] == 1.0, "{row:?}");
        // The planner's rewards give the same: on [x_t; u_t] and on x_{t+1}.
        let stage = car
            .step_reward()
            .value(&dvector![before.0, before.1, u])
            .unwrap();
        let arrival = GoalReward.value(&step.state).unwrap();
        assert!((stage + arrival - row[7]).abs() < 1e-12, "{row:?}");
        walls += usize::from(p == -1.2f32 as f64);
        goals += usize::from(step.done);
    }
    assert!(walls >= 2 && goals == 4, "walls {walls}, goals {goals}");
    assert!(car.step(&dvector![0.0]).is_err(), "a step after the goal");
}

#[test]
fn true_model_jacobian_matches_differences() {
    let model = MountainCar::true_model();
    for x in [
        dvector![-0.5, 0.01, 0.3],
        dvector![0.2, -0.03, -0.8],
        dvector![-1.0, 0.05, 0.9],
    ] {
        let j = model.predict_point(&x, true).unwrap().jacobian.unwrap();
        let h = 1e-7;
        for c in 0..3 {
            let mut d = DVector::zeros(3);
            d[c] = h;
            let at = |y: DVector<f64>| model.predict_point(&y, false).unwrap().mean;
            let fd = (at(&x + &d) - at(&x - &d)) / (2.0 * h);
            assert!((fd - j.column(c)).amax() < 1e-7, "column {c} at {x}");
        }
    }
}

#[test]
fn an_episode_that_reaches_the_goal_returns_gymnasiums_return() {
    let mut task = Stepwise::new(MountainCar::gymnasium()).unwrap();
    let mut x = task.reset(3).unwrap();
    let (mut stage, mut arrival, mut steps) = (0.0, 0.0, 0);
    while !task.ended() {
        let u = if x[1] >= 0.0 { 1.0 } else { -1.0 };
        stage += task
            .stage_reward(steps)
            .unwrap()
            .value(&dvector![x[0], x[1], u])
            .unwrap();
        x = task.execute(&dvector![u]).unwrap();
        steps += 1;
        arrival += task.reward(steps).unwrap().value(&x).unwrap();
    }
    let out = task.outcome();
    assert_eq!(
        arrival, 100.0,
        "the goal counted once, on the step that reached it"
    );
    assert!((out[0].1 - (stage + arrival)).abs() < 1e-9, "{out:?}");
    assert_eq!(out[1].1, 1.0);
    assert!(steps < 200 && out[2].1 == steps as f64, "{out:?}");
    assert!(task.reward(0).is_none());
}

#[test]
fn goal_probability_matches_monte_carlo_and_its_limits() {
    use nalgebra::DMatrix;
    use nnddp::control::mountain_car::goal_probability;
    use rand_distr::{Distribution, StandardNormal};
    let mut r = crate::support::rng(3);
    let cases = [
        (0.40, 0.01, 0.05, 0.01, 0.5),
        (0.50, -0.005, 0.03, 0.01, -0.3),
        (0.30, 0.02, 0.1, 0.02, 0.999_999),
        (0.45, 0.0, 0.2, 0.03, -0.99),
        (-0.2, 0.03, 0.3, 0.02, 0.9),
    ];
    for (mp, mv, sp, sv, rho) in cases {
        let cov = DMatrix::from_row_slice(2, 2, &[sp * sp, rho * sp * sv, rho * sp * sv, sv * sv]);
        let p = goal_probability(&dvector![mp, mv], &cov);
        let n = 400_000;
        let hits = (0..n)
            .filter(|_| {
                let (z1, z2): (f64, f64) =
                    (StandardNormal.sample(&mut r), StandardNormal.sample(&mut r));
                let x = mp + sp * z1;
                let v = mv + sv * (rho * z1 + (1.0 - rho * rho).sqrt() * z2);
                x >= 0.45 && v >= 0.0
            })
            .count() as f64
            / n as f64;
        let se = (hits * (1.0 - hits) / n as f64).sqrt().max(1e-6);
        assert!(
            (p - hits).abs() < 4.5 * se,
            "{:?}: {p} vs MC {hits}",
            (mp, mv, sp, sv, rho)
        );
    }
    // Degenerate moments: the indicator and one-dimensional tails.
    let zero = DMatrix::zeros(2, 2);
    assert_eq!(goal_probability(&dvector![0.5, 0.01], &zero), 1.0);
    assert_eq!(goal_probability(&dvector![0.5, -0.01], &zero), 0.0);
    let only_p = DMatrix::from_row_slice(2, 2, &[0.01, 0.0, 0.0, 0.0]);
    let tail = goal_probability(&dvector![0.45, 0.01], &only_p);
    assert!((tail - 0.5).abs() < 1e-15);
    let perfect = DMatrix::from_row_slice(2, 2, &[0.01, 0.001, 0.001, 0.0001]);
    let half_line = goal_probability(&dvector![0.45, 0.0], &perfect);
    assert!((half_line - 0.5).abs() < 1e-12, "{half_line}");
}

#[test]
fn normal_upper_tail_matches_40_digit_values() {
    // Q(u) = erfc(u/√2)/2 in 40-digit arithmetic (mpmath), rounded to the nearest double.
    let reference = [
        (-12.0, 1.0),
        (-3.0, 0.9986501019683699),
        (-0.5, 0.6914624612740131),
        (0.0, 0.5),
        (0.7, 0.24196365222307303),
        (2.0, 0.02275013194817921),
        (5.0, 2.866515718791939e-07),
        (9.5, 1.0494515075362608e-21),
        (10.5, 4.3190063178092304e-26),
        (20.0, 2.7536241186062337e-89),
        (37.0, 5.725571222524577e-300),
    ];
    for (u, want) in reference {
        let got = nnddp::rectified::normal_upper_tail(u);
        assert!(
            (got - want).abs() <= 2e-15 * want,
            "Q({u}) = {got:e} vs {want:e}"
        );
    }
    assert!(nnddp::rectified::normal_upper_tail(f64::NAN).is_nan());
}
