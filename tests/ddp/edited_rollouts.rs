//! What used to be edited into a rollout through its public fields (its parts are
//! read-only now) is refused where the rollout is made, and bad pulls (which reached the
//! gradients as a weight and a slice) are refused where a `Pull` is made, instead of a
//! panic or an all-NaN `Ok` (one regression test per case found from outside the crate).

use nalgebra::{DVector, dvector};
use nnddp::Error;
use nnddp::ddp::Criterion;

use crate::ddp::adjoint::trained_nn;
use crate::ddp::chain::{STATE_DIMS, bounds, chain, rewards};

fn references() -> Vec<DVector<f64>> {
    (1..=3)
        .map(|k| DVector::from_element(STATE_DIMS[k], 0.1))
        .collect()
}

#[test]
fn edited_rollouts_and_bad_pulls_are_refused_by_both_gradients() {
    let models = crate::ddp::chain::trained_nns(30);
    let b = bounds();
    let (q, c) = rewards();
    let chain = chain(&models, &b, &q, &c);
    let x0 = nnddp::Gaussian::diagonal(dvector![0.1, -0.3], &dvector![0.01, 0.02]).unwrap();
    let actions = vec![dvector![0.3], dvector![], dvector![-0.1, 0.8]];
    let good = chain.rollout(0, &x0, &actions, true).unwrap();
    let refs = references();
    let pull = chain.pull(0, 0.3, &refs).unwrap();
    chain.gradient(Criterion::Sum, &good, Some(&pull)).unwrap();
    chain
        .total_gradient(Criterion::Sum, &good, Some(&pull))
        .unwrap();
    // A pull made for another stage is refused by the value and both gradients.
    let late = chain.pull(1, 0.3, &refs[1..]).unwrap();
    assert!(chain.gradient(Criterion::Sum, &good, Some(&late)).is_err());
    assert!(
        chain
            .total_gradient(Criterion::Sum, &good, Some(&late))
            .is_err()
    );
    assert!(
        chain
            .pulled_value(Criterion::Sum, &good, Some(&late))
            .is_err()
    );
    let d = chain.differenced_gradient(Criterion::Sum, 0, &x0, &actions, Some(&late), 1e-4);
    assert!(d.is_err());

    // A rollout's parts are read-only: what used to be edited into one (a NaN action
    // that panicked in the adjoint, an action outside its bounds whose gradient was taken
    // at stale states, a start whose steps ran past the chain, no states) is refused where
    // the rollout is made.
    let mut nan_action = actions.clone();
    nan_action[0][0] = f64::NAN;
    let e = chain.rollout(0, &x0, &nan_action, true).unwrap_err();
    assert!(matches!(e, Error::NonFinite { .. }), "{e}");
    let mut outside = actions.clone();
    outside[2][1] = 5.0;
    let e = chain.rollout(0, &x0, &outside, true).unwrap_err();
    assert!(e.to_string().contains("outside the action bounds"), "{e}");
    let e = chain.rollout(1, &x0, &actions, true).unwrap_err();
    assert!(matches!(e, Error::DimensionMismatch { .. }), "{e}");
    // A rollout taken without Jacobians has none for the mean path.
    let short = chain.rollout(0, &x0, &actions, false).unwrap();
    assert!(matches!(
        chain.gradient(Criterion::Sum, &short, None).unwrap_err(),
        Error::DimensionMismatch { .. }
    ));
    // Too few references, a reference of the wrong length, a NaN reference or weight, a
    // stage beyond the chain: no pull is made.
    let few = &refs[..2];
    let e = chain.pull(0, 0.3, few).unwrap_err();
    assert!(matches!(e, Error::DimensionMismatch { .. }), "{e}");
    let mut wrong = refs.clone();
    wrong[1] = dvector![0.1];
    let e = chain.pull(0, 0.3, &wrong).unwrap_err();
    assert!(matches!(e, Error::DimensionMismatch { .. }), "{e}");
    let mut nan_ref = refs.clone();
    nan_ref[0][0] = f64::NAN;
    let e = chain.pull(0, 0.3, &nan_ref).unwrap_err();
    assert!(matches!(e, Error::NonFinite { .. }), "{e}");
    for w in [f64::NAN, -1.0, f64::INFINITY] {
        let e = chain.pull(0, w, &refs).unwrap_err();
        assert!(e.to_string().contains("pull weight"), "{e}");
    }
    assert!(chain.pull(3, 0.3, &[]).is_err());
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
