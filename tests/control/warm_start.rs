//! The receding-horizon warm start through the previous plan's feedback law
//! (`WarmStart::Feedback`): on a pendulum planned with a mismatched model
//! (mass 1.3 against the task's 1.0; a torque limit the plans do not reach), every re-plan is seeded with the law rolled out from
//! the state reached, and without the setting with the actions shifted open-loop; the two
//! differ because the states differ from the predictions.

use std::sync::Mutex;

use nnddp::control::{Pendulum, PendulumConfig};
use nnddp::ddp::{Chain, Criterion, IlqrConfig, IlqrPlanner, Plan, PlanRequest, Planner};
use nnddp::rl::{FixedModel, LearnerConfig, OnlineLearner, OnlineModel, WarmStart};
use nnddp::task::Stepwise;

/// iLQR that checks each request's first guess against the previous plan: the law's
/// rollout from the request's state and the open-loop shift, both computed here.
struct Checking {
    inner: IlqrPlanner,
    previous: Mutex<Option<Plan>>,
    /// Per re-plan: (first guess equals the law's rollout, equals the open-loop shift,
    /// largest difference between the two).
    seen: Mutex<Vec<(bool, bool, f64)>>,
}

impl Planner for Checking {
    fn name(&self) -> &'static str {
        "checking"
    }

    fn criterion(&self) -> Criterion {
        Criterion::Sum
    }

    fn plan(&self, chain: &Chain<'_>, request: &PlanRequest) -> nnddp::Result<Plan> {
        if let Some(prev) = self.previous.lock().unwrap().as_ref() {
            let law = prev.feedback.as_ref().expect("iLQR gives a law");
            let rolled = law.roll_out(chain, request.stage, &request.state, &prev.actions, 1)?;
            let mut open = prev.actions[1..].to_vec();
            open.push(prev.actions[prev.actions.len() - 1].clone());
            let first = &request.guesses[0];
            let gap = rolled
                .iter()
                .zip(&open)
                .map(|(a, b)| (a - b).amax())
                .fold(0.0, f64::max);
            self.seen
                .lock()
                .unwrap()
                .push((first == &rolled, first == &open, gap));
        }
        let plan = self.inner.plan(chain, request)?;
        *self.previous.lock().unwrap() = Some(plan.clone());
        Ok(plan)
    }
}

fn seen_in_one_episode(feedback_warm_start: bool) -> Vec<(bool, bool, f64)> {
    let config = PendulumConfig {
        steps: 12,
        max_torque: 20.0, // the plans stay inside it: no control clamped, no gain zeroed
        ..PendulumConfig::default()
    };
    let mut task = Stepwise::new(Pendulum::new(config).unwrap()).unwrap();
    let wrong = Pendulum::new(PendulumConfig {
        mass: 1.3,
        ..config
    })
    .unwrap();
    let models = vec![OnlineModel::new(FixedModel::new(wrong.true_model()))];
    let learner_config = LearnerConfig {
        seed: 4,
        predict_change: false,
        calibration: None,
        warm_start: if feedback_warm_start {
            WarmStart::Feedback
        } else {
            WarmStart::Shifted
        },
        random_episodes: 0,
        ..LearnerConfig::receding_horizon(6)
    };
    let mut learner = OnlineLearner::with_models(&task, models, learner_config).unwrap();
    let planner = Checking {
        inner: IlqrPlanner::new(IlqrConfig {
            initial_guesses: 1,
            feedback_law: true,
            ..IlqrConfig::default()
        })
        .unwrap(),
        previous: Mutex::new(None),
        seen: Mutex::new(Vec::new()),
    };
    learner.run_episode(&mut task, &planner).unwrap();
    planner.seen.into_inner().unwrap()
}

#[test]
fn re_plans_start_from_the_feedback_law_when_asked_and_open_loop_otherwise() {
    let with_law = seen_in_one_episode(true);
    assert_eq!(with_law.len(), 11);
    assert!(with_law.iter().all(|s| s.0), "{with_law:?}");
    // The mismatch makes the two seeds differ: the setting changes something.
    assert!(with_law.iter().any(|s| !s.1 && s.2 > 1e-3), "{with_law:?}");
    let open_loop = seen_in_one_episode(false);
    assert_eq!(open_loop.len(), 11);
    assert!(open_loop.iter().all(|s| s.1), "{open_loop:?}");
}

/// A warm start is one of three, so a feedback roll-out without a warm start cannot be
/// asked for; settings saved with the old `true`/`false` still load.
#[test]
fn warm_starts_are_one_setting_and_old_flags_still_load() {
    let config = LearnerConfig::receding_horizon(6);
    assert_eq!(config.warm_start, WarmStart::Shifted);
    let mut json = serde_json::to_value(config).unwrap();
    assert_eq!(json["warm_start"], "Shifted");
    for (old, new) in [(true, WarmStart::Shifted), (false, WarmStart::Off)] {
        json["warm_start"] = old.into();
        let back: LearnerConfig = serde_json::from_value(json.clone()).unwrap();
        assert_eq!(back.warm_start, new);
    }
    json["warm_start"] = "Feedback".into();
    let back: LearnerConfig = serde_json::from_value(json.clone()).unwrap();
    assert_eq!(back.warm_start, WarmStart::Feedback);
    json["warm_start"] = "Sideways".into();
    assert!(serde_json::from_value::<LearnerConfig>(json).is_err());
}
