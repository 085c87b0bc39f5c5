//! Rewards: values, gradients and Hessians against finite differences, expectations against
//! Monte Carlo, typed errors.

use nalgebra::{DMatrix, DVector, dmatrix, dvector};
use nnddp::task::{ClosureReward, QuadraticReward, Reward};
use nnddp::{Error, Gaussian};
use rand_distr::{Distribution, StandardNormal};

use crate::support::{finite_difference, rel_max_error, rng};

fn quadratic() -> QuadraticReward {
    QuadraticReward::new(
        0.5,
        dvector![1.0, -0.5, 0.25],
        dvector![0.2, -0.1, 0.4],
        dmatrix![2.0, 0.3, 0.0; 0.3, 1.0, -0.2; 0.0, -0.2, 0.5],
    )
    .unwrap()
}

fn monte_carlo(reward: &dyn Reward, x: &Gaussian, n: usize) -> (f64, f64) {
    let l = x.cov().clone().cholesky().unwrap().l();
    let mut r = rng(7);
    let values: Vec<f64> = (0..n)
        .map(|_| {
            let z = DVector::from_fn(x.dim(), |_, _| {
                <StandardNormal as Distribution<f64>>::sample(&StandardNormal, &mut r)
            });
            reward.value(&(x.mean() + &l * z)).unwrap()
        })
        .collect();
    let mean = values.iter().sum::<f64>() / n as f64;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n as f64 - 1.0);
    (mean, var)
}

#[test]
fn quadratic_reward_is_exact() {
    let q = quadratic();
    let x0 = dvector![0.5, 0.3, -0.7];
    let fd = finite_difference(|v| DVector::from_element(1, q.value(v).unwrap()), &x0, 1e-6);
    assert!(
        rel_max_error(
            &DMatrix::from_row_slice(1, 3, q.gradient(&x0).unwrap().as_slice()),
            &fd
        ) < 1e-8
    );
    let fd_h = finite_difference(|v| q.gradient(v).unwrap(), &x0, 1e-6);
    assert!(rel_max_error(&q.hessian(&x0).unwrap(), &fd_h) < 1e-8);
    // E and var of a quadratic form of a Gaussian, against 2·10⁵ samples.
    let x = Gaussian::new(
        x0,
        dmatrix![0.09, 0.02, 0.0; 0.02, 0.04, 0.01; 0.0, 0.01, 0.16],
    )
    .unwrap();
    let m = q.expected(&x).unwrap();
    let n = 200_000;
    let (mc_mean, mc_var) = monte_carlo(&q, &x, n);
    let se = (mc_var / n as f64).sqrt();
    assert!(
        (m.mean - mc_mean).abs() < 4.0 * se,
        "{} vs {mc_mean} ± {se}",
        m.mean
    );
    assert!(
        (m.variance / mc_var - 1.0).abs() < 0.02,
        "{} vs {mc_var}",
        m.variance
    );
    // A point state: the reward itself, no variance.
    let p = q
        .expected(&Gaussian::point(dvector![0.5, 0.3, -0.7]).unwrap())
        .unwrap();
    assert_eq!(
        (p.mean, p.variance),
        (q.value(&dvector![0.5, 0.3, -0.7]).unwrap(), 0.0)
    );
}

#[test]
fn closure_reward_differences_its_gradient() {
    let value = |x: &DVector<f64>| (x[0] * 2.0).sin() * x[1] - x[1] * x[1];
    let gradient = |x: &DVector<f64>| {
        dvector![
            2.0 * (x[0] * 2.0).cos() * x[1],
            (x[0] * 2.0).sin() - 2.0 * x[1]
        ]
    };
    let r = ClosureReward::new(2, value, gradient).unwrap();
    let x0 = dvector![0.3, -0.8];
    let exact =
        dmatrix![-4.0 * (0.6f64).sin() * -0.8, 2.0 * (0.6f64).cos(); 2.0 * (0.6f64).cos(), -2.0];
    assert!(rel_max_error(&r.hessian(&x0).unwrap(), &exact) < 1e-8);
    let with_h = ClosureReward::new(2, value, gradient)
        .unwrap()
        .with_hessian(move |_| exact.clone());
    // The second-order expectation is close to Monte Carlo for a small spread.
    let x = Gaussian::isotropic(x0, 0.0025).unwrap();
    let (a, b) = (r.expected(&x).unwrap(), with_h.expected(&x).unwrap());
    assert!((a.mean - b.mean).abs() < 1e-9 && (a.variance - b.variance).abs() < 1e-9);
    let n = 200_000;
    let (mc_mean, mc_var) = monte_carlo(&r, &x, n);
    assert!(
        (a.mean - mc_mean).abs() < 4.0 * (mc_var / n as f64).sqrt() + 1e-4,
        "{} vs {mc_mean}",
        a.mean
    );
    assert!(
        (a.variance / mc_var - 1.0).abs() < 0.03,
        "{} vs {mc_var}",
        a.variance
    );
}

#[test]
fn linear_and_target_rewards() {
    // Poured minus a spill penalty: R = a_rcv − 100 a_spill.
    let pour = QuadraticReward::linear(0.0, dvector![1.0, -100.0]).unwrap();
    assert_eq!(pour.value(&dvector![0.3, 0.01]).unwrap(), 0.3 - 1.0);
    let x = Gaussian::diagonal(dvector![0.3, 0.01], &dvector![0.01, 0.0001]).unwrap();
    let m = pour.expected(&x).unwrap();
    assert!(
        (m.mean - (0.3 - 1.0)).abs() < 1e-12 && (m.variance - (0.01 + 1e4 * 1e-4)).abs() < 1e-12
    );
    let target = QuadraticReward::target(dvector![1.0, 2.0], &dvector![1.0, 0.5]).unwrap();
    assert_eq!(target.value(&dvector![1.0, 2.0]).unwrap(), 0.0);
    assert_eq!(
        target.value(&dvector![2.0, 0.0]).unwrap(),
        -(1.0 + 0.5 * 4.0)
    );
}

#[test]
fn bad_rewards_and_states_give_typed_errors() {
    let q = quadratic();
    assert!(matches!(
        q.value(&dvector![1.0]),
        Err(Error::DimensionMismatch {
            expected: 3,
            got: 1,
            ..
        })
    ));
    assert!(matches!(
        q.gradient(&dvector![f64::NAN, 0.0, 0.0]),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        q.expected(&Gaussian::point(dvector![0.0]).unwrap()),
        Err(Error::DimensionMismatch { .. })
    ));
    let not_psd = QuadraticReward::quadratic(DVector::zeros(2), dmatrix![1.0, 0.0; 0.0, -1.0]);
    assert!(matches!(not_psd, Err(Error::NotPsd { .. })), "{not_psd:?}");
    assert!(matches!(
        QuadraticReward::target(DVector::zeros(2), &dvector![1.0]),
        Err(Error::DimensionMismatch { .. })
    ));
    assert!(matches!(
        QuadraticReward::linear(f64::INFINITY, dvector![1.0]),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        ClosureReward::new(0, |_| 0.0, |x| x.clone()),
        Err(Error::InvalidParameter { .. })
    ));
    let wrong_gradient = ClosureReward::new(2, |_| 0.0, |_| dvector![1.0]).unwrap();
    assert!(matches!(
        wrong_gradient.gradient(&dvector![0.0, 0.0]),
        Err(Error::DimensionMismatch { .. })
    ));
    let nan_value = ClosureReward::new(1, |_| f64::NAN, |x| x.clone()).unwrap();
    assert!(matches!(
        nan_value.value(&dvector![0.0]),
        Err(Error::NonFinite { .. })
    ));
    let bad_hessian = ClosureReward::new(1, |_| 0.0, |x| x.clone())
        .unwrap()
        .with_hessian(|_| DMatrix::zeros(2, 2));
    assert!(matches!(
        bad_hessian.hessian(&dvector![0.0]),
        Err(Error::DimensionMismatch { .. })
    ));
}

#[test]
fn a_learned_model_serves_as_a_reward() {
    use nnddp::analytic::FnModel;
    use nnddp::task::ModelReward;
    // R(x) = sin(x0) x1 + 0.1 noise variance, through the model interface.
    let model = FnModel::new(
        2,
        1,
        |x| dvector![x[0].sin() * x[1]],
        |x| dmatrix![x[0].cos() * x[1], x[0].sin()],
    )
    .unwrap()
    .with_noise(dmatrix![0.1])
    .unwrap();
    let r = ModelReward::new(model).unwrap();
    let x = dvector![0.4, -1.3];
    assert!((r.value(&x).unwrap() - 0.4f64.sin() * -1.3).abs() < 1e-15);
    let fd = finite_difference(|v| dvector![r.value(v).unwrap()], &x, 1e-6);
    assert!(
        rel_max_error(
            &DMatrix::from_row_slice(1, 2, r.gradient(&x).unwrap().as_slice()),
            &fd
        ) < 1e-8
    );
    let m = r.expected(&Gaussian::point(x.clone()).unwrap()).unwrap();
    assert!(
        (m.variance - 0.1).abs() < 1e-15,
        "the model's error is the reward's variance"
    );
    let two_out = FnModel::new(1, 2, |x| dvector![x[0], x[0]], |_| dmatrix![1.0; 1.0]).unwrap();
    assert!(matches!(
        ModelReward::new(two_out),
        Err(Error::DimensionMismatch { .. })
    ));
}
