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
        let before = car.observe_state();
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
