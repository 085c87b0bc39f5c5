//! A task written outside the crates, registered with the lab's runner: its four arms run,
//! resume, and are summarised. The user's code is the block between the markers.

use nnddp_lab::runner::{Arm, Pose, Run, write_outputs};

// --- the user's code: a task, its exact step, and its registration as a study ---
use nnddp::analytic::FnModel;
use nnddp::nalgebra::{DMatrix, DVector};
use nnddp::prelude::*;
use nnddp_lab::runner::{StepStudy, StudyConfig};

/// `v' = 0.9 v + 0.1 a`, `p' = p + 0.1 v'`, rewarded for `p` near 1.
struct Push(DVector<f64>, ActionBounds, QuadraticReward);

impl StepTask for Push {
    fn state_dim(&self) -> usize {
        2
    }
    fn action_bounds(&self) -> &ActionBounds {
        &self.1
    }
    fn steps(&self) -> usize {
        20
    }
    fn step_reward(&self) -> &dyn Reward {
        &self.2
    }
    fn reset(&mut self, seed: u64) -> nnddp::Result<DVector<f64>> {
        self.0 = DVector::from_vec(vec![-0.5 + 0.1 * (seed % 5) as f64, 0.0]);
        Ok(self.0.clone())
    }
    fn step(&mut self, a: &DVector<f64>) -> nnddp::Result<Step> {
        self.0 = exact(&DVector::from_vec(vec![self.0[0], self.0[1], a[0]]));
        Ok(Step {
            state: self.0.clone(),
            done: false,
        })
    }
}

fn exact(xa: &DVector<f64>) -> DVector<f64> {
    let v = 0.9 * xa[1] + 0.1 * xa[2].clamp(-1.0, 1.0);
    DVector::from_vec(vec![xa[0] + 0.1 * v, v])
}

fn study(config: StudyConfig) -> StepStudy<Push> {
    let make = || {
        let (target, weights) = (
            DVector::from_vec(vec![1.0, 0.0, 0.0]),
            DVector::from_vec(vec![1.0, 0.0, 0.01]),
        );
        let reward = QuadraticReward::target(target, &weights).expect("valid weights");
        Push(
            DVector::zeros(2),
            ActionBounds::from_pairs(&[(-1.0, 1.0)]).expect("valid"),
            reward,
        )
    };
    let jacobian =
        |_: &DVector<f64>| DMatrix::from_row_slice(2, 3, &[1.0, 0.09, 0.01, 0.0, 0.9, 0.1]);
    let model = move |_: &Push| FnModel::new(3, 2, exact, jacobian).expect("valid dimensions");
    StepStudy::new("push", make, model, config)
}

// --- end of the user's code (running and summarising it are two calls, in `run`) ---

fn run(
    study: &StepStudy<Push>,
    out: &std::path::Path,
) -> anyhow::Result<(Vec<Run>, serde_json::Value)> {
    let runs = study.run_all(out)?;
    let pose = Pose::FIRST_COMPONENT;
    let summary = write_outputs(out, "push", &runs, study.config.late.clone(), pose)?;
    Ok((runs, summary))
}

#[test]
fn a_users_task_runs_its_four_arms_resumes_and_is_summarised() {
    let out = std::env::temp_dir().join(format!("nnddp_runner_{}", std::process::id()));
    let mut config = StudyConfig {
        episodes: 3,
        seeds: vec![1],
        late: 1..3,
        ..StudyConfig::default()
    };
    config.nn = config.nn.with_hidden(&[16, 16]);
    config.nn.train.max_updates = 300;
    config.learner.horizon = Some(8);
    let study = study(config);
    let (runs, summary) = run(&study, &out).unwrap();
    let arms: Vec<&str> = runs.iter().map(|r| r.arm).collect();
    assert_eq!(arms, Arm::ALL.map(Arm::as_str));
    assert!(runs.iter().all(|r| r.records.len() == 3 && r.seed == 1));
    let late = |arm: &str| -> f64 {
        let r = runs.iter().find(|r| r.arm == arm).unwrap();
        r.records[1..].iter().map(|e| e.total_reward).sum::<f64>()
    };
    assert!(
        late("true") > late("random") + 1.0,
        "{} vs {}",
        late("true"),
        late("random")
    );
    assert!(
        late("nn") > late("random"),
        "{} vs {}",
        late("nn"),
        late("random")
    );
    for arm in Arm::ALL {
        // The task reports no cost of its own: the summary's is minus the return.
        let cost = summary["arms"][arm.as_str()]["mean_cost"].as_f64();
        let expected = -late(arm.as_str()) / 2.0;
        assert!((cost.unwrap() - expected).abs() < 1e-12, "{summary}");
    }
    assert!(out.join("summary.json").exists() && out.join("nn/seed_1/episodes.jsonl").exists());
    let (again, _) = run(&study, &out).unwrap();
    for (a, b) in runs.iter().zip(&again) {
        assert_eq!(
            a.records, b.records,
            "{} resumes to the same episodes",
            a.arm
        );
    }
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn trials_run_one_at_a_time_merge_into_the_study_that_runs_them_all() {
    let base = std::env::temp_dir().join(format!("nnddp_runner_trials_{}", std::process::id()));
    let (apart, whole) = (base.join("apart"), base.join("whole"));
    let config = StudyConfig {
        episodes: 2,
        seeds: vec![1, 2],
        late: 1..2,
        arms: vec![Arm::Lwr, Arm::True],
        ..StudyConfig::default()
    };
    let study = study(config);
    let jobs = study.jobs();
    assert_eq!(
        jobs,
        [(Arm::Lwr, 1), (Arm::Lwr, 2), (Arm::True, 1), (Arm::True, 2)]
    );
    assert!(study.run_trial(4, &apart).is_err(), "there are 4 trials");
    let mut one_by_one = Vec::new();
    for k in 0..jobs.len() {
        if k == 3 {
            let unfinished = study.collect(&apart).unwrap_err().to_string();
            assert!(unfinished.contains("trial 3"), "{unfinished}");
        }
        one_by_one.push(study.run_trial(k, &apart).unwrap());
    }
    let merged = study.collect(&apart).unwrap();
    let all = study.run_all(&whole).unwrap();
    for ((a, m), w) in one_by_one.iter().zip(&merged).zip(&all) {
        assert_eq!((a.arm, a.seed), (m.arm, m.seed));
        assert_eq!(a.records, m.records, "{} seed {} reads back", a.arm, a.seed);
        let returns =
            |r: &Run| -> Vec<u64> { r.records.iter().map(|e| e.total_reward.to_bits()).collect() };
        assert_eq!(
            returns(m),
            returns(w),
            "{} seed {} as in one run",
            m.arm,
            m.seed
        );
    }
    // A merge with other settings refuses the logs rather than mixing them.
    let other = self::study(StudyConfig {
        episodes: 2,
        seeds: vec![1, 2],
        late: 1..2,
        arms: vec![Arm::Lwr, Arm::True],
        learner: LearnerConfig {
            horizon: Some(7),
            ..LearnerConfig::receding_horizon(20)
        },
        ..StudyConfig::default()
    });
    let refused = other.collect(&apart).unwrap_err().to_string();
    assert!(refused.contains("another setup"), "{refused}");
    std::fs::remove_dir_all(&base).unwrap();
}

// --- the user's code: a decomposed task of two pushes, its exact models, its study ---
use nnddp::analytic::LinearModel;
use nnddp::rl::FixedModel;
use nnddp_lab::runner::Study;

/// Two stages, each `x' = x + 0.5 a`; the reward is `−(x_2 − 0.8)²` on the last state.
struct TwoPushes(f64, Vec<usize>, Vec<ActionBounds>, QuadraticReward);

impl DecomposedTask for TwoPushes {
    fn state_dims(&self) -> &[usize] {
        &self.1
    }
    fn action_bounds(&self) -> &[ActionBounds] {
        &self.2
    }
    fn reward(&self, k: usize) -> Option<&dyn Reward> {
        (k == 2).then_some(&self.3 as &dyn Reward)
    }
    fn reset(&mut self, seed: u64) -> nnddp::Result<DVector<f64>> {
        self.0 = -0.2 + 0.05 * (seed % 3) as f64;
        Ok(DVector::from_vec(vec![self.0]))
    }
    fn execute(&mut self, a: &DVector<f64>) -> nnddp::Result<DVector<f64>> {
        self.0 += 0.5 * a[0];
        Ok(DVector::from_vec(vec![self.0]))
    }
}

fn two_pushes(config: StudyConfig) -> Study<TwoPushes> {
    let make = || -> anyhow::Result<TwoPushes> {
        let target = DVector::from_vec(vec![0.8]);
        let reward = QuadraticReward::target(target, &DVector::from_vec(vec![1.0]))?;
        let bounds = ActionBounds::from_pairs(&[(-1.0, 1.0)])?;
        Ok(TwoPushes(
            0.0,
            vec![1, 1, 1],
            vec![bounds.clone(), bounds],
            reward,
        ))
    };
    let exact = |_: &TwoPushes| {
        let push = LinearModel::new(
            DMatrix::from_row_slice(1, 2, &[1.0, 0.5]),
            DVector::zeros(1),
        );
        let push = push.expect("valid dimensions");
        vec![
            OnlineModel::new(FixedModel::new(push.clone())),
            OnlineModel::new(FixedModel::new(push)),
        ]
    };
    Study::decomposed("two_pushes", make, exact, config)
}

// --- end of the user's code ---

#[test]
fn a_users_decomposed_task_runs_its_four_arms_and_reports_its_cost() {
    let out = std::env::temp_dir().join(format!("nnddp_runner_decomposed_{}", std::process::id()));
    let mut config = StudyConfig {
        episodes: 6,
        seeds: vec![0, 1],
        late: 3..6,
        ..StudyConfig::decomposed()
    };
    config.nn = config.nn.with_hidden(&[16, 16]);
    config.nn.train.max_updates = 300;
    let study = two_pushes(config);
    let runs = study.run_all(&out).unwrap();
    assert_eq!(runs.len(), 8);
    let summary = write_outputs(&out, "two_pushes", &runs, 3..6, Pose::FIRST_COMPONENT).unwrap();
    let mean_cost = |arm: &str| summary["arms"][arm]["mean_cost"].as_f64().unwrap();
    // The cost is minus the return, as the task reports no cost of its own.
    let late_return: Vec<f64> = runs
        .iter()
        .filter(|r| r.arm == "true")
        .flat_map(|r| r.records[3..6].iter().map(|e| e.total_reward))
        .collect();
    let expected = -late_return.iter().sum::<f64>() / late_return.len() as f64;
    assert!((mean_cost("true") - expected).abs() < 1e-12, "{summary}");
    // The planner on the exact models reaches the target; random pushes do not.
    assert!(mean_cost("true") < 1e-3, "{summary}");
    assert!(mean_cost("random") > 10.0 * mean_cost("true"), "{summary}");
    for arm in ["nn", "lwr"] {
        assert!(mean_cost(arm) < mean_cost("random"), "{arm}: {summary}");
    }
    std::fs::remove_dir_all(&out).unwrap();
}
