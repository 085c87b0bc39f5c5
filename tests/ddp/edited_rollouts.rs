//! Rollouts edited through their public fields, and bad pulls, get typed errors from both
//! gradients instead of a panic, a wrapped-around dimension or an all-NaN `Ok` (one
//! regression test per case found from outside the crate).

use nalgebra::{DVector, dvector};
use nnddp::Error;
use nnddp::ddp::{Chain, Criterion, Rollout};

use crate::ddp::adjoint::trained_nn;
use crate::ddp::chain::{ACTION_DIMS, STATE_DIMS, bounds, chain, rewards};

fn references() -> Vec<DVector<f64>> {
    (1..=3)
        .map(|k| DVector::from_element(STATE_DIMS[k], 0.1))
        .collect()
}

/// Both gradients of `rollout` with `pull`: each must be a typed error.
fn both_refuse(
    chain: &Chain<'_>,
    rollout: &Rollout,
    pull: Option<(f64, &[DVector<f64>])>,
) -> Vec<Error> {
    let mean_path = chain.gradient(Criterion::Sum, rollout, pull);
    let total = chain.total_gradient(Criterion::Sum, rollout, pull);
    vec![mean_path.unwrap_err(), total.unwrap_err()]
}

#[test]
fn edited_rollouts_and_bad_pulls_are_refused_by_both_gradients() {
    let models: Vec<_> = (0..3)
        .map(|k| {
            trained_nn(
                STATE_DIMS[k] + ACTION_DIMS[k],
                STATE_DIMS[k + 1],
                30 + k as u64,
            )
        })
        .collect();
    let b = bounds();
    let (q, c) = rewards();
    let chain = chain(&models, &b, &q, &c);
    let x0 = nnddp::Gaussian::diagonal(dvector![0.1, -0.3], &dvector![0.01, 0.02]).unwrap();
    let actions = vec![dvector![0.3], dvector![], dvector![-0.1, 0.8]];
    let good = chain.rollout(0, &x0, &actions, true).unwrap();
    let refs = references();
    chain
        .gradient(Criterion::Sum, &good, Some((0.3, &refs)))
        .unwrap();
    chain
        .total_gradient(Criterion::Sum, &good, Some((0.3, &refs)))
        .unwrap();

    let edit = |f: &dyn Fn(&mut Rollout)| {
        let mut r = good.clone();
        f(&mut r);
        r
    };
    // A NaN action (it passed the models' magnitude check and panicked in the adjoint).
    let nan_action = edit(&|r| r.actions[0][0] = f64::NAN);
    for e in both_refuse(&chain, &nan_action, None) {
        assert!(matches!(e, Error::NonFinite { .. }), "{e}");
    }
    // An action outside its bounds (its gradient was taken at the rollout's stale states).
    let outside = edit(&|r| r.actions[2][1] = 5.0);
    for e in both_refuse(&chain, &outside, None) {
        assert!(e.to_string().contains("outside the action bounds"), "{e}");
    }
    // A start whose steps run past the chain (an index panic in both).
    let late = edit(&|r| r.start = 1);
    for e in both_refuse(&chain, &late, None) {
        assert!(matches!(e, Error::DimensionMismatch { .. }), "{e}");
    }
    // No states at all (a dimension of 2⁶⁴ − 1 was reported).
    let empty = edit(&|r| r.states.clear());
    for e in both_refuse(&chain, &empty, None) {
        assert!(e.to_string().contains("no states"), "{e}");
    }
    // A missing Jacobian (the mean path only).
    let short = edit(&|r| {
        r.jacobians.pop();
    });
    assert!(matches!(
        chain.gradient(Criterion::Sum, &short, None).unwrap_err(),
        Error::DimensionMismatch { .. }
    ));
    // Too few references, a reference of the wrong length, a NaN reference or weight.
    let few = &refs[..2];
    for e in both_refuse(&chain, &good, Some((0.3, few))) {
        assert!(matches!(e, Error::DimensionMismatch { .. }), "{e}");
    }
    let mut wrong = refs.clone();
    wrong[1] = dvector![0.1];
    for e in both_refuse(&chain, &good, Some((0.3, &wrong))) {
        assert!(matches!(e, Error::DimensionMismatch { .. }), "{e}");
    }
    let mut nan_ref = refs.clone();
    nan_ref[0][0] = f64::NAN;
    for e in both_refuse(&chain, &good, Some((0.3, &nan_ref))) {
        assert!(matches!(e, Error::NonFinite { .. }), "{e}");
    }
    for w in [f64::NAN, -1.0, f64::INFINITY] {
        for e in both_refuse(&chain, &good, Some((w, &refs))) {
            assert!(e.to_string().contains("pull weight"), "{e}");
        }
    }
}

#[test]
fn a_nan_input_is_refused_by_a_model_as_non_finite() {
    use nnddp::ProcessModel;
    let m = trained_nn(3, 2, 7);
    let nan = nnddp::Gaussian::point(dvector![0.1, f64::NAN, 0.2]);
    // A NaN cannot even make a point Gaussian; a model's own check refuses it as well.
    assert!(nan.is_err());
    let p = m.predict_point(&dvector![0.1, f64::NAN, 0.2], false);
    assert!(matches!(p, Err(Error::NonFinite { .. })), "{p:?}");
}
