//! The reference of `python/tests/test_parity.py`: a network fitted in Rust on fixed data
//! and seed, and its predictions, which the Python package must reproduce bit for bit on
//! the same machine. With `NNDDP_PARITY_OUT=<file>` this test writes them there (the
//! Python test runs it so); it always checks that two fits give the same bits.

use nnddp::nalgebra::{DMatrix, DVector};
use nnddp::nn::{NnConfig, NnModel};
use nnddp::{Gaussian, LearningModel, ProcessModel};
use serde_json::json;

/// The samples: `x_i = (sin 0.7i, cos 1.3i)`, `y = (x₀x₁ + ½x₀, sin x₁)`.
pub fn samples() -> (Vec<DVector<f64>>, Vec<DVector<f64>>) {
    (0..40)
        .map(|i| {
            let t = i as f64;
            let x = DVector::from_vec(vec![(0.7 * t).sin(), (1.3 * t).cos()]);
            let y = DVector::from_vec(vec![x[0] * x[1] + 0.5 * x[0], x[1].sin()]);
            (x, y)
        })
        .unzip()
}

fn fixture() -> serde_json::Value {
    let mut params = NnConfig::default().with_hidden(&[16, 16]).with_seed(5);
    params.train.max_updates = 400;
    let mut model = NnModel::new(2, 2, params.clone()).unwrap();
    let (xs, ys) = samples();
    for (x, y) in xs.iter().zip(&ys) {
        model.add_sample(x, y).unwrap();
    }
    model.fit().unwrap();
    let queries: Vec<Vec<f64>> = (0..5)
        .map(|k| vec![0.3 * k as f64 - 0.6, 0.1 * k as f64])
        .collect();
    let predictions: Vec<_> = queries
        .iter()
        .map(|q| {
            let x = Gaussian::new(DVector::from_vec(q.clone()), DMatrix::identity(2, 2) * 0.01).unwrap();
            let p = model.predict(&x, true).unwrap();
            let rows = |m: &DMatrix<f64>| (0..m.nrows()).map(|i| m.row(i).iter().copied().collect::<Vec<_>>()).collect::<Vec<_>>();
            json!({"mean": p.mean.as_slice(), "cov": rows(&p.cov), "jacobian": rows(&p.jacobian.unwrap())})
        })
        .collect();
    let x: Vec<&[f64]> = xs.iter().map(|v| v.as_slice()).collect();
    let y: Vec<&[f64]> = ys.iter().map(|v| v.as_slice()).collect();
    json!({"hidden": [16, 16], "seed": 5, "max_updates": 400, "x": x, "y": y,
           "queries": queries, "query_var": 0.01, "predictions": predictions})
}

#[test]
fn the_python_parity_reference_is_deterministic() {
    let text = serde_json::to_string_pretty(&fixture()).unwrap();
    assert_eq!(text, serde_json::to_string_pretty(&fixture()).unwrap());
    if let Some(path) = std::env::var_os("NNDDP_PARITY_OUT") {
        std::fs::write(path, text).unwrap();
    }
}
