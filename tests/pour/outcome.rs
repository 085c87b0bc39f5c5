//! The task's units and rewards: the authors' outcome reward in closed form, its gradient
//! and Hessian against central differences, the movement reward in both layouts, and the
//! earlier reward as an option.

use nalgebra::{DMatrix, DVector, dvector};
use nnddp::pour::{OutcomeReward, PourConfig, StateLayout, TaskConfig};
use nnddp::task::Reward;

use crate::support::{finite_difference, rel_max_error};

#[test]
fn the_authors_reward_costs_nine_for_nothing_and_penalises_shortage_a_hundredfold() {
    let t = TaskConfig::default();
    assert_eq!(t.target_particles(), 55);
    let r = t.outcome_reward().unwrap();
    let at = |a: f64, s: f64| r.value(&dvector![a, s]).unwrap();
    assert!((at(0.0, 0.0) + 9.0).abs() < 1e-12, "nothing poured");
    assert_eq!(at(0.3, 0.0), 0.0);
    assert!((at(0.2, 0.0) + 1.0).abs() < 1e-12, "0.1 short: −100 · 0.01");
    assert!((at(0.4, 0.0) + 0.01).abs() < 1e-12, "0.1 over: −0.01");
    assert!((at(0.3, 0.5) + 0.25).abs() < 1e-12, "5 spilled particles");
    assert_eq!(
        at(0.3, -0.2),
        0.0,
        "a predicted negative spill earns nothing"
    );
    assert!((t.spill_penalty(1.0) + 1.0).abs() < 1e-12);
}

fn check_derivatives(r: &dyn Reward, points: &[DVector<f64>]) {
    for x in points {
        let value = |x: &DVector<f64>| DVector::from_element(1, r.value(x).unwrap());
        let fd = finite_difference(value, x, 1e-6).transpose();
        let g = DMatrix::from_column_slice(x.len(), 1, r.gradient(x).unwrap().as_slice());
        assert!(
            rel_max_error(&g, &fd) < 1e-6,
            "gradient at {x:?}: {g} vs {fd}"
        );
        let grad = |x: &DVector<f64>| r.gradient(x).unwrap();
        let fd_h = finite_difference(grad, x, 1e-6);
        let h = r.hessian(x).unwrap();
        assert!(
            (&h - &fd_h).amax() < 1e-4 * h.amax().max(1.0),
            "Hessian at {x:?}"
        );
    }
}

#[test]
fn outcome_rewards_have_exact_gradients_and_hessians() {
    // Points away from the kinks (a_rcv = target, a_spill = 0, and 0 and 1 for the
    // clipped reward).
    let points = [
        dvector![0.1, 0.3],
        dvector![0.25, 0.05],
        dvector![0.45, 0.7],
        dvector![0.35, -0.1],
    ];
    let authors = TaskConfig::default().outcome_reward().unwrap();
    check_derivatives(&authors, &points);
    let earlier = TaskConfig::normalised();
    assert_eq!(
        earlier.outcome_reward,
        OutcomeReward::Normalised { spill_weight: 8.0 }
    );
    let r = earlier.outcome_reward().unwrap();
    check_derivatives(&r, &[dvector![0.1, 0.3], dvector![0.45, 0.7]]);
    assert!((r.value(&dvector![0.4, 0.0]).unwrap() - 1.0).abs() < 1e-12);
    assert_eq!(r.value(&dvector![0.0, 0.0]).unwrap(), 0.0);
}

#[test]
fn the_movement_reward_is_the_same_for_a_translation_in_both_layouts() {
    let t = TaskConfig::default();
    let (dx, dy, v) = (0.012, -0.005, 0.3);
    let compact = t.movement_reward(StateLayout::Compact).unwrap();
    let redundant = t.movement_reward(StateLayout::Redundant).unwrap();
    let x_c = dvector![dx, dy, v, -0.03, 0.01];
    let mut x_r = DVector::zeros(16);
    for k in 0..4 {
        x_r[3 * k] = dx;
        x_r[3 * k + 1] = dy;
    }
    x_r[12] = v;
    x_r[13] = -0.03;
    let (a, b) = (compact.value(&x_c).unwrap(), redundant.value(&x_r).unwrap());
    let expected = -(4.0 * t.displacement_weight * (dx * dx + dy * dy) + t.speed_weight * v * v);
    assert!(
        (a - expected).abs() < 1e-12 && (b - expected).abs() < 1e-12,
        "{a} {b}"
    );
    assert!(
        expected < -0.1,
        "a 1.3 cm push at 0.3 m/s matters: {expected}"
    );
}

#[test]
fn bad_task_settings_are_refused() {
    let bad = |edit: fn(&mut TaskConfig)| {
        let mut c = PourConfig::default();
        edit(&mut c.task);
        assert!(matches!(
            c.validate(),
            Err(nnddp::Error::InvalidParameter { .. })
        ));
    };
    bad(|t| t.amount_per_particle = 0.0);
    bad(|t| t.spill_per_particle = f64::NAN);
    bad(|t| t.target = 0.6); // 110 particles of 100
    bad(|t| t.displacement_weight = -1.0);
    bad(|t| {
        t.outcome_reward = OutcomeReward::Normalised {
            spill_weight: f64::INFINITY,
        }
    });
}

#[test]
fn a_sweep_does_not_depend_on_its_threads() {
    use nnddp::pour::sweep::{PourActions, summarise, sweep};
    let config = PourConfig::default();
    let actions = [
        PourActions {
            grasp: 0.5,
            lip: [-0.03, 0.0],
        },
        PourActions {
            grasp: 0.5,
            lip: [0.05, 0.0],
        },
    ];
    let one = sweep(&config, &actions, 2, 1).unwrap();
    let two = sweep(&config, &actions, 2, 2).unwrap();
    assert_eq!(one.len(), 4);
    for (a, b) in one.iter().zip(&two) {
        assert_eq!((a.actions, a.seed), (b.actions, b.seed));
        assert_eq!(a.summary, b.summary);
        assert_eq!(a.total_reward, b.total_reward);
    }
    let cells = summarise(&one);
    assert_eq!(cells.len(), 2);
    assert_eq!(cells[0].episodes, 2);
    assert!(
        cells[0].poured[1] >= 50.0 && cells[1].poured[2] == 0.0,
        "{cells:?}"
    );
    assert!(matches!(
        sweep(&config, &actions, 2, 0),
        Err(nnddp::Error::InvalidParameter { .. })
    ));
}
