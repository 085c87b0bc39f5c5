//! The LWR baseline: exactness on linear data, accuracy, variances, gradients, edge cases.

use nalgebra::{DMatrix, DVector, dvector};
use nnddp::MeanGradient;
use nnddp::lwr::{LWR_FORMAT, Lwr, LwrConfig};
use nnddp::{Error, Gaussian, LearningModel, ProcessModel};
use rand::RngExt;

use crate::support::{finite_difference, rel_max_error, rng};

mod epistemic;

fn model_from(samples: &[(DVector<f64>, DVector<f64>)], params: LwrConfig) -> Lwr {
    let (dx, dy) = (samples[0].0.len(), samples[0].1.len());
    let mut m = Lwr::new(dx, dy, params).unwrap();
    for (x, y) in samples {
        m.add_sample(x, y).unwrap();
    }
    m.fit().unwrap();
    m
}

/// `n` samples of sin on [-3, 3], evenly spaced (the kernels of docs/method.md §6 are 0.7 times
/// the neighbour distance, so random gaps several spacings wide are barely covered: there
/// the ridge pulls the fit toward 0), with uniform noise of the given half-width.
fn sine_data(n: usize, noise: f64, seed: u64) -> Vec<(DVector<f64>, DVector<f64>)> {
    let mut r = rng(seed);
    (0..n)
        .map(|i| {
            let x = -3.0 + 6.0 * i as f64 / (n - 1) as f64;
            (
                dvector![x],
                dvector![x.sin() + r.random_range(-noise..=noise)],
            )
        })
        .collect()
}

#[test]
fn linear_data_is_reproduced_exactly_with_its_slope() {
    let mut r = rng(1);
    let a = DMatrix::from_row_slice(2, 3, &[1.5, -2.0, 0.5, 0.25, 3.0, -1.0]);
    let b = dvector![0.3, -0.7];
    let samples: Vec<_> = (0..40)
        .map(|_| {
            let x: DVector<f64> = DVector::from_fn(3, |_, _| r.random_range(-1.0..1.0));
            let y = &a * &x + &b;
            (x, y)
        })
        .collect();
    let m = model_from(
        &samples,
        LwrConfig {
            ridge: 1e-12,
            ..LwrConfig::default()
        },
    );
    for q in [dvector![0.1, 0.2, -0.3], dvector![-0.9, 0.5, 0.8]] {
        let p = m
            .predict(&Gaussian::point(q.clone()).unwrap(), true)
            .unwrap();
        let err = (&p.mean - (&a * &q + &b)).amax();
        println!("linear data, default ridge: max error {err:e}");
        assert!(err < 1e-9, "{}", p.mean);
        assert!((p.jacobian.unwrap() - &a).amax() < 1e-9);
        assert!(
            p.cov.amax() < 1e-12,
            "no residuals on exact data: {}",
            p.cov
        );
    }
}

#[test]
fn smooth_function_is_learned_and_variance_follows_the_noise() {
    let grid: Vec<f64> = (0..=50).map(|i| -2.5 + 0.1 * i as f64).collect();
    let error_of = |m: &Lwr| {
        grid.iter()
            .map(|&x| {
                (m.predict(&Gaussian::point(dvector![x]).unwrap(), false)
                    .unwrap()
                    .mean[0]
                    - x.sin())
                .abs()
            })
            .fold(0.0, f64::max)
    };
    let mean_var = |m: &Lwr| {
        grid.iter()
            .map(|&x| {
                m.predict(&Gaussian::point(dvector![x]).unwrap(), false)
                    .unwrap()
                    .cov[(0, 0)]
            })
            .sum::<f64>()
            / grid.len() as f64
    };
    let clean = model_from(&sine_data(100, 0.0, 2), LwrConfig::default());
    let err = error_of(&clean);
    assert!(err < 0.05, "max error on sin: {err}");
    let vars: Vec<f64> = [0.0, 0.05, 0.2]
        .iter()
        .map(|&noise| mean_var(&model_from(&sine_data(100, noise, 2), LwrConfig::default())))
        .collect();
    assert!(
        vars[0] < vars[1] && vars[1] < vars[2],
        "variance must grow with the noise: {vars:?}"
    );
}

#[test]
fn input_variance_adds_the_slope_term() {
    let m = model_from(&sine_data(100, 0.05, 3), LwrConfig::default());
    let at = |std: f64| {
        m.predict(
            &Gaussian::isotropic(dvector![0.4], std * std).unwrap(),
            true,
        )
        .unwrap()
    };
    let mut prev = at(0.0).cov[(0, 0)];
    for std in [0.05, 0.1, 0.2, 0.4] {
        let p = at(std);
        assert!(
            p.cov[(0, 0)] > prev,
            "variance must grow with the input variance"
        );
        prev = p.cov[(0, 0)];
    }
    // The input term is exactly slope² σ² on top of the residual term at the same kernel.
    let p = at(0.1);
    let slope = p.jacobian.unwrap()[(0, 0)];
    // Same kernel widening, so the residual term is shared: the difference between a full and
    // a diagonal input covariance with equal variances is zero in 1-D, and the residual term
    // equals the prediction minus slope² σ².
    let residual_term = p.cov[(0, 0)] - slope * slope * 0.01;
    let diag = m
        .predict_with(
            &Gaussian::diagonal(dvector![0.4], &dvector![0.01]).unwrap(),
            None,
        )
        .unwrap();
    assert!((diag.cov[(0, 0)] - p.cov[(0, 0)]).abs() < 1e-12 * p.cov[(0, 0)]);
    assert!(residual_term > 0.0 && residual_term < p.cov[(0, 0)]);
}

#[test]
fn gradients_against_finite_differences() {
    let mut r = rng(4);
    let samples: Vec<_> = (0..80)
        .map(|_| {
            let x: DVector<f64> = DVector::from_fn(2, |_, _| r.random_range(-2.0..2.0));
            let y = dvector![(x[0] * 1.3).sin() * x[1], x[0] * x[0] - 0.5 * x[1]];
            (x, y)
        })
        .collect();
    let m = model_from(&samples, LwrConfig::default());
    for std in [0.0, 0.2] {
        let mu = dvector![0.3, -0.6];
        let cov = DMatrix::from_diagonal_element(2, 2, std * std);
        let x = Gaussian::new(mu.clone(), cov.clone()).unwrap();
        let mean = |v: &DVector<f64>| {
            m.predict(&Gaussian::new(v.clone(), cov.clone()).unwrap(), false)
                .unwrap()
                .mean
        };
        let fd = finite_difference(mean, &mu, 1e-6);
        let exact = m
            .predict_with(&x, Some(MeanGradient::Exact))
            .unwrap()
            .jacobian
            .unwrap();
        assert!(
            rel_max_error(&exact, &fd) < 1e-6,
            "exact LWR gradient off by {:e}",
            rel_max_error(&exact, &fd)
        );
        // The paper's local slope ignores the kernels' motion: close, not equal.
        let slope = m
            .predict_with(&x, Some(MeanGradient::Paper))
            .unwrap()
            .jacobian
            .unwrap();
        let dev = rel_max_error(&slope, &fd);
        println!(
            "std {std}: local slope deviates from d E[y]/dμ by {:.1}% of max|grad|",
            100.0 * dev
        );
        assert!(
            dev > 1e-6,
            "the local slope should differ from the total derivative here"
        );
    }
}

#[test]
fn edge_cases_and_bad_input() {
    // One sample: below the default minimum, a typed error; allowed with min_samples = 1.
    let mut m = Lwr::new(1, 1, LwrConfig::default()).unwrap();
    assert!(matches!(m.fit(), Err(Error::NotEnoughSamples { .. })));
    m.add_sample(&dvector![1.0], &dvector![2.0]).unwrap();
    assert!(matches!(
        m.predict(&Gaussian::point(dvector![1.0]).unwrap(), false),
        Err(Error::NotEnoughSamples {
            needed: 3,
            got: 1,
            ..
        })
    ));
    assert_eq!(m.widths(), vec![1e6]);
    let mut one = Lwr::new(
        1,
        1,
        LwrConfig {
            min_samples: 1,
            ..LwrConfig::default()
        },
    )
    .unwrap();
    one.add_sample(&dvector![1.0], &dvector![2.0]).unwrap();
    let p = one
        .predict(&Gaussian::point(dvector![1.0]).unwrap(), true)
        .unwrap();
    assert!((p.mean[0] - 2.0).abs() < 1e-3 && p.cov[(0, 0)].is_finite());
    // Duplicate inputs: zero neighbour distance is clipped to the minimum width.
    for _ in 0..3 {
        m.add_sample(&dvector![1.0], &dvector![2.0]).unwrap();
    }
    assert!(m.widths().iter().all(|&w| w == 0.01));
    let p = m
        .predict(&Gaussian::point(dvector![1.0]).unwrap(), true)
        .unwrap();
    // Four identical samples: the ridge-regularised fit gives exactly 16 / (8 + λ).
    assert!(
        (p.mean[0] - 16.0 / (8.0 + 1e-4)).abs() < 1e-12,
        "{}",
        p.mean[0]
    );
    // Far away: every weight underflows; the fallback follows the nearest kernels, no NaN.
    let far = model_from(&sine_data(30, 0.0, 5), LwrConfig::default());
    let p = far
        .predict(&Gaussian::point(dvector![1e4]).unwrap(), true)
        .unwrap();
    let finite = p
        .mean
        .iter()
        .chain(p.cov.iter())
        .chain(p.jacobian.as_ref().unwrap().iter())
        .all(|v| v.is_finite());
    assert!(finite, "{p:?}");
    // Wrong dimensions and NaN.
    assert!(matches!(
        m.add_sample(&dvector![1.0, 2.0], &dvector![0.0]),
        Err(Error::DimensionMismatch { .. })
    ));
    assert!(matches!(
        m.add_sample(&dvector![f64::NAN], &dvector![0.0]),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        m.predict(&Gaussian::point(dvector![1.0, 2.0]).unwrap(), false),
        Err(Error::DimensionMismatch { .. })
    ));
    assert!(matches!(
        Lwr::new(
            1,
            1,
            LwrConfig {
                ridge: 0.0,
                ..LwrConfig::default()
            }
        ),
        Err(Error::InvalidParameter { .. })
    ));
    assert!(matches!(
        Lwr::new(
            1,
            1,
            LwrConfig {
                width_min: 2e6,
                ..LwrConfig::default()
            }
        ),
        Err(Error::InvalidParameter { .. })
    ));
}

#[test]
fn widths_follow_incremental_updates() {
    let mut m = Lwr::new(1, 1, LwrConfig::default()).unwrap();
    m.add_sample(&dvector![0.0], &dvector![0.0]).unwrap();
    m.add_sample(&dvector![1.0], &dvector![0.0]).unwrap();
    assert_eq!(m.widths(), vec![0.7, 0.7]);
    m.add_sample(&dvector![0.2], &dvector![0.0]).unwrap();
    let w = m.widths();
    assert!(
        (w[0] - 0.14).abs() < 1e-12 && (w[1] - 0.56).abs() < 1e-12 && (w[2] - 0.14).abs() < 1e-12,
        "{w:?}"
    );
}

#[test]
fn json_round_trip_and_validation() {
    let m = model_from(&sine_data(20, 0.1, 6), LwrConfig::default());
    let json = m.to_json().unwrap();
    let back = Lwr::from_json(&json).unwrap();
    assert_eq!(back, m);
    let q = Gaussian::isotropic(dvector![0.3], 0.01).unwrap();
    assert_eq!(
        back.predict(&q, true).unwrap(),
        m.predict(&q, true).unwrap()
    );
    let mut v: serde_json::Value = serde_json::from_str(&json).unwrap();
    v["inputs"][0] = serde_json::json!([1.0, 2.0]);
    assert!(matches!(
        Lwr::from_json(&v.to_string()),
        Err(Error::Serialization(_))
    ));
    let mut v: serde_json::Value = serde_json::from_str(&json).unwrap();
    v["format"] = LWR_FORMAT.replace("v1", "v0").into();
    assert!(matches!(
        Lwr::from_json(&v.to_string()),
        Err(Error::Serialization(_))
    ));
    assert!(matches!(Lwr::from_json("[]"), Err(Error::Serialization(_))));
    let dir = std::env::temp_dir().join(format!("nnddp-lwr-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    m.save(dir.join("lwr.json")).unwrap();
    assert_eq!(Lwr::load(dir.join("lwr.json")).unwrap(), m);
    assert!(matches!(
        Lwr::load(dir.join("missing.json")),
        Err(Error::Io(_))
    ));
}

/// LWR's settings saved when its Jacobian enum was its own (`LocalSlope`) still load, as
/// the paper's gradient of the one `MeanGradient`.
#[test]
fn lwr_settings_with_the_old_gradient_name_load_as_the_papers() {
    let mut json = serde_json::to_value(LwrConfig::default()).unwrap();
    assert_eq!(json["gradient"], "Paper");
    json["gradient"] = "LocalSlope".into();
    let params: LwrConfig = serde_json::from_value(json).unwrap();
    assert_eq!(params.gradient, MeanGradient::Paper);
    assert_eq!(params, LwrConfig::default());
}
