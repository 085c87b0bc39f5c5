//! A task of one's own, learned on-line and controlled: a point mass pushed to `p = 1`.
//! `cargo run --release --example quickstart -- --out out/quickstart`.

use nnddp::plot::{BLUE_, Panel, Series, draw_panels, padded_range, prepare_output};
use nnddp::prelude::*;

/// `v' = 0.9 v + 0.1 a`, `p' = p + 0.1 v'`; reward `−(p − 1)² − 0.01 a²` on `[p, v, a]`.
struct PointMass {
    x: DVector<f64>,
    bounds: ActionBounds,
    reward: QuadraticReward,
}

impl StepTask for PointMass {
    fn state_dim(&self) -> usize {
        2
    }
    fn action_bounds(&self) -> &ActionBounds {
        &self.bounds
    }
    fn steps(&self) -> usize {
        40
    }
    fn step_reward(&self) -> &dyn Reward {
        &self.reward
    }
    fn reset(&mut self, seed: u64) -> nnddp::Result<DVector<f64>> {
        self.x = DVector::from_vec(vec![-0.5 + 0.1 * (seed % 5) as f64, 0.0]);
        Ok(self.x.clone())
    }
    fn step(&mut self, a: &DVector<f64>) -> nnddp::Result<Step> {
        let v = 0.9 * self.x[1] + 0.1 * a[0].clamp(-1.0, 1.0);
        self.x = DVector::from_vec(vec![self.x[0] + 0.1 * v, v]);
        Ok(Step {
            state: self.x.clone(),
            done: false,
        })
    }
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let out = args
        .iter()
        .position(|a| a == "--out")
        .and_then(|i| args.get(i + 1));
    let out = prepare_output(std::path::Path::new(out.map_or("out/quickstart", |s| s)))?;
    let (bounds, target) = (
        ActionBounds::from_pairs(&[(-1.0, 1.0)])?,
        DVector::from_vec(vec![1.0, 0.0, 0.0]),
    );
    let reward = QuadraticReward::target(target, &DVector::from_vec(vec![1.0, 0.0, 0.01]))?;
    let mut task = Stepwise::new(PointMass {
        x: DVector::zeros(2),
        bounds,
        reward,
    })?;
    let config = LearnerConfig {
        mean_propagation: true,
        ..LearnerConfig::receding_horizon(15)
    };
    let mut learner = OnlineLearner::new(&task, &ModelKind::nn(), config)?;
    let planner = DdpPlanner::default();
    let returns: Vec<f64> = (0..8)
        .map(|_| Ok(learner.run_episode(&mut task, &planner)?.total_reward))
        .collect::<nnddp::Result<_>>()?;
    let points: Vec<(f64, f64)> = returns
        .iter()
        .enumerate()
        .map(|(e, r)| (e as f64, *r))
        .collect();
    let series = vec![Series::Line {
        points,
        color: BLUE_,
        label: "return".into(),
    }];
    let panel = Panel {
        title: "quickstart".into(),
        x_label: "episode".into(),
        y_label: "return".into(),
        x_range: (0.0, 7.0),
        y_range: padded_range(returns.clone()),
        series,
    };
    draw_panels(&out.join("returns.png"), 640, 360, &[panel])?;
    let rows: Vec<Vec<f64>> = returns
        .iter()
        .enumerate()
        .map(|(e, r)| vec![e as f64, *r])
        .collect();
    nnddp::fsio::write_csv(&out.join("returns.csv"), &["episode", "return"], &rows)?;
    println!(
        "{}",
        serde_json::json!({"example": "quickstart", "returns": returns, "out": out})
    );
    Ok(())
}
