//! The on-line defaults ([`NnConfig::default`]) on small data sets of the kind a decomposed
//! task produces: affine maps learned from 30 samples, and calibrated ±2σ on noisy ones.

use nalgebra::DVector;
use nnddp::nn::{NnConfig, NnModel};
use nnddp::{FitStopReason, Gaussian, LearningModel, ProcessModel};
use rand::RngExt;
use rand_distr::{Distribution, Normal};

use crate::support::rng;

/// The input box of the 5 relevant inputs (shaped like the pouring chain's process 1).
const LOW: [f64; 5] = [0.02, 0.02, 0.2, -0.12, -0.08];
const HIGH: [f64; 5] = [0.05, 0.05, 0.4, 0.08, 0.08];
const OFFSET: [f64; 5] = [0.01, -0.02, 0.05, 0.0, 0.03];

/// `y = x[..5] + offset + noise`, inputs padded with `extra` irrelevant ones in [−1, 1].
fn sample(r: &mut impl rand::Rng, extra: usize, noise: f64) -> (DVector<f64>, DVector<f64>) {
    let normal = Normal::new(0.0, 1.0).unwrap();
    let x = DVector::from_fn(5 + extra, |i, _| {
        if i < 5 {
            r.random_range(LOW[i]..HIGH[i])
        } else {
            r.random_range(-1.0..1.0)
        }
    });
    let y = DVector::from_fn(5, |i, _| {
        x[i] + OFFSET[i] + noise * (HIGH[i] - LOW[i]) * normal.sample(r)
    });
    (x, y)
}

/// A default model fitted once on 30 samples; returns it with its fit's stop reason.
fn fitted(extra: usize, noise: f64, seed: u64) -> (NnModel, FitStopReason, impl rand::Rng) {
    let mut r = rng(seed);
    let mut m = NnModel::new(5 + extra, 5, NnConfig::default().with_seed(seed)).unwrap();
    for _ in 0..30 {
        let (x, y) = sample(&mut r, extra, noise);
        m.add_sample(&x, &y).unwrap();
    }
    let report = m.fit().unwrap();
    (m, report.stop, r)
}

#[test]
fn an_affine_map_is_learned_from_30_samples_within_one_percent_of_the_range() {
    for extra in [0, 13] {
        for seed in 0..2 {
            let (m, stop, mut r) = fitted(extra, 0.0, seed);
            assert_eq!(stop, FitStopReason::Converged, "extra {extra}, seed {seed}");
            let mut worst: f64 = 0.0;
            for _ in 0..200 {
                let (x, y) = sample(&mut r, extra, 0.0);
                let p = m.predict_mean(&x).unwrap();
                for i in 0..5 {
                    worst = worst.max((p[i] - y[i]).abs() / (HIGH[i] - LOW[i]));
                }
            }
            assert!(
                worst < 0.01,
                "extra {extra}, seed {seed}: worst error {worst} of the range"
            );
        }
    }
}

#[test]
fn two_sigma_covers_about_95_percent_of_held_out_noisy_targets() {
    for extra in [0, 13] {
        let (mut inside, mut total) = (0, 0);
        for seed in 0..3 {
            let (m, _, mut r) = fitted(extra, 0.05, 10 + seed);
            for _ in 0..200 {
                let (x, y) = sample(&mut r, extra, 0.05);
                let p = m.predict(&Gaussian::point(x).unwrap(), false).unwrap();
                for i in 0..5 {
                    inside += usize::from((p.mean[i] - y[i]).abs() <= 2.0 * p.cov[(i, i)].sqrt());
                    total += 1;
                }
            }
        }
        let coverage = inside as f64 / total as f64;
        assert!(
            (0.85..=0.995).contains(&coverage),
            "extra {extra}: ±2σ coverage {coverage}"
        );
    }
}

#[test]
fn the_parallel_cross_fitting_is_deterministic_and_survives_a_round_trip() {
    let (a, _, _) = fitted(2, 0.05, 7);
    let (b, _, _) = fitted(2, 0.05, 7);
    assert_eq!(a.to_json().unwrap(), b.to_json().unwrap());
    let mut c = NnModel::from_json(&a.to_json().unwrap()).unwrap();
    let mut d = a.clone();
    let (x, y) = sample(&mut rng(99), 2, 0.05);
    for m in [&mut c, &mut d] {
        m.add_sample(&x, &y).unwrap();
        m.fit().unwrap();
    }
    assert_eq!(c.to_json().unwrap(), d.to_json().unwrap());
}

#[test]
fn a_model_saved_without_its_training_state_predicts_the_same_and_keeps_cross_fitting() {
    let (m, _, mut r) = fitted(0, 0.05, 21);
    let full = m.to_json().unwrap();
    let lean = m.without_training_state().to_json().unwrap();
    assert!(
        lean.len() * 4 < full.len(),
        "{} vs {} bytes",
        lean.len(),
        full.len()
    );
    let mut loaded = NnModel::from_json(&lean).unwrap();
    let (x, y) = sample(&mut r, 0, 0.05);
    let point = Gaussian::point(x.clone()).unwrap();
    assert_eq!(
        loaded.predict(&point, true).unwrap(),
        m.predict(&point, true).unwrap()
    );
    // Training on: the error network still learns from four (fresh) fold copies.
    loaded.add_sample(&x, &y).unwrap();
    let report = loaded.fit().unwrap();
    assert_eq!(report.stop, FitStopReason::Converged);
    let saved: serde_json::Value = serde_json::from_str(&loaded.to_json().unwrap()).unwrap();
    assert_eq!(saved["folds"].as_array().map(Vec::len), Some(4));
}
