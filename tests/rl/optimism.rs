//! Optimism over an ensemble's spread (hallucinated control): the learner plans with it
//! under full propagation and on the means, executes only the actions, reaches the toy
//! task's optimum, and plans the same actions for a reward multiplied by any positive
//! constant.

use nnddp::ddp::{CemConfig, CemPlanner, DdpConfig, DdpPlanner, Planner};
use nnddp::nn::NnParams;
use nnddp::rl::{EpisodeRecord, LearnerConfig, ModelKind, OnlineLearner, Optimism};

use super::ToyTask;

fn ensemble() -> ModelKind {
    let mut p = NnParams::default().with_hidden(&[12, 12]);
    p.train.max_updates = 300;
    ModelKind::Ensemble {
        members: 3,
        params: Box::new(p),
        prior: 0.0,
    }
}

fn run(
    planner: &dyn Planner,
    scale: f64,
    mean_propagation: bool,
    episodes: usize,
) -> Vec<EpisodeRecord> {
    let mut task = ToyTask::scaled(scale);
    let config = LearnerConfig {
        seed: 11,
        mean_propagation,
        optimism: Some(Optimism::default()),
        ..LearnerConfig::paper()
    };
    let mut learner = OnlineLearner::new(&task, &ensemble(), config).unwrap();
    for _ in 0..episodes {
        learner.run_episode(&mut task, planner).unwrap();
    }
    learner.history().to_vec()
}

#[test]
fn optimistic_learners_execute_actions_only_and_reach_the_optimum() {
    let ddp = DdpPlanner::new(DdpConfig::default()).unwrap();
    let cem = CemPlanner::new(CemConfig::default()).unwrap();
    for (planner, mean) in [(&ddp as &dyn Planner, false), (&cem, true)] {
        let h = run(planner, 1.0, mean, 10);
        for r in &h {
            assert!(r.actions.iter().all(|a| a.len() == 1 && a[0].abs() <= 1.0));
        }
        // The log carries the epistemic part of each prediction's variance.
        for p in h[5].predictions.iter().flatten() {
            let e = p
                .epistemic_variance
                .as_ref()
                .expect("an ensemble reports it");
            assert!(e.iter().zip(&p.variance).all(|(e, v)| *e >= 0.0 && e <= v));
        }
        let share = nnddp::rl::model_health(&h[3..])[0].epistemic_share.unwrap();
        assert!(share > 0.0 && share <= 1.0, "{share}");
        let late: f64 = h[7..].iter().map(|r| r.total_reward).sum::<f64>() / 3.0;
        let random: f64 = h[..3].iter().map(|r| r.total_reward).sum::<f64>() / 3.0;
        assert!(late > -0.1 && late > random, "late {late}, random {random}");
    }
}

#[test]
fn a_reward_multiplied_by_a_constant_gets_the_same_actions() {
    let cem = CemPlanner::new(CemConfig::default()).unwrap();
    let base = run(&cem, 1.0, true, 6);
    for c in [1e-3, 100.0] {
        let scaled = run(&cem, c, true, 6);
        for (a, b) in base.iter().zip(&scaled) {
            assert_eq!(a.actions, b.actions, "episode {} at scale {c}", a.episode);
            assert!((b.total_reward - c * a.total_reward).abs() <= 1e-9 * c.max(1.0));
        }
    }
}
