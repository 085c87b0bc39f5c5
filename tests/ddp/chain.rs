//! The chain's forward and backward passes: gradients of every criterion against central
//! finite differences on chains of NN and LWR models, dimension checks.

use nalgebra::{DMatrix, DVector, dmatrix, dvector};
use nnddp::MeanGradient;
use nnddp::ddp::{Actions, Chain, Criterion, Process};
use nnddp::lwr::{Lwr, LwrConfig};
use nnddp::nn::{Init, Mlp, NnConfig, NnModel};
use nnddp::task::{ActionBounds, ClosureReward, QuadraticReward, Reward};
use nnddp::{Error, Gaussian, LearningModel, ProcessModel};
use rand::RngExt;

use crate::support::rng;

/// States (2, 3, 2, 1), actions (1, 0, 2): a zero-dimensional stage in the middle.
pub const STATE_DIMS: [usize; 4] = [2, 3, 2, 1];
pub const ACTION_DIMS: [usize; 3] = [1, 0, 2];

pub fn bounds() -> Vec<ActionBounds> {
    vec![
        ActionBounds::from_pairs(&[(-1.0, 1.0)]).unwrap(),
        ActionBounds::none(),
        ActionBounds::from_pairs(&[(-0.5, 0.5), (0.0, 2.0)]).unwrap(),
    ]
}

pub fn nn_models(seed: u64) -> Vec<NnModel> {
    (0..3)
        .map(|k| {
            let sizes = [STATE_DIMS[k] + ACTION_DIMS[k], 12, 12, STATE_DIMS[k + 1]];
            let mut r = rng(seed + k as u64);
            let mean = Mlp::random(&sizes, Init::MEAN_NET, &mut r).unwrap();
            let error = Mlp::random(&sizes, Init::ERROR_NET, &mut r).unwrap();
            NnModel::from_networks(mean, error, NnConfig::paper_training()).unwrap()
        })
        .collect()
}

/// The on-line network model trained for each of the chain's three processes (seeds
/// `seed`, `seed + 1`, `seed + 2`).
pub fn trained_nns(seed: u64) -> Vec<NnModel> {
    (0..3)
        .map(|k| {
            let (dx, dy) = (STATE_DIMS[k] + ACTION_DIMS[k], STATE_DIMS[k + 1]);
            crate::ddp::adjoint::trained_nn(dx, dy, seed + k as u64)
        })
        .collect()
}

/// LWR models of smooth maps, fitted on 60 random samples each, with the exact gradient.
pub fn lwr_models(seed: u64) -> Vec<Lwr> {
    let mut r = rng(seed);
    (0..3)
        .map(|k| {
            let (dx, dy) = (STATE_DIMS[k] + ACTION_DIMS[k], STATE_DIMS[k + 1]);
            let params = LwrConfig {
                gradient: MeanGradient::Exact,
                ..LwrConfig::default()
            };
            let mut m = Lwr::new(dx, dy, params).unwrap();
            for _ in 0..60 {
                let x = DVector::from_fn(dx, |_, _| r.random_range(-1.5..1.5));
                let y = DVector::from_fn(dy, |i, _| {
                    (x.sum() * (i as f64 + 1.0)).sin() + 0.3 * x[i % dx] * x[(i + 1) % dx]
                });
                m.add_sample(&x, &y).unwrap();
            }
            m.fit().unwrap();
            m
        })
        .collect()
}

/// Rewards on x1 (quadratic), x2 (none), x3 (a non-quadratic closure).
pub fn rewards() -> (QuadraticReward, ClosureReward) {
    let q = QuadraticReward::new(
        0.1,
        dvector![0.2, 0.0, -0.1],
        dvector![0.3, -0.2, 0.1],
        dmatrix![1.0, 0.2, 0.0; 0.2, 0.5, 0.0; 0.0, 0.0, 0.3],
    )
    .unwrap();
    let c = ClosureReward::new(
        1,
        |x| (2.0 * x[0]).sin() - 0.5 * x[0] * x[0],
        |x| dvector![2.0 * (2.0 * x[0]).cos() - x[0]],
    )
    .unwrap();
    (q, c)
}

pub fn chain<'a, M: ProcessModel>(
    models: &'a [M],
    bounds: &'a [ActionBounds],
    q: &'a QuadraticReward,
    c: &'a ClosureReward,
) -> Chain<'a> {
    let processes = models
        .iter()
        .zip(bounds)
        .map(|(m, b)| Process {
            model: m as &dyn ProcessModel,
            bounds: b,
        })
        .collect();
    Chain::new(
        &STATE_DIMS,
        processes,
        vec![None, Some(q as &dyn Reward), None, Some(c as &dyn Reward)],
    )
    .unwrap()
}

fn start_state() -> Gaussian {
    Gaussian::new(dvector![0.2, -0.4], dmatrix![0.04, 0.01; 0.01, 0.02]).unwrap()
}

fn actions() -> Actions {
    vec![dvector![0.3], dvector![], dvector![-0.1, 0.8]]
}

const CRITERIA: [Criterion; 4] = [
    Criterion::Sum,
    Criterion::ESum,
    Criterion::Ucb { kappa: 1.0 },
    Criterion::Lcb { kappa: 0.7 },
];

/// Central differences of `value(actions)` over every action component.
fn fd_gradient(f: impl Fn(&Actions) -> f64, a: &Actions, h: f64) -> Actions {
    a.iter()
        .enumerate()
        .map(|(k, ak)| {
            DVector::from_fn(ak.len(), |i, _| {
                let (mut p, mut m) = (a.clone(), a.clone());
                p[k][i] += h;
                m[k][i] -= h;
                (f(&p) - f(&m)) / (2.0 * h)
            })
        })
        .collect()
}

fn max_rel_error(a: &Actions, b: &Actions) -> f64 {
    let scale = b.iter().map(|v| v.amax()).fold(0.0, f64::max);
    let diff = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).amax())
        .fold(0.0, f64::max);
    diff / scale
}

/// Checks every criterion's gradient from stages 0 and 2 against differences of the
/// frozen-covariance forward pass; returns the worst deviation from differences of the full
/// forward pass (covariances moving with the actions) for the record.
fn check_gradients(chain: &Chain<'_>, tolerance: f64) -> f64 {
    let mut worst_full: f64 = 0.0;
    for &criterion in &CRITERIA {
        for n in [0, 2] {
            let x = if n == 0 {
                start_state()
            } else {
                Gaussian::diagonal(dvector![0.1, -0.3], &dvector![0.01, 0.02]).unwrap()
            };
            let a: Actions = actions()[n..].to_vec();
            let roll = chain.rollout(n, &x, &a, true).unwrap();
            let grad = chain.gradient(criterion, &roll, None).unwrap();
            let covs: Vec<DMatrix<f64>> =
                roll.states()[1..].iter().map(|s| s.cov().clone()).collect();
            let frozen = |b: &Actions| {
                let r = chain.rollout_with_covariances(n, &x, b, &covs).unwrap();
                chain.value(criterion, &r)
            };
            let fd = fd_gradient(frozen, &a, 1e-5);
            let err = max_rel_error(&grad, &fd);
            assert!(
                err < tolerance,
                "{criterion:?} from stage {n}: rel. error {err:e}\n{grad:?}\n{fd:?}"
            );
            let full =
                |b: &Actions| chain.value(criterion, &chain.rollout(n, &x, b, false).unwrap());
            let dev = max_rel_error(&grad, &fd_gradient(full, &a, 1e-5));
            println!("{criterion:?} stage {n}: deviation from the full forward pass {dev:.3e}");
            worst_full = worst_full.max(dev);
        }
    }
    worst_full
}

#[test]
fn nn_chain_gradients_match_finite_differences() {
    let models = nn_models(11);
    let b = bounds();
    let (q, c) = rewards();
    let chain = chain(&models, &b, &q, &c);
    let full = check_gradients(&chain, 1e-6);
    println!("NN chain: worst deviation from the full forward pass {full:.3e}");
}

#[test]
fn lwr_chain_gradients_match_finite_differences() {
    let models = lwr_models(5);
    let b = bounds();
    let (q, c) = rewards();
    let chain = chain(&models, &b, &q, &c);
    let full = check_gradients(&chain, 1e-5);
    println!("LWR chain: worst deviation from the full forward pass {full:.3e}");
}

#[test]
fn rollout_reports_every_stage() {
    let models = nn_models(3);
    let b = bounds();
    let (q, c) = rewards();
    let chain = chain(&models, &b, &q, &c);
    let roll = chain.rollout(0, &start_state(), &actions(), true).unwrap();
    assert_eq!(roll.states().len(), 4);
    assert_eq!(roll.jacobians().len(), 3);
    assert_eq!(
        roll.jacobians()[1].shape(),
        (2, 3),
        "zero-dim action stage: D_y × D_x"
    );
    assert!(roll.rewards()[1].is_none() && roll.rewards()[0].is_some());
    // Sum is R at the means; ESum differs once the states are uncertain.
    let sum = chain.value(Criterion::Sum, &roll);
    let at_means =
        q.value(roll.states()[1].mean()).unwrap() + c.value(roll.states()[3].mean()).unwrap();
    assert!((sum - at_means).abs() < 1e-12);
    assert!(roll.states()[3].cov()[(0, 0)] > 0.0);
    assert_ne!(chain.value(Criterion::ESum, &roll), sum);
}

#[test]
fn bad_chains_and_requests_give_typed_errors() {
    let models = nn_models(3);
    let b = bounds();
    let (q, c) = rewards();
    let procs = || -> Vec<Process<'_>> {
        models
            .iter()
            .zip(&b)
            .map(|(m, b)| Process {
                model: m as &dyn ProcessModel,
                bounds: b,
            })
            .collect()
    };
    let rewards = || vec![None, Some(&q as &dyn Reward), None, Some(&c as &dyn Reward)];
    // A state dimension that does not fit process 1's input.
    let err = Chain::new(&[2, 4, 2, 1], procs(), rewards()).err().unwrap();
    assert!(matches!(err, Error::DimensionMismatch { .. }), "{err}");
    // A reward on the wrong state.
    let wrong = vec![None, None, Some(&q as &dyn Reward), None];
    assert!(matches!(
        Chain::new(&STATE_DIMS, procs(), wrong).err().unwrap(),
        Error::DimensionMismatch { .. }
    ));
    assert!(matches!(
        Chain::new(&[2], Vec::new(), vec![None]).err().unwrap(),
        Error::InvalidParameter { .. }
    ));
    let chain = chain(&models, &b, &q, &c);
    let x = start_state();
    let mut a = actions();
    a[2] = dvector![0.1];
    assert!(matches!(
        chain.rollout(0, &x, &a, false),
        Err(Error::DimensionMismatch { .. })
    ));
    a[2] = dvector![0.1, 5.0];
    assert!(matches!(
        chain.rollout(0, &x, &a, false),
        Err(Error::InvalidParameter { .. })
    ));
    a[2] = dvector![f64::NAN, 1.0];
    assert!(matches!(
        chain.rollout(0, &x, &a, false),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        chain.rollout(3, &x, &[], false),
        Err(Error::InvalidParameter { .. })
    ));
    let x3 = Gaussian::point(dvector![0.0, 0.0, 0.0]).unwrap();
    assert!(matches!(
        chain.rollout(0, &x3, &actions(), false),
        Err(Error::DimensionMismatch { .. })
    ));
    assert!(ActionBounds::from_pairs(&[(1.0, -1.0)]).is_err());
    assert!(ActionBounds::from_pairs(&[(f64::NAN, 1.0)]).is_err());
    assert!(matches!(
        Criterion::Ucb { kappa: -1.0 }.validate(),
        Err(Error::InvalidParameter { .. })
    ));
}
