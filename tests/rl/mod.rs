//! The on-line loop end to end: learning beats random actions on an analytic task, the
//! models' prediction error falls with data, logs round-trip, resuming equals running on,
//! a log is never resumed under another setup, and the loop drives the pouring simulation.

use nalgebra::DVector;
use nnddp::Error;
#[cfg(feature = "sim")]
use nnddp::ProcessModel;
use nnddp::ddp::{CemConfig, CemPlanner, DdpConfig, DdpPlanner, Planner};
use nnddp::nn::NnConfig;
#[cfg(feature = "sim")]
use nnddp::pour::{PourConfig, PourTask};
use nnddp::rl::{EpisodeLog, EpisodeRecord, LearnerConfig, ModelKind, OnlineLearner, Timings};
use nnddp::task::DecomposedTask;
use nnddp::task::{ActionBounds, QuadraticReward, Reward};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

/// x0 ~ U[−1, 1]; x1 = x0 + a0 + ε; x2 = x1 + 0.5 a1 + ε (ε ~ U[±0.02]);
/// R1 = −x1², R2 = −4 (x2 − 0.3)². The best actions score about 0, random ones far less.
pub struct ToyTask {
    bounds: Vec<ActionBounds>,
    r1: QuadraticReward,
    r2: QuadraticReward,
    x: f64,
    stage: usize,
    rng: Xoshiro256PlusPlus,
}

impl ToyTask {
    pub fn new() -> Self {
        Self::scaled(1.0)
    }

    /// The task with both rewards multiplied by `c > 0`.
    fn scaled(c: f64) -> Self {
        ToyTask {
            bounds: vec![
                ActionBounds::from_pairs(&[(-1.0, 1.0)]).unwrap(),
                ActionBounds::from_pairs(&[(-1.0, 1.0)]).unwrap(),
            ],
            r1: QuadraticReward::target(
                DVector::from_element(1, 0.0),
                &DVector::from_element(1, c),
            )
            .unwrap(),
            r2: QuadraticReward::target(
                DVector::from_element(1, 0.3),
                &DVector::from_element(1, 4.0 * c),
            )
            .unwrap(),
            x: 0.0,
            stage: 0,
            rng: Xoshiro256PlusPlus::seed_from_u64(0),
        }
    }
}

impl DecomposedTask for ToyTask {
    fn state_dims(&self) -> &[usize] {
        &[1, 1, 1]
    }
    fn action_bounds(&self) -> &[ActionBounds] {
        &self.bounds
    }
    fn reward(&self, k: usize) -> Option<&dyn Reward> {
        match k {
            1 => Some(&self.r1),
            2 => Some(&self.r2),
            _ => None,
        }
    }
    fn reset(&mut self, seed: u64) -> nnddp::Result<DVector<f64>> {
        self.rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        self.x = self.rng.random_range(-1.0..1.0);
        self.stage = 0;
        Ok(DVector::from_element(1, self.x))
    }
    fn execute(&mut self, a: &DVector<f64>) -> nnddp::Result<DVector<f64>> {
        nnddp::task::check_action(self.stage, &self.bounds[self.stage.min(1)], a)?;
        let gain = if self.stage == 0 { 1.0 } else { 0.5 };
        self.x += gain * a[0] + self.rng.random_range(-0.02..0.02);
        self.stage += 1;
        Ok(DVector::from_element(1, self.x))
    }
}

fn tiny_nn() -> ModelKind {
    let mut p = NnConfig::paper_training().with_hidden(&[16, 16]);
    p.train.max_updates = 300;
    ModelKind::Nn(Box::new(p))
}

fn run(kind: &ModelKind, planner: &dyn Planner, episodes: usize, seed: u64) -> Vec<EpisodeRecord> {
    let mut task = ToyTask::new();
    let config = LearnerConfig {
        seed,
        ..LearnerConfig::default()
    };
    let mut learner = OnlineLearner::new(&task, kind, config).unwrap();
    (0..episodes)
        .map(|_| learner.run_episode(&mut task, planner).unwrap())
        .collect()
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = v.collect();
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn planned_episodes_beat_random_ones_and_predictions_improve() {
    let ddp = DdpPlanner::new(DdpConfig::default()).unwrap();
    let cem = CemPlanner::new(CemConfig::default()).unwrap();
    for (kind, planner) in [
        (ModelKind::lwr(), &ddp as &dyn Planner),
        (tiny_nn(), &ddp as &dyn Planner),
        (ModelKind::lwr(), &cem as &dyn Planner),
    ] {
        let records = run(&kind, planner, 14, 3);
        assert!(records[..3].iter().all(|r| r.random) && records[3..].iter().all(|r| !r.random));
        // Random actions on the same task, for the baseline.
        let random: f64 = mean(
            run(&kind, planner, 3, 99)
                .iter()
                .chain(&records[..3])
                .map(|r| r.total_reward),
        );
        let planned = mean(records[8..].iter().map(|r| r.total_reward));
        // At least three quarters of the random actions' loss recovered.
        assert!(
            planned > 0.25 * random && random < -1.0,
            "{kind:?}: planned {planned} vs random {random}"
        );
        // Prediction error of x1 falls as data grows.
        let err =
            |r: &EpisodeRecord| (r.predictions[0].as_ref().unwrap().mean[0] - r.states[1][0]).abs();
        let early = mean(records[3..6].iter().map(err));
        let late = mean(records[11..].iter().map(err));
        assert!(late < early, "{kind:?}: prediction error {early} → {late}");
        assert!(
            records
                .iter()
                .all(|r| r.timings.train >= 0.0 && r.timings.plan >= 0.0)
        );
    }
}

fn without_timings(mut r: EpisodeRecord) -> EpisodeRecord {
    r.timings = Timings::default();
    for f in &mut r.fits {
        f.seconds = 0.0;
    }
    r
}

#[test]
fn logs_round_trip_and_resuming_equals_running_on() {
    let dir = std::env::temp_dir().join(format!("nnddp-rl-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let planner = DdpPlanner::new(DdpConfig::default()).unwrap();
    let kind = tiny_nn();
    let whole = run(&kind, &planner, 6, 5);
    // Interrupted after 4 episodes: the log holds them.
    let log = EpisodeLog::new(dir.join("episodes.jsonl"));
    let _ = std::fs::remove_file(log.path());
    for r in &whole[..4] {
        log.append(r).unwrap();
    }
    let loaded = log.load().unwrap();
    assert_eq!(
        loaded,
        whole[..4].to_vec(),
        "exact round trip, timings included"
    );
    let mut task = ToyTask::new();
    let mut learner = OnlineLearner::new(
        &task,
        &kind,
        LearnerConfig {
            seed: 5,
            ..LearnerConfig::default()
        },
    )
    .unwrap();
    learner.restore(&loaded, None).unwrap();
    let rest: Vec<EpisodeRecord> = (0..2)
        .map(|_| learner.run_episode(&mut task, &planner).unwrap())
        .collect();
    for (a, b) in rest.into_iter().zip(&whole[4..]) {
        assert_eq!(without_timings(a), without_timings(b.clone()));
    }
    // A broken line is a typed error that names it.
    std::fs::write(log.path(), "{\"episode\": 0}\n").unwrap();
    match log.load() {
        Err(Error::Serialization(msg)) => assert!(msg.contains("line 1"), "{msg}"),
        other => panic!("{other:?}"),
    }
    // Records out of order are refused.
    let mut learner = OnlineLearner::new(&task, &kind, LearnerConfig::default()).unwrap();
    assert!(matches!(
        learner.restore(&whole[1..2], None),
        Err(Error::InvalidState { .. })
    ));
    let _ = std::fs::remove_dir_all(&dir);
}

/// What one pouring study's trial would record as its setup.
#[cfg(feature = "sim")]
fn study_setup(pour: &PourConfig) -> serde_json::Value {
    serde_json::json!({ "task": pour, "planner": { "ddp": DdpConfig::default() }, "seed": 3 })
}

fn one_record() -> EpisodeRecord {
    EpisodeRecord {
        episode: 0,
        seed: 11,
        random: true,
        states: vec![vec![0.1], vec![0.2]],
        actions: vec![vec![0.3]],
        predictions: vec![None],
        rewards: vec![None, Some(-0.5)],
        stage_rewards: vec![],
        total_reward: -0.5,
        outcome: vec![("poured".into(), 0.4)],
        plans: vec![None],
        fits: vec![],
        timings: Timings::default(),
    }
}

#[test]
fn model_health_compares_each_prediction_with_the_next_observation() {
    use nnddp::rl::{PredictionRecord, model_health};
    use nnddp::{FitReport, FitStopReason};
    let with = |observed: f64, fit: FitStopReason| {
        let mut r = one_record();
        r.states[1] = vec![observed];
        r.predictions = vec![Some(PredictionRecord {
            mean: vec![0.2],
            variance: vec![0.01],
            noise_scale: 0.5,
            epistemic_variance: None,
        })];
        r.fits = vec![FitReport {
            samples: 1,
            updates: 10,
            final_loss: 0.0,
            stop: fit,
            seconds: 0.5,
            error_loss: None,
        }];
        r
    };
    // Errors 0.05 (z 0.5), 0.15 (z 1.5), −0.3 (z 3): two of three inside ±2σ.
    let records = vec![
        with(0.25, FitStopReason::Converged),
        with(0.35, FitStopReason::Converged),
        with(-0.1, FitStopReason::UpdateLimit),
    ];
    let check = records[2].step_check(0).unwrap();
    assert!((check.error[0] + 0.3).abs() < 1e-12 && (check.z[0] - 3.0).abs() < 1e-9);
    assert_eq!(check.inside_2sigma(), 0.0);
    let h = &model_health(&records)[0];
    assert_eq!(h.checked, 3);
    assert!((h.coverage_2sigma - 2.0 / 3.0).abs() < 1e-12);
    let rms = ((0.05f64.powi(2) + 0.15f64.powi(2) + 0.3f64.powi(2)) / 3.0).sqrt();
    assert!((h.rms[0] - rms).abs() < 1e-12);
    assert!((h.median_z - 1.5).abs() < 1e-9);
    assert!((h.fits_at_limit - 1.0 / 3.0).abs() < 1e-12);
    assert!((h.fit_seconds - 0.5).abs() < 1e-12);
    // The σ was calibrated by 0.5: the model's own σ was twice as large, z 0.25, 0.75, 1.5.
    assert!((check.model_z[0] - 1.5).abs() < 1e-9);
    assert_eq!(h.model_coverage_2sigma, 1.0);
    assert_eq!(h.noise_scale, 0.5);
    // An episode whose model could not predict is not checked.
    assert!(one_record().step_check(0).is_none());
}

/// Regression: re-running a study after the pouring time step changed silently resumed the
/// old trials from their logs.
#[cfg(feature = "sim")]
#[test]
fn a_log_is_never_resumed_under_another_setup() {
    let dir = std::env::temp_dir().join(format!("nnddp-log-setup-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("episodes.jsonl");
    let setup = study_setup(&PourConfig::default());
    let log = EpisodeLog::with_setup(&path, &setup).unwrap();
    assert_eq!(log.setup_path(), dir.join("episodes.setup.json"));
    let stored: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(log.setup_path()).unwrap()).unwrap();
    assert_eq!(stored, setup, "a new log records its setup");
    log.append(&one_record()).unwrap();
    drop(log);

    // The same setup reopens it with its records.
    let again = EpisodeLog::with_setup(&path, &setup).unwrap();
    assert_eq!(again.load().unwrap(), vec![one_record()]);
    drop(again);

    // Another time step is refused, and the message names it.
    let mut pour = PourConfig::default();
    pour.solver.dt = 1.0 / 240.0;
    match EpisodeLog::with_setup(&path, &study_setup(&pour)) {
        Err(Error::InvalidState { reason, .. }) => {
            assert!(reason.contains("task.solver.dt"), "{reason}")
        }
        other => panic!("resumed under another time step: {other:?}"),
    }
    // So is a setting the log did not have.
    let mut extended = setup.clone();
    extended["planner"]["cem"] = serde_json::json!(CemConfig::default());
    match EpisodeLog::with_setup(&path, &extended) {
        Err(Error::InvalidState { reason, .. }) => {
            assert!(reason.contains("planner.cem"), "{reason}")
        }
        other => panic!("resumed with an added setting: {other:?}"),
    }

    // Records whose setup is unknown cannot be checked, and a broken setup file is a
    // serialization error.
    let setup_path = dir.join("episodes.setup.json");
    std::fs::remove_file(&setup_path).unwrap();
    assert!(matches!(
        EpisodeLog::with_setup(&path, &setup),
        Err(Error::InvalidState { .. })
    ));
    std::fs::write(&setup_path, "{ not json").unwrap();
    assert!(matches!(
        EpisodeLog::with_setup(&path, &setup),
        Err(Error::Serialization(_))
    ));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[cfg(feature = "sim")]
#[test]
fn the_loop_drives_the_pouring_simulation() {
    let mut config = PourConfig::default();
    config.material.particles = 30;
    config.task.target = 0.1;
    let mut task = PourTask::new(config).unwrap();
    let mut p = NnConfig::paper_training().with_hidden(&[16, 16]);
    p.train.max_updates = 200;
    let planner = DdpPlanner::new(DdpConfig::default()).unwrap();
    let mut learner =
        OnlineLearner::new(&task, &ModelKind::Nn(Box::new(p)), LearnerConfig::default()).unwrap();
    for e in 0..5 {
        let r = learner.run_episode(&mut task, &planner).unwrap();
        assert_eq!(
            r.states.iter().map(|s| s.len()).collect::<Vec<_>>(),
            vec![2, 3, 5, 4, 2]
        );
        assert_eq!(r.random, e < 3);
        assert!(r.outcome("poured").is_some() && r.total_reward.is_finite());
        for (a, b) in r.actions.iter().zip(task.action_bounds()) {
            assert!(b.contains(&DVector::from_row_slice(a)));
        }
        if e >= 3 {
            assert!(r.plans[0].is_some() && r.predictions.iter().all(|p| p.is_some()));
        }
    }
    assert_eq!(learner.models()[1].input_dim(), 5);
}
mod act;
mod calibration;
mod corrupted_files;
mod exploration;
mod optimism;
mod reliability;
mod trial;

/// [`ToyTask`] whose first state is stated to lie in `[0.5, ∞)`.
struct RangedToy(ToyTask);

impl DecomposedTask for RangedToy {
    fn state_dims(&self) -> &[usize] {
        self.0.state_dims()
    }
    fn action_bounds(&self) -> &[ActionBounds] {
        self.0.action_bounds()
    }
    fn reward(&self, k: usize) -> Option<&dyn Reward> {
        self.0.reward(k)
    }
    fn reset(&mut self, seed: u64) -> nnddp::Result<DVector<f64>> {
        self.0.reset(seed)
    }
    fn execute(&mut self, a: &DVector<f64>) -> nnddp::Result<DVector<f64>> {
        self.0.execute(a)
    }
    fn state_range(&self, k: usize) -> Option<nnddp::StateRange> {
        let lower = DVector::from_element(1, 0.5);
        (k == 1)
            .then(|| nnddp::StateRange::new(lower, DVector::from_element(1, f64::INFINITY)))?
            .ok()
    }
}

/// The best planned value of each planned episode.
fn planned_values(clip_to_ranges: bool) -> Vec<f64> {
    let mut task = RangedToy(ToyTask::new());
    let config = LearnerConfig {
        seed: 4,
        exploration: None,
        normalize_rewards: false,
        clip_to_ranges,
        ..LearnerConfig::default()
    };
    let mut learner = OnlineLearner::new(&task, &ModelKind::lwr(), config).unwrap();
    let ddp = DdpPlanner::new(DdpConfig::default()).unwrap();
    (0..8)
        .filter_map(|_| {
            let record = learner.run_episode(&mut task, &ddp).unwrap();
            let plan = record.plans[0].as_ref()?;
            let best = plan.phases.iter().flat_map(|p| p.values.iter().copied());
            Some(best.fold(f64::NEG_INFINITY, f64::max))
        })
        .collect()
}

#[test]
fn the_planner_rates_states_clipped_to_the_tasks_ranges() {
    // R1 = −x1² can reach 0 on the models, but not where x1 ≥ 0.5: −0.25 at best.
    let clipped = planned_values(true);
    assert!(clipped.len() >= 4, "{clipped:?}");
    assert!(clipped.iter().all(|v| *v <= -0.25 + 1e-9), "{clipped:?}");
    let plain = planned_values(false);
    assert!(plain.iter().any(|v| *v > -0.2), "{plain:?}");
}
