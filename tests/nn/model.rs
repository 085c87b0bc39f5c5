//! The combined model: errors, JSON, imported weights, scaling of predictions.

use nalgebra::{DMatrix, DVector, dmatrix, dvector};
use nnddp::nn::{Layer, MeanGradient, Mlp, NnConfig, NnModel, Propagation};
use nnddp::{Error, Gaussian, LearningModel, ProcessModel};
use rand::RngExt;

use crate::support::{finite_difference, rel_max_error, rng};

fn small_params(seed: u64) -> NnConfig {
    let mut p = NnConfig::paper_training()
        .with_hidden(&[24, 24])
        .with_seed(seed);
    p.train.max_updates = 300;
    p
}

/// A fitted 3 → 2 model on a smooth function with output scales far from 1.
fn fitted(seed: u64) -> NnModel {
    let mut m = NnModel::new(3, 2, small_params(seed)).unwrap();
    let mut r = rng(seed);
    for _ in 0..40 {
        let x: DVector<f64> = DVector::from_fn(3, |_, _| r.random_range(-2.0..2.0));
        let y = dvector![100.0 * x[0].sin() + 5.0 * x[1], 0.01 * x[2] * x[0] - 3.0];
        m.add_sample(&x, &y).unwrap();
    }
    m.fit().unwrap();
    m
}

#[test]
fn predicts_only_after_enough_samples() {
    let mut m = NnModel::new(1, 1, small_params(1)).unwrap();
    let x = Gaussian::point(dvector![0.0]).unwrap();
    assert!(matches!(
        m.predict(&x, false),
        Err(Error::NotEnoughSamples {
            needed: 3,
            got: 0,
            ..
        })
    ));
    assert!(matches!(m.fit(), Err(Error::NotEnoughSamples { .. })));
    // One sample, then duplicates of it: fits without NaN, predicts from the third on.
    m.add_sample(&dvector![0.5], &dvector![1.0]).unwrap();
    m.fit().unwrap();
    assert!(!m.can_predict());
    m.add_sample(&dvector![0.5], &dvector![1.0]).unwrap();
    m.add_sample(&dvector![0.5], &dvector![1.0]).unwrap();
    m.fit().unwrap();
    assert!(m.can_predict());
    let p = m
        .predict(&Gaussian::isotropic(dvector![0.5], 0.01).unwrap(), true)
        .unwrap();
    assert!(
        p.mean
            .iter()
            .chain(p.cov.iter())
            .chain(p.jacobian.unwrap().iter())
            .all(|v| v.is_finite())
    );
    assert!((p.mean[0] - 1.0).abs() < 0.2, "{}", p.mean[0]);
}

#[test]
fn bad_input_gives_typed_errors() {
    let mut m = fitted(2);
    let e = m
        .add_sample(&dvector![1.0, 2.0], &dvector![0.0, 0.0])
        .unwrap_err();
    assert!(
        matches!(
            e,
            Error::DimensionMismatch {
                expected: 3,
                got: 2,
                ..
            }
        ),
        "{e}"
    );
    let e = m
        .add_sample(&dvector![1.0, f64::NAN, 0.0], &dvector![0.0, 0.0])
        .unwrap_err();
    assert!(matches!(e, Error::NonFinite { .. }), "{e}");
    let e = m
        .predict(&Gaussian::point(dvector![1.0]).unwrap(), false)
        .unwrap_err();
    assert!(matches!(e, Error::DimensionMismatch { .. }), "{e}");
    let e = m
        .predict_mean(&dvector![f64::INFINITY, 0.0, 0.0])
        .unwrap_err();
    assert!(matches!(e, Error::NonFinite { .. }), "{e}");
    let n = m.num_samples();
    assert_eq!(n, 40, "failed adds leave the data unchanged");

    let mut p = small_params(0);
    p.error_beta = 1.5;
    assert!(matches!(
        NnModel::new(1, 1, p),
        Err(Error::InvalidParameter { .. })
    ));
    let mut p = small_params(0);
    p.train.dropout = 1.0;
    assert!(matches!(
        NnModel::new(1, 1, p),
        Err(Error::InvalidParameter { .. })
    ));
    assert!(matches!(
        NnModel::new(1, 1, small_params(0).with_hidden(&[4, 0])),
        Err(Error::InvalidParameter { .. })
    ));
    assert!(matches!(
        NnModel::new(0, 1, small_params(0)),
        Err(Error::InvalidParameter { .. })
    ));
    let mut p = small_params(0);
    p.train.batch_size = 0;
    assert!(matches!(
        NnModel::new(1, 1, p),
        Err(Error::InvalidParameter { .. })
    ));
}

#[test]
fn json_round_trip_is_exact() {
    let m = fitted(3);
    let json = m.to_json().unwrap();
    let back = NnModel::from_json(&json).unwrap();
    assert_eq!(back, m);
    assert_eq!(back.to_json().unwrap(), json);
    let x = Gaussian::isotropic(dvector![0.1, -0.3, 0.7], 0.04).unwrap();
    assert_eq!(
        back.predict(&x, true).unwrap(),
        m.predict(&x, true).unwrap()
    );
    // The loaded model keeps learning exactly as the original would.
    let (mut a, mut b) = (m.clone(), back);
    a.fit().unwrap();
    b.fit().unwrap();
    assert_eq!(a.to_json().unwrap(), b.to_json().unwrap());
    let dir = std::env::temp_dir().join(format!("nnddp-model-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("model.json");
    a.save(&path).unwrap();
    assert_eq!(NnModel::load(&path).unwrap(), a);
    assert!(matches!(
        NnModel::load(dir.join("missing.json")),
        Err(Error::Io(_))
    ));
}

#[test]
fn bad_json_gives_serialization_errors() {
    let good: serde_json::Value = serde_json::from_str(&fitted(4).to_json().unwrap()).unwrap();
    let mutate = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v = good.clone();
        f(&mut v);
        NnModel::from_json(&v.to_string())
    };
    type Mutation = Box<dyn Fn(&mut serde_json::Value)>;
    let cases: Vec<(&str, Mutation)> = vec![
        ("format", Box::new(|v| v["format"] = "other".into())),
        (
            "ragged weights",
            Box::new(|v| {
                v["mean_net"]["layers"][0]["weights"][0]
                    .as_array_mut()
                    .unwrap()
                    .pop()
                    .map(|_| ())
                    .unwrap()
            }),
        ),
        (
            "bias length",
            Box::new(|v| {
                v["mean_net"]["layers"][1]["bias"]
                    .as_array_mut()
                    .unwrap()
                    .push(0.0.into())
            }),
        ),
        (
            "null weight",
            Box::new(|v| v["error_net"]["layers"][0]["weights"][0][0] = serde_json::Value::Null),
        ),
        (
            "hidden mismatch",
            Box::new(|v| v["params"]["hidden"] = serde_json::json!([24, 25])),
        ),
        (
            "data width",
            Box::new(|v| v["inputs"][0].as_array_mut().unwrap().push(1.0.into())),
        ),
        (
            "scale",
            Box::new(|v| v["output_scaling"]["scale"][0] = (-1.0).into()),
        ),
        ("beta", Box::new(|v| v["params"]["error_beta"] = 2.0.into())),
    ];
    for (name, f) in &cases {
        let e = mutate(f.as_ref()).unwrap_err();
        assert!(matches!(e, Error::Serialization(_)), "{name}: {e:?}");
    }
    // Not JSON at all: malformed, with the parser's error kept as the source.
    match NnModel::from_json("{not json") {
        Err(e @ Error::Malformed { .. }) => {
            let source = std::error::Error::source(&e).expect("the parser's error");
            assert!(source.to_string().contains("line 1"), "{source}");
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        NnModel::from_json("{}"),
        Err(Error::Serialization(_))
    ));
}

#[test]
fn imported_weights_predict_as_written() {
    let mean_net = Mlp::from_layers(vec![
        Layer::new(dmatrix![1.0; -1.0], dvector![0.0, 0.5]).unwrap(),
        Layer::new(dmatrix![2.0, 3.0], dvector![-1.0]).unwrap(),
    ])
    .unwrap();
    let error_net = Mlp::from_layers(vec![
        Layer::new(dmatrix![0.0; 0.0], dvector![0.0, 0.0]).unwrap(),
        Layer::new(dmatrix![0.0, 0.0], dvector![0.25]).unwrap(),
    ])
    .unwrap();
    let m = NnModel::from_networks(mean_net, error_net, NnConfig::paper()).unwrap();
    // F(0.2) = 2 relu(0.2) + 3 relu(0.3) − 1 = 0.3; ΔF = 0.25 so Q = 0.0625.
    let p = m
        .predict(&Gaussian::point(dvector![0.2]).unwrap(), true)
        .unwrap();
    assert!((p.mean[0] - 0.3).abs() < 1e-15);
    assert!((p.cov[(0, 0)] - 0.0625).abs() < 1e-15);
    assert_eq!(p.jacobian.unwrap()[(0, 0)], 2.0 - 3.0);
    let e = Mlp::from_layers(vec![
        Layer::new(DMatrix::zeros(2, 1), DVector::zeros(2)).unwrap(),
        Layer::new(DMatrix::zeros(1, 3), DVector::zeros(1)).unwrap(),
    ])
    .unwrap_err();
    assert!(
        matches!(
            e,
            Error::DimensionMismatch {
                expected: 2,
                got: 3,
                ..
            }
        ),
        "{e}"
    );
    assert!(matches!(
        Layer::new(DMatrix::zeros(2, 2), DVector::zeros(3)),
        Err(Error::DimensionMismatch { .. })
    ));
}

#[test]
fn jacobians_in_raw_units_match_finite_differences() {
    let m = fitted(5);
    let mu = dvector![0.3, -0.4, 1.1];
    let cov = DMatrix::from_diagonal(&dvector![0.04, 0.09, 0.01]);
    for (mode, grad, tol) in [
        (Propagation::Diagonal, MeanGradient::Exact, 1e-5),
        (Propagation::Diagonal, MeanGradient::Paper, 0.1),
        (Propagation::Correlated, MeanGradient::Paper, 0.1),
    ] {
        let x = Gaussian::new(mu.clone(), cov.clone()).unwrap();
        let j = m
            .predict_with(&x, mode, Some(grad))
            .unwrap()
            .jacobian
            .unwrap();
        let mean = |v: &DVector<f64>| {
            m.predict_with(&Gaussian::new(v.clone(), cov.clone()).unwrap(), mode, None)
                .unwrap()
                .mean
        };
        // Each output row is compared on its own scale (they differ by 10⁴).
        let fd = finite_difference(mean, &mu, 1e-5);
        for r in 0..2 {
            let err = rel_max_error(&j.rows(r, 1).into_owned(), &fd.rows(r, 1).into_owned());
            assert!(err < tol, "{mode:?}/{grad:?} row {r}: {err:e}");
        }
    }
}

#[test]
fn point_prediction_covariance_is_the_error_model() {
    let m = fitted(6);
    let x = dvector![0.2, 0.1, -0.5];
    let p = m
        .predict(&Gaussian::point(x.clone()).unwrap(), false)
        .unwrap();
    let e = m.predict_error(&x).unwrap();
    let q = DMatrix::from_diagonal(&e.component_mul(&e));
    assert!((&p.cov - &q).amax() <= 1e-14 * q.amax(), "{} vs {q}", p.cov);
    assert_eq!(p.mean, m.predict_mean(&x).unwrap());
    // Input uncertainty only adds variance on top of Q.
    let q = m
        .predict(&Gaussian::isotropic(x, 0.09).unwrap(), false)
        .unwrap();
    assert!(q.cov[(0, 0)] > p.cov[(0, 0)] && q.cov[(1, 1)] > p.cov[(1, 1)]);
}

/// Regression: with standardisation, a model that saw one or two samples (zero std, floored)
/// folded its raw-trained networks into the first real statistics, amplifying their raw
/// residuals by 1/std; an output that barely varies then kept the loss in the hundreds and
/// ruined the other outputs (found in the pouring task, whose receiver displacement is ~1e-6
/// when nothing pushes it).
#[test]
fn low_variance_outputs_do_not_spoil_incremental_training() {
    let mut p = NnConfig::paper_training();
    p.train.max_updates = 500;
    let mut m = NnModel::new(5, 5, p).unwrap();
    let mut r = rng(1);
    let mut last = None;
    for _ in 0..20 {
        let x = DVector::from_fn(5, |_, _| r.random_range(-0.1..0.1));
        let y = DVector::from_fn(5, |j, _| if j >= 3 { x[j] } else { 1e-6 * x[j] });
        m.add_sample(&x, &y).unwrap();
        last = Some(m.fit().unwrap());
    }
    let loss = last.unwrap().final_loss;
    assert!(loss < 0.05, "normalised training loss {loss}");
    // The identity part generalises (20 samples in 5-D: modestly) better than zero.
    let (mut err, mut zero) = (0.0, 0.0);
    for _ in 0..50 {
        let x = DVector::from_fn(5, |_, _| r.random_range(-0.08..0.08));
        let p = m
            .predict(&Gaussian::point(x.clone()).unwrap(), false)
            .unwrap();
        err += (p.mean[3] - x[3]).abs() + (p.mean[4] - x[4]).abs();
        zero += x[3].abs() + x[4].abs();
    }
    assert!(
        err < 0.9 * zero,
        "mean error {err} vs {zero} for the zero predictor"
    );
}
