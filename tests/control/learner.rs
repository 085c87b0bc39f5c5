//! Time-stepped tasks in the on-line loop: stage rewards in the chain, state-change
//! models, a model shared by every step with calibration, checkpoints and exact resume,
//! and an episode whose fit fails leaving the learner as it was.

use nalgebra::{DMatrix, DVector, dmatrix, dvector};
use nnddp::analytic::LinearModel;
use nnddp::control::{Pendulum, PendulumConfig};
use nnddp::ddp::{Chain, Criterion, DdpConfig, DdpPlanner, Process};
use nnddp::lwr::LwrConfig;
use nnddp::nn::NnConfig;
use nnddp::rl::{LearnerConfig, ModelKind, OnlineLearner, OnlineModel, Trial, TrialConfig};
use nnddp::task::{ActionBounds, DecomposedTask, QuadraticReward, Reward, Stepwise};
use nnddp::{Error, FitReport, Gaussian, LearningModel, Prediction, ProcessModel, StateChange};

#[test]
fn stage_rewards_enter_the_value_and_its_exact_gradient() {
    // x' = A [x; a] + b with noise, 2-D state, 1-D action, three stages.
    let a = dmatrix![0.9, 0.2, 0.5; -0.1, 1.1, -0.3];
    let model =
        LinearModel::with_noise(a, dvector![0.1, -0.2], DMatrix::identity(2, 2) * 0.01).unwrap();
    let bounds = ActionBounds::from_pairs(&[(-2.0, 2.0)]).unwrap();
    let stage = QuadraticReward::new(
        0.3,
        dvector![0.2, -0.1, 0.4],
        dvector![0.5, -0.5, 0.1],
        DMatrix::from_diagonal(&dvector![1.0, 0.5, 0.2]),
    )
    .unwrap();
    let terminal = QuadraticReward::target(dvector![1.0, 0.0], &dvector![2.0, 1.0]).unwrap();
    let p = Process {
        model: &model,
        bounds: &bounds,
    };
    let mut chain = Chain::from_processes(vec![p, p, p])
        .unwrap()
        .with_reward(3, &terminal)
        .unwrap();
    for k in 0..3 {
        chain = chain.with_stage_reward(k, &stage).unwrap();
    }
    assert!(chain.clone().with_stage_reward(3, &stage).is_err());
    assert!(chain.clone().with_stage_reward(0, &terminal).is_err());
    let x0 = Gaussian::new(dvector![0.2, -0.4], DMatrix::identity(2, 2) * 0.04).unwrap();
    let actions = vec![dvector![0.3], dvector![-0.7], dvector![1.1]];
    let roll = chain.rollout(0, &x0, &actions, true).unwrap();
    // The value counts the stage rewards on [x_k; a_k], the start stage's included.
    let stage_sum: f64 = (0..3)
        .map(|k| {
            let m = roll.states()[k].mean();
            stage.value(&dvector![m[0], m[1], actions[k][0]]).unwrap()
        })
        .sum();
    let terminal_value = terminal.value(roll.states()[3].mean()).unwrap();
    let value = chain.value(Criterion::Sum, &roll);
    assert!((value - stage_sum - terminal_value).abs() < 1e-12);
    // The linear model's means do not depend on the covariances: for every criterion the
    // mean-path gradient is checked against differences with the covariances frozen.
    let covs: Vec<DMatrix<f64>> = roll.states()[1..].iter().map(|s| s.cov().clone()).collect();
    for criterion in [
        Criterion::Sum,
        Criterion::ESum,
        Criterion::Lcb { kappa: 1.0 },
    ] {
        let g = chain.gradient(criterion, &roll, None).unwrap();
        for k in 0..3 {
            let at = |v: f64| {
                let mut a = actions.clone();
                a[k][0] = v;
                let r = chain.rollout_with_covariances(0, &x0, &a, &covs).unwrap();
                chain.value(criterion, &r)
            };
            let h = 1e-6;
            let fd = (at(actions[k][0] + h) - at(actions[k][0] - h)) / (2.0 * h);
            assert!(
                (g[k][0] - fd).abs() < 1e-6 * fd.abs().max(1.0),
                "{criterion:?} {k}: {} vs {fd}",
                g[k][0]
            );
        }
    }
}

#[test]
fn state_change_of_a_linear_model_is_exact() {
    // Δ = A [x; a] + b + ξ; x' = x + Δ is linear with (I + A_x) and A_a.
    let a = dmatrix![0.1, -0.2, 0.3; 0.05, 0.2, -0.4];
    let q = DMatrix::identity(2, 2) * 0.02;
    let inner = LinearModel::with_noise(a.clone(), dvector![0.1, 0.0], q.clone()).unwrap();
    let model = StateChange::new(inner).unwrap();
    let cov = dmatrix![0.3, 0.1, 0.0; 0.1, 0.2, 0.0; 0.0, 0.0, 0.0];
    let x = Gaussian::new(dvector![0.5, -1.0, 0.7], cov.clone()).unwrap();
    let p = model.predict(&x, true).unwrap();
    let mut full = a.clone();
    full[(0, 0)] += 1.0;
    full[(1, 1)] += 1.0;
    let mean = &full * x.mean() + dvector![0.1, 0.0];
    let exact_cov = &full * &cov * full.transpose() + q;
    assert!((&p.mean - mean).amax() < 1e-12);
    assert!((&p.cov - exact_cov).amax() < 1e-12);
    assert!((p.jacobian.unwrap() - full).amax() < 1e-12);
    assert!(StateChange::new(LinearModel::new(dmatrix![1.0, 1.0], dvector![0.0]).unwrap()).is_ok());
    assert!(
        StateChange::new(LinearModel::new(DMatrix::zeros(3, 2), DVector::zeros(3)).unwrap())
            .is_err()
    );
}

fn short_pendulum() -> Stepwise<Pendulum> {
    let config = PendulumConfig {
        steps: 25,
        ..PendulumConfig::default()
    };
    Stepwise::new(Pendulum::new(config).unwrap()).unwrap()
}

fn small_nn() -> ModelKind {
    ModelKind::Nn(Box::new(NnConfig::default().with_hidden(&[16, 16])))
}

fn planner() -> DdpPlanner {
    DdpPlanner::new(DdpConfig {
        max_iterations: 3,
        ..DdpConfig::plain()
    })
    .unwrap()
}

fn rh_config(seed: u64) -> LearnerConfig {
    LearnerConfig {
        seed,
        replan_every: 2,
        ..LearnerConfig::receding_horizon(6)
    }
}

#[test]
fn one_model_learns_every_step_and_calibrates() {
    let mut task = short_pendulum();
    let mut learner = OnlineLearner::new(&task, &small_nn(), rh_config(3)).unwrap();
    assert_eq!(learner.models().len(), 1);
    assert_eq!(learner.processes_of(0).len(), 25);
    assert_eq!(learner.model_of(24), Some(0));
    let planner = planner();
    for e in 0..3 {
        let r = learner.run_episode(&mut task, &planner).unwrap();
        assert_eq!(r.fits.len(), 1, "one fit per episode");
        assert_eq!(r.stage_rewards.len(), 25);
        let cost = r.outcome("cost").unwrap();
        assert!(
            (r.total_reward + cost).abs() < 1e-9,
            "the return is minus Gymnasium's cost"
        );
        // Re-planned every second step, the plan's next action executed in between.
        if e > 0 {
            assert_eq!(r.plans.iter().filter(|p| p.is_some()).count(), 13);
        }
    }
    assert_eq!(learner.models()[0].num_samples(), 75);
    // 50 predicted steps of 3 dimensions: enough for the calibration to set a scale.
    let scale = learner.models()[0].noise_scale();
    let expected = nnddp::rl::Calibration::default()
        .noise_scale_of(learner.history(), &learner.processes_of(0));
    assert!(
        scale != 1.0 && scale == expected,
        "{scale} against {expected}"
    );
    assert!(learner.history()[2].predictions.iter().all(|p| p.is_some()));
}

fn trial_run(dir: &std::path::Path, episodes: usize) -> (OnlineLearner, nnddp::rl::TrialReport) {
    let mut task = short_pendulum();
    let mut learner = OnlineLearner::new(&task, &small_nn(), rh_config(5)).unwrap();
    let trial = Trial::open(dir, &serde_json::json!({ "pendulum": 25 })).unwrap();
    let options = TrialConfig {
        episodes,
        checkpoint_every: 2,
    };
    let report = trial
        .run(&mut learner, &mut task, &planner(), options, &mut |_| {})
        .unwrap();
    (learner, report)
}

#[test]
fn a_step_task_resumes_from_a_killed_trial_as_if_never_interrupted() {
    let base = std::env::temp_dir().join(format!("nnddp-control-{}", std::process::id()));
    let (a, b) = (base.join("straight"), base.join("interrupted"));
    let _ = std::fs::remove_dir_all(&base);
    let (straight, _) = trial_run(&a, 4);
    // Killed after episode 3 was logged but before its checkpoint.
    drop(trial_run(&b, 2));
    super::user_model::append_episode(&a, &b, 2);
    let (resumed, report) = trial_run(&b, 4);
    // The shared model came back from the checkpoint (50 samples for 2 episodes of 25).
    assert_eq!(
        (report.from_checkpoint, report.replayed),
        (2, 1),
        "{report:?}"
    );
    let strip =
        |r: &nnddp::rl::EpisodeRecord| (r.states.clone(), r.actions.clone(), r.total_reward);
    let (x, y): (Vec<_>, Vec<_>) = (
        straight.history().iter().map(strip).collect(),
        resumed.history().iter().map(strip).collect(),
    );
    assert_eq!(x, y);
    let probe = Gaussian::point(dvector![0.3, 0.9, 1.0, 0.5]).unwrap();
    let (p, q) = (
        straight.models()[0].predict(&probe, true).unwrap(),
        resumed.models()[0].predict(&probe, true).unwrap(),
    );
    assert_eq!(p, q);
    let _ = std::fs::remove_dir_all(&base);
}

/// `x1 = x0 + a0`, `x2 = x1 + a1`, reward `−x2²`.
struct TwoStage {
    dims: Vec<usize>,
    bounds: Vec<ActionBounds>,
    reward: QuadraticReward,
    x: f64,
}

impl TwoStage {
    fn new() -> Self {
        let b = ActionBounds::from_pairs(&[(-1.0, 1.0)]).unwrap();
        TwoStage {
            dims: vec![1, 1, 1],
            bounds: vec![b.clone(), b],
            reward: QuadraticReward::target(dvector![0.0], &dvector![1.0]).unwrap(),
            x: 0.0,
        }
    }
}

impl DecomposedTask for TwoStage {
    fn state_dims(&self) -> &[usize] {
        &self.dims
    }
    fn action_bounds(&self) -> &[ActionBounds] {
        &self.bounds
    }
    fn reward(&self, k: usize) -> Option<&dyn Reward> {
        (k == 2).then_some(&self.reward as &dyn Reward)
    }
    fn reset(&mut self, seed: u64) -> nnddp::Result<DVector<f64>> {
        self.x = 0.5 + (seed % 7) as f64 * 0.01;
        Ok(dvector![self.x])
    }
    fn execute(&mut self, a: &DVector<f64>) -> nnddp::Result<DVector<f64>> {
        self.x += a[0];
        Ok(dvector![self.x])
    }
}

/// A model whose fourth fit fails.
struct FailsFourthFit(LinearModel, usize);

impl ProcessModel for FailsFourthFit {
    fn input_dim(&self) -> usize {
        2
    }
    fn output_dim(&self) -> usize {
        1
    }
    fn can_predict(&self) -> bool {
        true
    }
    fn predict(&self, x: &Gaussian, j: bool) -> nnddp::Result<Prediction> {
        self.0.predict(x, j)
    }
}

impl nnddp::rl::OnlineCapabilities for FailsFourthFit {}

impl LearningModel for FailsFourthFit {
    fn add_sample(&mut self, _: &DVector<f64>, _: &DVector<f64>) -> nnddp::Result<()> {
        Ok(())
    }
    fn fit(&mut self) -> nnddp::Result<FitReport> {
        self.1 += 1;
        if self.1 == 4 {
            return Err(Error::invalid("fit", "injected failure"));
        }
        nnddp::rl::FixedModel::new(self.0.clone()).fit()
    }
    fn num_samples(&self) -> usize {
        0
    }
}

#[test]
fn an_episode_whose_fit_fails_changes_nothing() {
    let task = TwoStage::new();
    let lwr = OnlineModel::new(nnddp::lwr::Lwr::new(2, 1, LwrConfig::default()).unwrap());
    let linear = LinearModel::new(dmatrix![1.0, 1.0], dvector![0.0]).unwrap();
    let failing = OnlineModel::new(FailsFourthFit(linear, 0));
    let config = LearnerConfig {
        random_episodes: 5,
        ..LearnerConfig::default()
    };
    let mut learner = OnlineLearner::with_models(&task, vec![lwr, failing], config).unwrap();
    let mut task = task;
    let planner = planner();
    for _ in 0..3 {
        learner.run_episode(&mut task, &planner).unwrap();
    }
    let before = learner.models()[0].try_clone().unwrap();
    assert!(before.can_predict());
    let err = learner.run_episode(&mut task, &planner).unwrap_err();
    assert!(err.to_string().contains("injected failure"), "{err}");
    assert_eq!(learner.history().len(), 3);
    assert_eq!(
        learner.models()[0].num_samples(),
        3,
        "model 0's sample was taken back"
    );
    let probe = Gaussian::point(dvector![0.4, 0.1]).unwrap();
    assert_eq!(
        learner.models()[0].predict(&probe, true).unwrap(),
        before.predict(&probe, true).unwrap()
    );
    // The next episode runs as episode 3 (the failed one is not counted).
    assert_eq!(learner.run_episode(&mut task, &planner).unwrap().episode, 3);
}

#[test]
fn refits_within_an_episode_are_replayed_exactly() {
    let config = LearnerConfig {
        refit_every: Some(10),
        ..rh_config(4)
    };
    let mut task = short_pendulum();
    let mut learner = OnlineLearner::new(&task, &small_nn(), config).unwrap();
    let planner = planner();
    for _ in 0..3 {
        let r = learner.run_episode(&mut task, &planner).unwrap();
        // 25 steps: fits after steps 10, 20 and 25.
        assert_eq!(r.fits.len(), 3);
        assert_eq!(
            r.fits.iter().map(|f| f.samples).collect::<Vec<_>>()[2] % 25,
            0
        );
    }
    let mut again = OnlineLearner::new(&task, &small_nn(), config).unwrap();
    again.restore(learner.history(), None).unwrap();
    let probe = Gaussian::point(dvector![0.3, 0.9, 1.0, 0.5]).unwrap();
    assert_eq!(
        learner.models()[0].predict(&probe, true).unwrap(),
        again.models()[0].predict(&probe, true).unwrap()
    );
    // The models learnt during the episode: the second half of episode 1 was predicted by
    // a model that had seen its first 10 steps.
    let r = &learner.history()[1];
    assert_eq!(r.fits[0].samples, 35);
    assert!(
        LearnerConfig {
            refit_every: Some(0),
            ..config
        }
        .validate()
        .is_err()
    );
}
