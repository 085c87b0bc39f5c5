//! Optimism over an ensemble's or LWR's spread (hallucinated control): the learner plans with it
//! under full propagation and on the means, executes only the actions, reaches the toy
//! task's optimum, and plans the same actions for a reward multiplied by any positive
//! constant.

use nnddp::ddp::{CemConfig, CemPlanner, DdpConfig, DdpPlanner, Planner};
use nnddp::nn::NnConfig;
use nnddp::rl::{EpisodeRecord, LearnerConfig, ModelKind, OnlineLearner, Optimism};

use super::ToyTask;

fn ensemble() -> ModelKind {
    let mut p = NnConfig::default().with_hidden(&[12, 12]);
    p.train.max_updates = 300;
    ModelKind::Ensemble {
        members: 3,
        params: Box::new(p),
        prior: 0.0,
    }
}

fn run(
    kind: &ModelKind,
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
    let mut learner = OnlineLearner::new(&task, kind, config).unwrap();
    for _ in 0..episodes {
        learner.run_episode(&mut task, planner).unwrap();
    }
    learner.history().to_vec()
}

#[test]
fn optimistic_learners_execute_actions_only_and_reach_the_optimum() {
    let ddp = DdpPlanner::new(DdpConfig::default()).unwrap();
    let cem = CemPlanner::new(CemConfig::default()).unwrap();
    let runs = [
        (ensemble(), &ddp as &dyn Planner, false),
        (ensemble(), &cem, true),
        (ModelKind::lwr(), &ddp, false),
    ];
    for (kind, planner, mean) in &runs {
        let h = run(kind, *planner, 1.0, *mean, 10);
        for r in &h {
            assert!(r.actions.iter().all(|a| a.len() == 1 && a[0].abs() <= 1.0));
        }
        // The log carries each prediction's epistemic variance: for an ensemble a part
        // of the predicted variance, for LWR beside it.
        let part = matches!(kind, ModelKind::Ensemble { .. });
        for p in h[5].predictions.iter().flatten() {
            let e = p
                .epistemic_variance
                .as_ref()
                .expect("an ensemble and LWR report it");
            assert!(
                e.iter()
                    .zip(&p.variance)
                    .all(|(e, v)| *e >= 0.0 && e.is_finite() && (!part || e <= v))
            );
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
    for kind in [ensemble(), ModelKind::lwr()] {
        let base = run(&kind, &cem, 1.0, true, 6);
        for c in [1e-3, 100.0] {
            let scaled = run(&kind, &cem, c, true, 6);
            for (a, b) in base.iter().zip(&scaled) {
                assert_eq!(a.actions, b.actions, "episode {} at scale {c}", a.episode);
                assert!((b.total_reward - c * a.total_reward).abs() <= 1e-9 * c.max(1.0));
            }
        }
    }
}

/// A time-stepped task `x' = x + 0.2 u + 0.01 sin(37 x)`, reward `−c (x² + 0.1 u²)`.
struct Drift {
    x: f64,
    t: usize,
    bounds: nnddp::task::ActionBounds,
    reward: nnddp::task::QuadraticReward,
}

impl Drift {
    fn new(c: f64) -> Self {
        use nalgebra::dvector;
        Drift {
            x: 0.0,
            t: 0,
            bounds: nnddp::task::ActionBounds::from_pairs(&[(-1.0, 1.0)]).unwrap(),
            reward: nnddp::task::QuadraticReward::target(dvector![0.0, 0.0], &dvector![c, 0.1 * c])
                .unwrap(),
        }
    }
}

impl nnddp::task::StepTask for Drift {
    fn state_dim(&self) -> usize {
        1
    }
    fn action_bounds(&self) -> &nnddp::task::ActionBounds {
        &self.bounds
    }
    fn steps(&self) -> usize {
        15
    }
    fn step_reward(&self) -> &dyn nnddp::task::Reward {
        &self.reward
    }
    fn reset(&mut self, seed: u64) -> nnddp::Result<nalgebra::DVector<f64>> {
        self.x = 0.5 + 0.5 * (seed % 97) as f64 / 97.0;
        self.t = 0;
        Ok(nalgebra::dvector![self.x])
    }
    fn step(&mut self, a: &nalgebra::DVector<f64>) -> nnddp::Result<nnddp::task::Step> {
        self.x += 0.2 * a[0].clamp(-1.0, 1.0) + 0.01 * (37.0 * self.x).sin();
        self.t += 1;
        Ok(nnddp::task::Step {
            state: nalgebra::dvector![self.x],
            done: false,
        })
    }
}

#[test]
fn a_step_task_under_a_receding_horizon_plans_the_same_for_a_scaled_reward() {
    use nnddp::task::Stepwise;
    let cem = CemPlanner::new(CemConfig {
        population: 16,
        max_iterations: 3,
        correlation: 0.5,
        ..CemConfig::default()
    })
    .unwrap();
    let kind = ModelKind::Ensemble {
        members: 3,
        params: Box::new(NnConfig::default().with_hidden(&[8, 8])),
        prior: 1.0,
    };
    let run = |c: f64| {
        let mut task = Stepwise::new(Drift::new(c)).unwrap();
        let config = LearnerConfig {
            seed: 5,
            mean_propagation: true,
            optimism: Some(Optimism::default()),
            ..LearnerConfig::receding_horizon(5)
        };
        let mut learner = OnlineLearner::new(&task, &kind, config).unwrap();
        for _ in 0..4 {
            learner.run_episode(&mut task, &cem).unwrap();
        }
        learner.history().to_vec()
    };
    let (base, scaled) = (run(1.0), run(100.0));
    for (a, b) in base.iter().zip(&scaled) {
        assert_eq!(a.actions, b.actions, "episode {}", a.episode);
        assert!(
            (b.total_reward - 100.0 * a.total_reward).abs()
                <= 1e-9 * 100.0 * a.total_reward.abs().max(1.0)
        );
    }
    // The planned episodes end nearer the origin than the random one.
    let last = |r: &EpisodeRecord| r.states.last().unwrap()[0].abs();
    assert!(
        last(&base[3]) < last(&base[0]),
        "{} vs {}",
        last(&base[3]),
        last(&base[0])
    );
}
