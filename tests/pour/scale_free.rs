//! The pouring task's rewards in any units (`TaskConfig::reward_scale`) give an
//! optimistic learner and the default learner the same actions; the return scales with
//! them.

use nnddp::ddp::{CemConfig, CemPlanner, DdpPlanner};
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

/// The default learner (exploration bonus, DDP, rewards normalised by the returns' spread)
/// on LWR models, for rewards × `scale`.
fn run_default(scale: f64) -> Vec<EpisodeRecord> {
    let mut config = PourConfig::default();
    config.task.reward_scale = scale;
    let mut task = PourTask::new(config).unwrap();
    let learner_config = LearnerConfig {
        seed: 7,
        ..LearnerConfig::default()
    };
    let mut learner = OnlineLearner::new(&task, &ModelKind::lwr(), learner_config).unwrap();
    let planner = DdpPlanner::default();
    for _ in 0..6 {
        learner.run_episode(&mut task, &planner).unwrap();
    }
    learner.history().to_vec()
}

/// Powers of two, so that every product, the returns' spread and its square root scale
/// exactly and the plans agree bit for bit (other factors agree to rounding, which the
/// gradient steps then carry on). Without the normalisation (`normalize_rewards: false`)
/// the first planned episode already differs at 2⁻¹⁰.
#[test]
fn the_default_learner_plans_the_same_in_any_units() {
    let base = run_default(1.0);
    for c in [1.0 / 1024.0, 128.0] {
        for (a, b) in base.iter().zip(&run_default(c)) {
            assert_eq!(a.actions, b.actions, "episode {} at scale {c}", a.episode);
            assert_eq!(b.total_reward, c * a.total_reward);
        }
    }
    assert!(base[3..].iter().all(|r| !r.random));
}
