//! On-line calibration of the error bars: the conformal rule on hand-made checks, the
//! scale's effect on each model's covariance, and the loop applying it.

use nalgebra::{DMatrix, DVector};
use nnddp::ddp::{DdpConfig, DdpPlanner};
use nnddp::lwr::{Lwr, LwrConfig};
use nnddp::nn::{NnConfig, NnModel};
use nnddp::rectified::normal_upper_tail;
use nnddp::rl::{Calibration, EpisodeRecord, LearnerConfig, ModelKind, OnlineLearner};
use nnddp::rl::{PredictionRecord, model_health};
use nnddp::{Error, Gaussian, LearningModel, ProcessModel};

use super::{ToyTask, one_record, without_timings};

/// A record whose 1-D prediction misses by `z` of its std-dev 0.1, which was the model's
/// std-dev times `scale`.
fn checked(z: f64, scale: f64) -> EpisodeRecord {
    let mut r = one_record();
    r.states[1] = vec![0.2 + 0.1 * z];
    r.predictions = vec![Some(PredictionRecord {
        mean: vec![0.2],
        variance: vec![0.01],
        noise_scale: scale,
        epistemic_variance: None,
    })];
    r
}

fn two_sided() -> Calibration {
    Calibration {
        max_scale: 10.0,
        ..Calibration::default()
    }
}

#[test]
fn the_scale_is_the_conformal_quantile_of_the_recent_scores_over_two() {
    let c = two_sided();
    // Scores 0.05, 0.10, …, 1.00: with m = 20, k = ⌈21 · 0.95⌉ = 20, the largest.
    let records: Vec<_> = (1..=20).map(|i| checked(i as f64 / 20.0, 1.0)).collect();
    assert!((c.noise_scale(&records, 0) - 0.5).abs() < 1e-9);
    // Fewer than 19 scores: k > m, no calibration yet.
    assert_eq!(c.noise_scale(&records[..18], 0), 1.0);
    // Records without a prediction do not count, and neither do checks before the window.
    let mut longer = vec![checked(50.0, 1.0); 5];
    longer.extend((1..=10).map(|_| one_record()));
    longer.extend(records.iter().cloned());
    assert!((c.noise_scale(&longer, 0) - 0.5).abs() < 1e-9);
    // Scores are against the model's own σ: a prediction calibrated by 0.5 that missed by
    // 2 of its σ missed by 1 of the model's.
    let calibrated: Vec<_> = (1..=20).map(|i| checked(i as f64 / 10.0, 0.5)).collect();
    assert!((c.noise_scale(&calibrated, 0) - 0.5).abs() < 1e-9);
    // With m = 40, k = 39: the second largest.
    let mut forty: Vec<_> = (1..=40).map(|i| checked(i as f64 / 10.0, 1.0)).collect();
    forty.rotate_left(7);
    let c40 = Calibration { window: 40, ..c };
    assert!((c40.noise_scale(&forty, 0) - 3.9 / 2.0).abs() < 1e-9);
}

#[test]
fn the_scale_is_clamped_and_widens_unless_told_to_only_tighten() {
    let wide: Vec<_> = (1..=20).map(|i| checked(i as f64, 1.0)).collect();
    assert!((Calibration::default().noise_scale(&wide, 0) - 10.0).abs() < 1e-9);
    let tighten_only = Calibration {
        max_scale: 1.0,
        ..Calibration::default()
    };
    assert_eq!(tighten_only.noise_scale(&wide, 0), 1.0);
    let exact: Vec<_> = (0..20).map(|_| checked(0.0, 1.0)).collect();
    assert_eq!(
        two_sided().noise_scale(&exact, 0),
        nnddp::rl::MIN_NOISE_SCALE
    );
    // An infinite score (σ = 0, error ≠ 0) is the largest there is.
    let mut zero_sigma = wide.clone();
    zero_sigma[3].predictions[0].as_mut().unwrap().variance = vec![0.0];
    assert!((two_sided().noise_scale(&zero_sigma, 0) - 10.0).abs() < 1e-9);
}

/// The `q` quantile of `|z|`, `z ~ N(0, 1)` (`1 − 2 Q(u) = q`, by bisection).
fn half_normal_quantile(q: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, 10.0);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if 1.0 - 2.0 * normal_upper_tail(mid) < q {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// `n` scores `f |z|` at the quantiles `(i − ½) / n` of `|z|`, each in its own record.
fn half_normal_scores(n: usize, f: f64) -> Vec<EpisodeRecord> {
    (0..n)
        .map(|i| checked(f * half_normal_quantile((i as f64 + 0.5) / n as f64), 1.0))
        .collect()
}

#[test]
fn an_overconfident_model_is_widened_by_its_factor_and_rare_outliers_do_not_widen() {
    let c = Calibration {
        window: 100,
        ..Calibration::default()
    };
    // Bars 3 times too narrow everywhere: both the tail (r_(96) / 2 = 1.98 · 3 / 2) and
    // the bulk (r_(81) / 1.2816 ≈ 3) say so; the scale is the smaller.
    let s = c.noise_scale(&half_normal_scores(100, 3.0), 0);
    assert!((s - 3.0).abs() < 0.1, "scale {s}");
    // Calibrated bars but for 6 wild misses (the gripper pushing the receiver): the tail
    // (r_(96), a miss) would widen by 500; the bulk's r_(81) is the calibrated scores'
    // (80.5 / 94) quantile, and the bars widen by that alone, 14 %.
    let mut rare = half_normal_scores(94, 1.0);
    rare.extend((0..6).map(|i| checked(1e3 * (i + 1) as f64, 1.0)));
    rare.rotate_left(30);
    let s = c.noise_scale(&rare, 0);
    let bulk = half_normal_quantile(80.5 / 94.0) / 1.281_551_565_544_600_5;
    assert!(
        (s - bulk).abs() < 1e-9 && s < 1.15,
        "scale {s}, bulk {bulk}"
    );
}

#[test]
fn calibration_widens_an_overconfident_model_to_the_nominal_coverage() {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    // A model whose σ is a quarter of its true error: its ±2σ holds 38 % of the outcomes.
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let error = Normal::new(0.0, 4.0).unwrap();
    let c = Calibration::default();
    let mut history: Vec<EpisodeRecord> = Vec::new();
    let (mut inside, mut checked_after) = (0usize, 0usize);
    let mut raw_inside = 0usize;
    for t in 0..600 {
        let scale = c.noise_scale(&history, 0);
        let z: f64 = error.sample(&mut rng);
        if t >= 100 {
            checked_after += 1;
            inside += usize::from(z.abs() <= 2.0 * scale);
            raw_inside += usize::from(z.abs() <= 2.0);
        }
        history.push(checked(z / scale, scale));
    }
    let (cov, raw) = (
        inside as f64 / checked_after as f64,
        raw_inside as f64 / checked_after as f64,
    );
    assert!(raw < 0.5, "the model's own coverage {raw}");
    assert!((0.9..=0.99).contains(&cov), "calibrated coverage {cov}");
}

#[test]
fn invalid_calibration_settings_are_refused() {
    let task = ToyTask::new();
    for bad in [
        Calibration {
            window: 0,
            ..Calibration::default()
        },
        Calibration {
            coverage: 1.0,
            ..Calibration::default()
        },
        Calibration {
            coverage: f64::NAN,
            ..Calibration::default()
        },
        Calibration {
            max_scale: 0.01,
            ..Calibration::default()
        },
        Calibration {
            max_scale: f64::INFINITY,
            ..Calibration::default()
        },
    ] {
        assert!(matches!(
            bad.validate(),
            Err(Error::InvalidParameter { .. })
        ));
        let config = LearnerConfig {
            calibration: Some(bad),
            ..LearnerConfig::default()
        };
        assert!(matches!(
            OnlineLearner::new(&task, &ModelKind::lwr(), config),
            Err(Error::InvalidParameter { .. })
        ));
    }
}

/// `cov(s) − cov(1) = (s² − 1) Q`: the model-error part scales, the propagated part does not.
fn check_noise_scaling(model: &mut dyn FnMut(f64) -> DMatrix<f64>) {
    let (c1, c2, c3) = (model(1.0), model(2.0), model(3.0));
    let q2 = (&c2 - &c1) / 3.0;
    let q3 = (&c3 - &c1) / 8.0;
    assert!((&q2 - &q3).amax() < 1e-9 * c3.amax());
    assert!(q2.diagonal().iter().all(|&v| v > 0.0));
    // With an uncertain input the propagated part stays: cov(2) ≠ 4 cov(1).
    assert!((&c2 - &c1 * 4.0).amax() > 1e-6 * c2.amax());
}

fn nn_model() -> NnModel {
    let mut p = NnConfig::default().with_hidden(&[16, 16]);
    p.train.max_updates = 200;
    let mut m = NnModel::new(2, 2, p).unwrap();
    for i in 0..12 {
        let x = DVector::from_vec(vec![i as f64 / 12.0, (i % 3) as f64 / 3.0]);
        let y = DVector::from_vec(vec![x[0] + 0.3 * x[1], (3.0 * x[0]).sin()]);
        m.add_sample(&x, &y).unwrap();
    }
    m.fit().unwrap();
    m
}

#[test]
fn the_noise_scale_scales_only_the_model_error_part_of_the_covariance() {
    let uncertain = Gaussian::new(
        DVector::from_vec(vec![0.4, 0.3]),
        DMatrix::from_row_slice(2, 2, &[0.02, 0.005, 0.005, 0.01]),
    )
    .unwrap();
    let point = Gaussian::point(DVector::from_vec(vec![0.4, 0.3])).unwrap();
    // For a point input the covariance is the model error alone and scales by s².
    let mut nn = nn_model();
    let base = nn.predict(&point, false).unwrap();
    nn.set_noise_scale(1.5).unwrap();
    let scaled = nn.predict(&point, false).unwrap();
    assert_eq!(base.mean, scaled.mean);
    assert!((&scaled.cov - &base.cov * 2.25).amax() < 1e-12 * base.cov.amax());
    check_noise_scaling(&mut |s| {
        nn.set_noise_scale(s).unwrap();
        nn.predict(&uncertain, false).unwrap().cov
    });
    let mut lwr = Lwr::new(2, 2, LwrConfig::default()).unwrap();
    for (x, y) in nn_model().samples() {
        lwr.add_sample(x, y).unwrap();
    }
    let base = lwr.predict(&point, false).unwrap();
    lwr.set_noise_scale(1.5).unwrap();
    let scaled = lwr.predict(&point, false).unwrap();
    assert_eq!(base.mean, scaled.mean);
    assert!((&scaled.cov - &base.cov * 2.25).amax() < 1e-12 * base.cov.amax());
    check_noise_scaling(&mut |s| {
        lwr.set_noise_scale(s).unwrap();
        lwr.predict(&uncertain, false).unwrap().cov
    });
}

#[test]
fn the_noise_scale_is_validated_and_saved() {
    let mut nn = nn_model();
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            nn.set_noise_scale(bad),
            Err(Error::InvalidParameter { .. })
        ));
    }
    nn.set_noise_scale(0.7).unwrap();
    let back = NnModel::from_json(&nn.to_json().unwrap()).unwrap();
    assert_eq!(back.noise_scale(), 0.7);
    assert_eq!(back, nn);
    // A file from before calibration existed (and before checksums) reads with scale 1;
    // a bad scale is refused.
    let mut v: serde_json::Value = serde_json::from_str(&nn.to_json().unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("crc32");
    v.as_object_mut().unwrap().remove("noise_scale");
    let old = NnModel::from_json(&v.to_string()).unwrap();
    assert_eq!(old.noise_scale(), 1.0);
    v["noise_scale"] = serde_json::json!(-2.0);
    assert!(matches!(
        NnModel::from_json(&v.to_string()),
        Err(Error::Serialization(_))
    ));
    let mut lwr = Lwr::new(2, 2, LwrConfig::default()).unwrap();
    lwr.set_noise_scale(2.5).unwrap();
    let back = Lwr::from_json(&lwr.to_json().unwrap()).unwrap();
    assert_eq!(back.noise_scale(), 2.5);
}

#[test]
fn the_loop_predicts_with_the_scale_of_the_episodes_before() {
    let mut task = ToyTask::new();
    // Without the exploration bonus: it sends the planner where the recent window's checks
    // say little (they are less exchangeable), and on this toy process 0's calibrated ±2σ
    // then covers 0.81 of episodes 20-45. The pouring runs with it stay in [0.85, 0.995]
    // (docs/model-learning.md, "Exploration").
    let config = LearnerConfig {
        calibration: Some(two_sided()),
        exploration: None,
        ..LearnerConfig::default()
    };
    let planner = DdpPlanner::new(DdpConfig::default()).unwrap();
    let mut learner = OnlineLearner::new(&task, &ModelKind::lwr(), config).unwrap();
    for _ in 0..45 {
        learner.run_episode(&mut task, &planner).unwrap();
    }
    let history = learner.history();
    let c = two_sided();
    let mut calibrated = 0;
    for (t, r) in history.iter().enumerate() {
        for n in 0..2 {
            if let Some(p) = &r.predictions[n] {
                assert_eq!(
                    p.noise_scale,
                    c.noise_scale(&history[..t], n),
                    "episode {t}"
                );
                calibrated += usize::from(p.noise_scale != 1.0);
            }
        }
    }
    assert!(calibrated > 30, "{calibrated} calibrated predictions");
    for (n, m) in learner.models().iter().enumerate() {
        assert_eq!(m.noise_scale(), c.noise_scale(history, n));
    }
    // A learner resumed from the log calibrates as the loop did, and runs on the same.
    let mut resumed = OnlineLearner::new(&task, &ModelKind::lwr(), config).unwrap();
    resumed.restore(history, None).unwrap();
    for (a, b) in learner.models().iter().zip(resumed.models()) {
        assert_eq!(a.noise_scale(), b.noise_scale());
    }
    let (mut t1, mut t2) = (ToyTask::new(), ToyTask::new());
    let next = learner.run_episode(&mut t1, &planner).unwrap();
    let again = resumed.run_episode(&mut t2, &planner).unwrap();
    assert_eq!(without_timings(next), without_timings(again));
    let history = learner.history();
    // LWR's own bars are overconfident here (process 0 covers about 40 % of the later
    // checks); the calibrated ±2σ holds about the target share.
    let health = model_health(&history[20..]);
    assert!(health[0].model_coverage_2sigma < 0.6, "{health:?}");
    for h in health {
        assert!(
            (0.85..=0.995).contains(&h.coverage_2sigma),
            "process {}: coverage {} (model's own {})",
            h.process,
            h.coverage_2sigma,
            h.model_coverage_2sigma
        );
    }
    // The paper's loop does not calibrate.
    let mut paper = OnlineLearner::new(&task, &ModelKind::lwr(), LearnerConfig::paper()).unwrap();
    for _ in 0..25 {
        paper.run_episode(&mut task, &planner).unwrap();
    }
    assert!(
        paper
            .history()
            .iter()
            .flat_map(|r| r.predictions.iter().flatten())
            .all(|p| p.noise_scale == 1.0)
    );
}

#[test]
fn a_logged_noise_scale_that_is_not_positive_is_refused_on_load() {
    let dir = std::env::temp_dir().join(format!("nnddp-calib-log-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("episodes.jsonl");
    let log = nnddp::rl::EpisodeLog::new(&path);
    log.append(&checked(1.0, 0.5)).unwrap();
    assert_eq!(
        log.load().unwrap()[0].predictions[0]
            .as_ref()
            .unwrap()
            .noise_scale,
        0.5
    );
    // A line written by hand (without a checksum) with a bad scale is refused by name.
    let mut line: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    line.as_object_mut().unwrap().remove("crc32");
    let text = format!("{line}\n");
    for bad in ["0.0", "-0.5"] {
        std::fs::write(
            &path,
            text.replace("\"noise_scale\":0.5", &format!("\"noise_scale\":{bad}")),
        )
        .unwrap();
        match log.load() {
            Err(Error::Serialization(msg)) => assert!(
                msg.contains("line 1") && msg.contains("noise_scale"),
                "{msg}"
            ),
            other => panic!("{other:?}"),
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The health summary flags error bars whose one-step coverage leaves [0.85, 0.99]: a
/// true model whose ±2σ holds 95 % of the toy task's noise is not flagged, the same model
/// with a wrong gain and tight error bars is.
#[test]
fn health_flags_coverage_outside_the_band() {
    use nalgebra::{DMatrix, DVector};
    use nnddp::analytic::LinearModel;
    use nnddp::rl::{FixedModel, OnlineModel, shared_model_health};
    let health = |gain: f64, sigma: f64| {
        let model = |b: f64| {
            let m = LinearModel::with_noise(
                DMatrix::from_row_slice(1, 2, &[1.0, b]),
                DVector::zeros(1),
                DMatrix::from_element(1, 1, sigma * sigma),
            )
            .unwrap();
            OnlineModel::new(FixedModel::new(m))
        };
        let mut task = super::ToyTask::new();
        let config = nnddp::rl::LearnerConfig {
            random_episodes: 100,
            ..nnddp::rl::LearnerConfig::paper()
        };
        let models = vec![model(gain), model(0.5 * gain)];
        let mut learner = nnddp::rl::OnlineLearner::with_models(&task, models, config).unwrap();
        let planner = nnddp::ddp::DdpPlanner::default();
        for _ in 0..100 {
            learner.run_episode(&mut task, &planner).unwrap();
        }
        shared_model_health(learner.history(), 0, &[0, 1])
    };
    // ε ~ U[±0.02]: 2σ = 0.019 holds 95 % of it.
    let calibrated = health(1.0, 0.0095);
    assert!(!calibrated.miscalibrated, "{calibrated:?}");
    let overconfident = health(1.3, 0.0095);
    assert!(overconfident.miscalibrated && overconfident.coverage_2sigma < 0.85);
    assert!(overconfident.checked >= nnddp::rl::MIN_FLAGGED_SCORES);
}

/// Regression: pooling processes whose states have different dimensions (a decomposed
/// task's models together) indexed past the shorter checks and panicked. Each dimension's
/// RMS is now over the checks that have it.
#[test]
fn health_pools_processes_of_different_state_dimensions() {
    use nnddp::rl::shared_model_health;
    let mut records = super::run(&ModelKind::lwr(), &DdpPlanner::default(), 6, 3);
    // Give process 0's next state a second dimension, observed and predicted.
    for (k, r) in records.iter_mut().enumerate() {
        r.states[1].push(0.1 * k as f64);
        if let Some(p) = r.predictions[0].as_mut() {
            p.mean.push(0.05 * k as f64);
            p.variance.push(0.01);
        }
    }
    let pooled = shared_model_health(&records, 0, &[0, 1]);
    let each = model_health(&records);
    assert_eq!(
        (pooled.rms.len(), each[0].rms.len(), each[1].rms.len()),
        (2, 2, 1)
    );
    // Dimension 1 exists only in process 0's checks.
    assert_eq!(pooled.rms[1].to_bits(), each[0].rms[1].to_bits());
    let pooled0 = |h: &nnddp::rl::ProcessHealth| h.rms[0].powi(2) * h.checked as f64;
    let expected = ((pooled0(&each[0]) + pooled0(&each[1])) / pooled.checked as f64).sqrt();
    assert!(
        (pooled.rms[0] - expected).abs() < 1e-12,
        "{} vs {expected}",
        pooled.rms[0]
    );
    assert_eq!(pooled.checked, each[0].checked + each[1].checked);
}
