//! A planner-only reward (`StepTask::planning_step_reward`) steers the plans while the
//! log and the return count the task's own reward.

use nalgebra::{DVector, dmatrix, dvector};
use nnddp::analytic::LinearModel;
use nnddp::ddp::{DdpConfig, DdpPlanner};
use nnddp::rl::{FixedModel, LearnerConfig, OnlineLearner, OnlineModel};
use nnddp::task::{ActionBounds, QuadraticReward, Reward, Step, StepTask, Stepwise};

/// `x' = x + 0.2 u` from `x = 1`; the task's reward `−x² − 0.1 u²`, and, when `shaped`,
/// a planner's reward that pulls to `x = 0.5` instead.
struct Pull {
    x: f64,
    bounds: ActionBounds,
    own: QuadraticReward,
    planner: Option<QuadraticReward>,
}

impl Pull {
    fn new(shaped: bool) -> Self {
        let weights = dvector![1.0, 0.1];
        Pull {
            x: 1.0,
            bounds: ActionBounds::from_pairs(&[(-1.0, 1.0)]).unwrap(),
            own: QuadraticReward::target(dvector![0.0, 0.0], &weights).unwrap(),
            planner: shaped.then(|| QuadraticReward::target(dvector![0.5, 0.0], &weights).unwrap()),
        }
    }
}

impl StepTask for Pull {
    fn state_dim(&self) -> usize {
        1
    }
    fn action_bounds(&self) -> &ActionBounds {
        &self.bounds
    }
    fn steps(&self) -> usize {
        25
    }
    fn step_reward(&self) -> &dyn Reward {
        &self.own
    }
    fn planning_step_reward(&self) -> &dyn Reward {
        self.planner
            .as_ref()
            .map_or(&self.own as &dyn Reward, |r| r)
    }
    fn reset(&mut self, _seed: u64) -> nnddp::Result<DVector<f64>> {
        self.x = 1.0;
        Ok(dvector![self.x])
    }
    fn step(&mut self, a: &DVector<f64>) -> nnddp::Result<Step> {
        self.x += 0.2 * a[0];
        Ok(Step {
            state: dvector![self.x],
            done: false,
        })
    }
}

fn run(shaped: bool) -> nnddp::rl::EpisodeRecord {
    let mut task = Stepwise::new(Pull::new(shaped)).unwrap();
    let exact = LinearModel::new(dmatrix![1.0, 0.2], dvector![0.0]).unwrap();
    let config = LearnerConfig {
        random_episodes: 0,
        predict_change: false,
        project_angles: false,
        calibration: None,
        ..LearnerConfig::receding_horizon(8)
    };
    let models = vec![OnlineModel::new(FixedModel::new(exact))];
    let mut learner = OnlineLearner::with_models(&task, models, config).unwrap();
    let planner = DdpPlanner::new(DdpConfig::plain()).unwrap();
    learner.run_episode(&mut task, &planner).unwrap()
}

#[test]
fn the_planner_follows_its_own_reward_and_the_log_counts_the_tasks() {
    let (plain, shaped) = (run(false), run(true));
    let last = |r: &nnddp::rl::EpisodeRecord| r.states.last().unwrap()[0];
    assert!(last(&plain).abs() < 0.05, "plain ends at {}", last(&plain));
    assert!(
        (last(&shaped) - 0.5).abs() < 0.05,
        "shaped ends at {}",
        last(&shaped)
    );
    for r in [&plain, &shaped] {
        // The return is the task's own reward along what was executed.
        let own: f64 = r
            .states
            .iter()
            .zip(&r.actions)
            .map(|(x, a)| -(x[0] * x[0]) - 0.1 * a[0] * a[0])
            .sum();
        assert!(
            (r.total_reward - own).abs() < 1e-9,
            "{} against {own}",
            r.total_reward
        );
    }
    assert!(shaped.total_reward < plain.total_reward);
}
