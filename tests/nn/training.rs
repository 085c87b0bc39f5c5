//! Training behaviour on the paper's toy problems (Fig. 3 and Fig. 4).

use nalgebra::DVector;
use nnddp::nn::{NnConfig, NnModel, Optimizer, Propagation};
use nnddp::{Gaussian, LearningModel, ProcessModel};
use rand::RngExt;

use crate::support::rng;

fn v1(x: f64) -> DVector<f64> {
    DVector::from_element(1, x)
}

/// Fig. 4: y = 0.5 x with noise U[-1, 1] for |x| < 2 and U[-0.25, 0.25] elsewhere.
fn noisy_linear_model(beta: f64, seed: u64) -> (NnModel, Vec<(f64, f64)>) {
    // The property is about the loss's optimum, so ΔF is trained to convergence (Adam, 10⁴
    // updates, no early stop; the paper's AdaDelta with its early stop leaves ΔF smoother
    // than optimal at the jumps after one 5000-update call). F keeps the paper's training,
    // whose early stop limits its overfitting of the noise.
    let mut params = NnConfig::paper_training()
        .with_hidden(&[200, 200])
        .with_seed(seed);
    params.error_beta = beta;
    let mut converge = params.train;
    converge.optimizer = nnddp::nn::Optimizer::ADAM;
    converge.max_updates = 10_000;
    converge.stop = nnddp::nn::StopRule::None;
    params.error_train = Some(converge);
    let mut model = NnModel::new(1, 1, params).unwrap();
    let mut r = rng(seed + 1000);
    let mut data = Vec::new();
    for _ in 0..200 {
        let x: f64 = r.random_range(-4.0..4.0);
        let a = if x.abs() < 2.0 { 1.0 } else { 0.25 };
        let y = 0.5 * x + r.random_range(-a..a);
        model.add_sample(&v1(x), &v1(y)).unwrap();
        data.push((x, y));
    }
    model.fit().unwrap();
    (model, data)
}

/// Away from the jumps at |x| = 2 (by more than `JUMP_ZONE`, since a network cannot jump
/// infinitely fast), ΔF averaged over the inner and the outer region must be within 0.15 of
/// the asymmetric optimum a / (1 + √β), and the fraction of training errors below ΔF within
/// 0.08 of 1 / (1 + √β); F must follow 0.5 x. (Pointwise, ΔF also follows F's own
/// overfitting of the noise: where nearby samples' noise happens to agree, F bends toward
/// them and ΔF shrinks there.)
const JUMP_ZONE: f64 = 0.15;

fn away(x: f64) -> bool {
    (x.abs() - 2.0).abs() >= JUMP_ZONE
}

fn check_envelope(beta: f64, seed: u64) {
    let (model, data) = noisy_linear_model(beta, seed);
    let k = 1.0 / (1.0 + beta.sqrt());
    let region_mean = |lo: f64, hi: f64| {
        let xs: Vec<f64> = (0..=78)
            .map(|i| -3.9 + 0.1 * i as f64)
            .filter(|x| (lo..hi).contains(&x.abs()) && away(*x))
            .collect();
        xs.iter()
            .map(|&x| model.predict_error(&v1(x)).unwrap()[0])
            .sum::<f64>()
            / xs.len() as f64
    };
    let (inner, outer) = (region_mean(0.0, 2.0), region_mean(2.0, 4.0));
    println!(
        "β {beta}: mean ΔF inside {inner:.3} (optimum {k:.3}), outside {outer:.3} (optimum {:.3})",
        0.25 * k
    );
    assert!(
        (inner - k).abs() <= 0.15,
        "β {beta}: ΔF inside {inner:.3}, optimum {k:.3}"
    );
    assert!(
        (outer - 0.25 * k).abs() <= 0.15,
        "β {beta}: ΔF outside {outer:.3}, optimum {:.3}",
        0.25 * k
    );
    let sq: f64 = (0..=70)
        .map(|i| -3.5 + 0.1 * i as f64)
        .map(|x| (model.predict_mean(&v1(x)).unwrap()[0] - 0.5 * x).powi(2))
        .sum();
    let rms = (sq / 71.0).sqrt();
    assert!(rms < 0.25, "F is {rms:.3} (rms) away from 0.5 x");
    let away_data: Vec<&(f64, f64)> = data.iter().filter(|(x, _)| away(*x)).collect();
    let below = away_data
        .iter()
        .filter(|(x, y)| {
            (y - model.predict_mean(&v1(*x)).unwrap()[0]).abs()
                <= model.predict_error(&v1(*x)).unwrap()[0]
        })
        .count() as f64
        / away_data.len() as f64;
    println!("β {beta}: fraction of |Δy| below ΔF = {below:.3} (optimum {k:.3})");
    assert!(
        (below - k).abs() <= 0.08,
        "β {beta}: fraction below ΔF {below:.3}, expected {k:.3}"
    );
}

#[test]
fn error_network_tracks_the_asymmetric_optimum() {
    check_envelope(0.1, 1);
}

#[test]
fn error_network_optimum_moves_with_beta() {
    check_envelope(0.3, 2);
}

/// Fig. 3: a step function learned from 100 noisy samples.
#[test]
fn step_function_and_its_smoothed_expectation() {
    let params = NnConfig::paper_training()
        .with_hidden(&[200, 200])
        .with_seed(3);
    let mut model = NnModel::new(1, 1, params).unwrap();
    let mut r = rng(33);
    for _ in 0..100 {
        let x: f64 = r.random_range(-3.0..3.0);
        let y = if x > 0.0 { 1.0 } else { 0.0 } + r.random_range(-0.1..0.1);
        model.add_sample(&v1(x), &v1(y)).unwrap();
    }
    model.fit().unwrap();
    let grid: Vec<f64> = (0..=120).map(|i| -3.0 + 0.05 * i as f64).collect();
    let mut prev = f64::NEG_INFINITY;
    let (mut peak_x, mut peak) = (0.0, f64::NEG_INFINITY);
    for &x in &grid {
        if x.abs() > 0.3 {
            let f = model.predict_mean(&v1(x)).unwrap()[0];
            assert!(
                (f - if x > 0.0 { 1.0 } else { 0.0 }).abs() < 0.15,
                "F({x:.2}) = {f:.3}"
            );
        }
        let g = Gaussian::isotropic(v1(x), 0.25).unwrap();
        let p = model
            .predict_with(&g, Propagation::Diagonal, Some(nnddp::MeanGradient::Exact))
            .unwrap();
        let (e, slope) = (p.mean[0], p.jacobian.unwrap()[(0, 0)]);
        // A smooth ramp: non-decreasing (to a small tolerance), bounded by the step's levels.
        assert!(
            e >= prev - 0.02,
            "E[y] decreases at x = {x:.2}: {e:.3} < {prev:.3}"
        );
        assert!((-0.15..=1.15).contains(&e));
        prev = e;
        if slope > peak {
            (peak_x, peak) = (x, slope);
        }
    }
    assert!(
        peak_x.abs() <= 0.3,
        "gradient peaks at {peak_x}, not at the step"
    );
    // Smoothing spreads the step: the slope of E[y] stays far below F's own steepest slope.
    let steepest = grid
        .iter()
        .map(|&x| {
            model
                .predict_with(
                    &Gaussian::point(v1(x)).unwrap(),
                    Propagation::Diagonal,
                    Some(nnddp::MeanGradient::Exact),
                )
                .unwrap()
                .jacobian
                .unwrap()[(0, 0)]
        })
        .fold(0.0, f64::max);
    println!("peak slope of E[y] {peak:.3} at {peak_x:.2}; steepest slope of F {steepest:.3}");
    assert!(
        peak < 0.5 * steepest,
        "E[y] slope {peak} is not smoothed (F: {steepest})"
    );
    // The diagonal mode shifts the ramp for a 1-D input (all first-layer units are perfectly
    // correlated); the correlated mode centres it at the step.
    let at = |x: f64| {
        model
            .predict_with(
                &Gaussian::isotropic(v1(x), 0.25).unwrap(),
                Propagation::Correlated,
                None,
            )
            .unwrap()
            .mean[0]
    };
    assert!(
        at(-2.0) < 0.1 && at(2.0) > 0.9 && (at(0.0) - 0.5).abs() < 0.2,
        "ramp {} {} {}",
        at(-2.0),
        at(0.0),
        at(2.0)
    );
}

#[test]
fn same_seed_same_model_and_warm_start_continues() {
    let make = || {
        let mut params = NnConfig::paper_training()
            .with_hidden(&[32, 32])
            .with_seed(9);
        params.train.max_updates = 400;
        let mut m = NnModel::new(2, 1, params).unwrap();
        let mut r = rng(10);
        for _ in 0..30 {
            let x: DVector<f64> = DVector::from_fn(2, |_, _| r.random_range(-1.0..1.0));
            let y = DVector::from_element(1, (2.0 * x[0]).sin() + x[1] * x[1]);
            m.add_sample(&x, &y).unwrap();
        }
        m.fit().unwrap();
        m
    };
    let (a, b) = (make(), make());
    assert_eq!(a.to_json().unwrap(), b.to_json().unwrap());
    // Warm start: a second fit on the same data starts from the first fit's loss.
    let mut c = a.clone();
    let first = c.fit().unwrap();
    let mut fresh_params = a.params().clone();
    fresh_params.train.max_updates = 1;
    let mut fresh = NnModel::new(2, 1, fresh_params).unwrap();
    for (x, y) in a.samples() {
        fresh.add_sample(x, y).unwrap();
    }
    let cold = fresh.fit().unwrap();
    assert!(
        first.final_loss < 0.5 * cold.final_loss,
        "warm {} vs cold {}",
        first.final_loss,
        cold.final_loss
    );
}

#[test]
fn adam_also_learns() {
    let mut params = NnConfig::paper_training()
        .with_hidden(&[32, 32])
        .with_seed(4);
    params.train.optimizer = Optimizer::ADAM;
    params.train.max_updates = 2000;
    let mut m = NnModel::new(1, 1, params).unwrap();
    for i in 0..50 {
        let x: f64 = -2.0 + 4.0 * i as f64 / 49.0;
        m.add_sample(&v1(x), &v1(x.sin())).unwrap();
    }
    m.fit().unwrap();
    let worst = (0..20)
        .map(|i| -1.8f64 + 0.19 * i as f64)
        .map(|x| (m.predict_mean(&v1(x)).unwrap()[0] - x.sin()).abs())
        .fold(0.0, f64::max);
    assert!(worst < 0.1, "Adam fit error {worst}");
    assert!(m.can_predict());
}

#[test]
fn weight_decay_shrinks_the_weights_and_is_validated() {
    let norm = |decay: f64| {
        let mut params = NnConfig::paper_training().with_hidden(&[32]).with_seed(5);
        params.train.weight_decay = decay;
        params.train.max_updates = 1000;
        params.train.stop = nnddp::nn::StopRule::None;
        let mut m = NnModel::new(1, 1, params).unwrap();
        for i in 0..20 {
            let x = i as f64 / 10.0 - 1.0;
            m.add_sample(&v1(x), &v1(x * x)).unwrap();
        }
        m.fit().unwrap();
        m.mean_net()
            .layers()
            .iter()
            .map(|l| l.weights().norm_squared())
            .sum::<f64>()
    };
    assert!(norm(0.05) < 0.8 * norm(0.0));
    let mut params = NnConfig::paper_training();
    params.train.weight_decay = -1.0;
    assert!(matches!(
        NnModel::new(1, 1, params),
        Err(nnddp::Error::InvalidParameter { .. })
    ));
}
