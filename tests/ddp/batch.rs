//! Batched evaluation: a model's `predict_batch` equals one `predict` per input, a chain's
//! `values` equals a rollout per candidate, and CEM plans the same with batch kernels as
//! with one prediction at a time.

use nalgebra::{DMatrix, DVector, dvector};
use nnddp::ddp::{Actions, CemConfig, CemPlanner, Criterion, PlanRequest, Planner};
use nnddp::nn::NnModel;
use nnddp::{Gaussian, Prediction, ProcessModel};
use rand::RngExt;

use crate::ddp::adjoint::trained_nn;
use crate::ddp::chain::{ACTION_DIMS, STATE_DIMS, bounds, chain, lwr_models, nn_models, rewards};
use crate::support::rng;

/// A model that hides its batch kernels: `predict_batch` is the trait's default loop.
struct OneAtATime<'a>(&'a dyn ProcessModel);

impl ProcessModel for OneAtATime<'_> {
    crate::support::forward_dims!();
    fn predict(&self, x: &Gaussian, with_jacobian: bool) -> nnddp::Result<Prediction> {
        self.0.predict(x, with_jacobian)
    }
}

/// Inputs with point, diagonal and full covariances.
fn inputs(dx: usize, count: usize, seed: u64) -> Vec<Gaussian> {
    let mut r = rng(seed);
    (0..count)
        .map(|k| {
            let mean = DVector::from_fn(dx, |_, _| r.random_range(-1.0..1.0));
            match k % 3 {
                0 => Gaussian::point(mean).unwrap(),
                1 => Gaussian::diagonal(
                    mean,
                    &DVector::from_fn(dx, |_, _| r.random_range(0.0..0.05)),
                )
                .unwrap(),
                _ => {
                    let a = DMatrix::from_fn(dx, dx, |_, _| r.random_range(-0.2..0.2));
                    Gaussian::new(mean, &a * a.transpose()).unwrap()
                }
            }
        })
        .collect()
}

fn assert_same(batch: &[Prediction], single: &[Prediction]) {
    for (b, s) in batch.iter().zip(single) {
        let scale = s.mean.amax().max(s.cov.amax()).max(1e-300);
        let err = (&b.mean - &s.mean).amax().max((&b.cov - &s.cov).amax()) / scale;
        assert!(err < 1e-12, "batch differs by {err:e}: {b:?} vs {s:?}");
        assert!(b.jacobian.is_none());
    }
}

#[test]
fn network_batches_equal_single_predictions() {
    let paper: NnModel = nn_models(4).remove(0);
    let online = trained_nn(3, 3, 9);
    for model in [&paper, &online] {
        let xs = inputs(model.input_dim(), 25, 1);
        let batch = model.predict_batch(&xs).unwrap();
        let single: Vec<Prediction> = xs
            .iter()
            .map(|x| model.predict(x, false).unwrap())
            .collect();
        assert_same(&batch, &single);
    }
    // A state-change model: points through the inner batch, the rest one at a time.
    let change = nnddp::StateChange::new(trained_nn(3, 2, 12)).unwrap();
    let points: Vec<Gaussian> = inputs(3, 12, 4)
        .into_iter()
        .map(|x| Gaussian::point(x.mean().clone()).unwrap())
        .collect();
    for xs in [points, inputs(3, 12, 5)] {
        let batch = change.predict_batch(&xs).unwrap();
        let single: Vec<Prediction> = xs
            .iter()
            .map(|x| change.predict(x, false).unwrap())
            .collect();
        assert_same(&batch, &single);
    }
    // One bad input fails the batch with that input's error.
    let mut xs = inputs(3, 4, 2);
    xs[2] = Gaussian::point(dvector![1.0, 2.0]).unwrap();
    assert!(matches!(
        online.predict_batch(&xs),
        Err(nnddp::Error::DimensionMismatch { .. })
    ));
}

fn candidates(count: usize, seed: u64) -> Vec<Actions> {
    let mut r = rng(seed);
    let b = bounds();
    (0..count)
        .map(|_| b.iter().map(|b| b.sample(&mut r)).collect())
        .collect()
}

#[test]
fn chain_values_equal_one_rollout_per_candidate() {
    let (q, c) = rewards();
    let b = bounds();
    let nn = nn_models(2);
    let lwr = lwr_models(3);
    let x = Gaussian::diagonal(dvector![0.2, -0.1], &dvector![0.01, 0.02]).unwrap();
    let cands = candidates(23, 5);
    for chain in [chain(&nn, &b, &q, &c), chain(&lwr, &b, &q, &c)] {
        for criterion in [Criterion::Sum, Criterion::Lcb { kappa: 0.5 }] {
            let batch = chain.values(criterion, 0, &x, &cands).unwrap();
            for (v, a) in batch.iter().zip(&cands) {
                let single = chain.value(criterion, &chain.rollout(0, &x, a, false).unwrap());
                assert!(
                    (v - single).abs() <= 1e-12 * single.abs().max(1.0),
                    "{v} vs {single}"
                );
            }
        }
    }
    // An action outside its bounds in candidate 1 is that candidate's error.
    let mut bad = cands.clone();
    bad[1][0][0] = 5.0;
    let chain = chain(&nn, &b, &q, &c);
    assert!(matches!(
        chain.values(Criterion::Sum, 0, &x, &bad),
        Err(nnddp::Error::InvalidParameter { .. })
    ));
}

#[test]
fn cem_plans_the_same_with_batch_kernels() {
    let (q, c) = rewards();
    let b = bounds();
    let models: Vec<NnModel> = (0..3)
        .map(|k| {
            trained_nn(
                STATE_DIMS[k] + ACTION_DIMS[k],
                STATE_DIMS[k + 1],
                40 + k as u64,
            )
        })
        .collect();
    let hidden: Vec<OneAtATime<'_>> = models.iter().map(|m| OneAtATime(m)).collect();
    let x = Gaussian::diagonal(dvector![0.2, -0.1], &dvector![0.01, 0.02]).unwrap();
    let planner = CemPlanner::new(CemConfig::default()).unwrap();
    let request = PlanRequest::new(0, x).with_seed(11);
    let batched = planner.plan(&chain(&models, &b, &q, &c), &request).unwrap();
    let single = planner.plan(&chain(&hidden, &b, &q, &c), &request).unwrap();
    for (p, s) in batched.actions.iter().zip(&single.actions) {
        assert!((p - s).amax() <= 1e-12, "{p} vs {s}");
    }
    let (vb, vs) = (batched.value.unwrap(), single.value.unwrap());
    assert!((vb - vs).abs() <= 1e-12 * vs.abs().max(1.0));
}
