//! The pouring task's rewards in any units (`TaskSettings::reward_scale`) give an
//! optimistic learner the same actions; the return scales with them.

use nnddp::ddp::{CemConfig, CemPlanner};
use nnddp::pour::{PourConfig, PourTask};
use nnddp::rl::{EpisodeRecord, LearnerConfig, ModelKind, OnlineLearner, Optimism};

fn run(scale: f64) -> Vec<EpisodeRecord> {
    let mut config = PourConfig::default();
    config.task.reward_scale = scale;
    let mut task = PourTask::new(config).unwrap();
    let learner_config = LearnerConfig {
        seed: 5,
        random_episodes: 3,
        mean_propagation: true,
        exploration: None,
        optimism: Some(Optimism::default()),
        ..LearnerConfig::default()
    };
    let mut learner = OnlineLearner::new(&task, &ModelKind::lwr(), learner_config).unwrap();
    let planner = CemPlanner::new(CemConfig::default()).unwrap();
    for _ in 0..5 {
        learner.run_episode(&mut task, &planner).unwrap();
    }
    learner.history().to_vec()
}

#[test]
fn pouring_rewards_in_other_units_get_the_same_actions() {
    let base = run(1.0);
    for c in [1e-3, 100.0] {
        for (a, b) in base.iter().zip(&run(c)) {
            assert_eq!(a.actions, b.actions, "episode {} at scale {c}", a.episode);
            let err = (b.total_reward - c * a.total_reward).abs();
            assert!(
                err <= 1e-9 * c.max(1.0) * a.total_reward.abs().max(1.0),
                "{err}"
            );
        }
    }
    // The planned episodes did plan (not random actions).
    assert!(base[3..].iter().all(|r| !r.random));
}
