//! [`Clipped`]: moments against Monte Carlo, the Jacobian and the adjoint against central
//! differences, unbounded outputs unchanged, bad ranges refused.

use nalgebra::{DMatrix, DVector};
use nnddp::analytic::LinearModel;
use nnddp::{Clipped, Gaussian, ProcessModel, StateRange};
use rand_distr::{Distribution, StandardNormal};

use super::adjoint::{check_model, trained_nn};
use crate::support::{finite_difference, rng};

const INF: f64 = f64::INFINITY;

/// `y = A x + b + ξ`, three correlated outputs.
fn linear() -> LinearModel {
    let a = DMatrix::from_row_slice(3, 2, &[1.0, -0.5, 0.3, 0.8, -0.4, 0.6]);
    let noise =
        DMatrix::from_row_slice(3, 3, &[0.04, 0.01, 0.0, 0.01, 0.09, 0.02, 0.0, 0.02, 0.05]);
    LinearModel::with_noise(a, DVector::from_vec(vec![0.1, -0.2, 0.0]), noise).unwrap()
}

/// Bounds that cut into every output's mass at the input below: amounts `≥ 0`, a box,
/// and an unbounded output.
fn range() -> StateRange {
    StateRange::new(
        DVector::from_vec(vec![0.0, -0.3, f64::NEG_INFINITY]),
        DVector::from_vec(vec![INF, 0.2, INF]),
    )
    .unwrap()
}

fn input() -> Gaussian {
    let cov = DMatrix::from_row_slice(2, 2, &[0.05, 0.01, 0.01, 0.03]);
    Gaussian::new(DVector::from_vec(vec![0.05, 0.1]), cov).unwrap()
}

#[test]
fn clipped_moments_match_monte_carlo() {
    let model = Clipped::new(linear(), range()).unwrap();
    let x = input();
    let p = model.predict(&x, false).unwrap();
    // The inner output is exactly Gaussian: sample it and clip.
    let inner = linear().predict(&x, false).unwrap();
    let l = inner.cov.clone().cholesky().unwrap().l();
    let (lo, hi) = (range().lower().clone(), range().upper().clone());
    let mut r = rng(5);
    let n = 400_000;
    let samples: Vec<DVector<f64>> = (0..n)
        .map(|_| {
            let z = DVector::from_fn(3, |_, _| StandardNormal.sample(&mut r));
            let y = &inner.mean + &l * z;
            DVector::from_fn(3, |i, _| y[i].clamp(lo[i], hi[i]))
        })
        .collect();
    let mean = samples.iter().sum::<DVector<f64>>() / n as f64;
    let cov = samples
        .iter()
        .map(|s| (s - &mean) * (s - &mean).transpose())
        .sum::<DMatrix<f64>>()
        / (n as f64 - 1.0);
    for i in 0..3 {
        let se = (cov[(i, i)] / n as f64).sqrt();
        assert!(
            (p.mean[i] - mean[i]).abs() < 4.0 * se,
            "mean {i}: {} vs {}",
            p.mean[i],
            mean[i]
        );
        // The variance's standard error is at most about √(2/n) var for a clipped normal.
        let var_se = cov[(i, i)] * (2.0 / n as f64).sqrt();
        assert!(
            (p.cov[(i, i)] - cov[(i, i)]).abs() < 5.0 * var_se,
            "var {i}"
        );
    }
    // Exact when one output of the pair is unbounded (output 2): Stein's lemma.
    for i in 0..2 {
        let se = (cov[(i, i)] * cov[(2, 2)] / n as f64).sqrt();
        assert!((p.cov[(i, 2)] - cov[(i, 2)]).abs() < 5.0 * se, "cov {i},2");
    }
    assert!(p.cov.clone().symmetric_eigenvalues().min() >= 0.0);
}

#[test]
fn clipped_jacobian_matches_central_differences() {
    // The bound at the output's mean, so that it cuts the mass in half.
    let nn = trained_nn(3, 2, 11);
    let centre = nn
        .predict(&Gaussian::point(DVector::zeros(3)).unwrap(), false)
        .unwrap()
        .mean;
    let range = StateRange::new(centre, DVector::from_element(2, INF)).unwrap();
    let model = Clipped::new(nn, range).unwrap();
    let cov = DMatrix::identity(3, 3) * 0.02;
    let x = Gaussian::new(DVector::from_vec(vec![0.05, -0.1, 0.02]), cov.clone()).unwrap();
    let j = model.predict(&x, true).unwrap().jacobian.unwrap();
    let mean_at = |m: &DVector<f64>| {
        let g = Gaussian::new(m.clone(), cov.clone()).unwrap();
        model.predict(&g, false).unwrap().mean
    };
    let fd = finite_difference(mean_at, x.mean(), 1e-5);
    let err = (&j - &fd).amax() / fd.amax();
    assert!(err < 1e-6, "Jacobian rel. error {err:e}\n{j}\n{fd}");
    // Its point prediction is the prediction of the point, mean and Jacobian.
    let point = x.mean().clone();
    let pp = model.predict_point(&point, true).unwrap();
    let full = model
        .predict(&Gaussian::point(point).unwrap(), true)
        .unwrap();
    assert_eq!(pp.mean, full.mean);
    assert_eq!(pp.jacobian, full.jacobian);
}

#[test]
fn clipped_adjoints_match_differences() {
    let worst_linear = check_model(&Clipped::new(linear(), range()).unwrap(), 0.1, 1e-6);
    let nn = trained_nn(3, 2, 11);
    let centre = nn
        .predict(&Gaussian::point(DVector::zeros(3)).unwrap(), false)
        .unwrap()
        .mean;
    let range = StateRange::new(
        DVector::from_vec(vec![centre[0] - 0.05, f64::NEG_INFINITY]),
        DVector::from_vec(vec![INF, centre[1] + 0.05]),
    )
    .unwrap();
    let worst_nn = check_model(&Clipped::new(nn, range).unwrap(), 0.05, 1e-6);
    println!("clipped adjoints: linear {worst_linear:.2e}, network {worst_nn:.2e}");
}

#[test]
fn unbounded_outputs_pass_through_and_bad_ranges_are_refused() {
    let open = StateRange::new(
        DVector::from_element(3, -INF),
        DVector::from_element(3, INF),
    );
    let model = Clipped::new(linear(), open.unwrap()).unwrap();
    let x = input();
    let (clipped, plain) = (
        model.predict(&x, true).unwrap(),
        linear().predict(&x, true).unwrap(),
    );
    assert_eq!(clipped, plain);
    let bad = [
        (vec![0.0, 1.0], vec![INF]),
        (vec![1.0], vec![1.0]),
        (vec![f64::NAN], vec![1.0]),
        (vec![INF], vec![INF]),
        (vec![-INF], vec![-INF]),
    ];
    for (l, h) in bad {
        assert!(StateRange::new(DVector::from_vec(l), DVector::from_vec(h)).is_err());
    }
    let wrong = Clipped::new(linear(), StateRange::non_negative(2));
    assert!(matches!(wrong, Err(nnddp::Error::DimensionMismatch { .. })));
}
