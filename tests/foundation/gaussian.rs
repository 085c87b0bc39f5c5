//! Validation of `Gaussian`.

use nalgebra::{DMatrix, DVector, dmatrix, dvector};
use nnddp::{CovStructure, Error, Gaussian};

#[test]
fn valid_gaussians_record_their_structure() {
    let g = Gaussian::new(dvector![1.0, 2.0], dmatrix![2.0, 0.5; 0.5, 1.0]).unwrap();
    assert_eq!(g.structure(), CovStructure::Full);
    assert_eq!(
        Gaussian::point(dvector![1.0]).unwrap().structure(),
        CovStructure::Zero
    );
    let d = Gaussian::diagonal(dvector![0.0, 0.0], &dvector![1.0, 0.0]).unwrap();
    assert_eq!(d.structure(), CovStructure::Diagonal);
    // A singular (rank-deficient) covariance is PSD and accepted.
    let s = Gaussian::new(dvector![0.0, 0.0], dmatrix![1.0, 1.0; 1.0, 1.0]).unwrap();
    assert_eq!(s.cov(), &dmatrix![1.0, 1.0; 1.0, 1.0]);
}

#[test]
fn bad_gaussians_give_typed_errors() {
    let e = Gaussian::new(dvector![1.0, 2.0], DMatrix::identity(3, 3)).unwrap_err();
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
    let e = Gaussian::new(dvector![f64::NAN], dmatrix![1.0]).unwrap_err();
    assert!(matches!(e, Error::NonFinite { .. }), "{e}");
    let e = Gaussian::new(dvector![0.0], dmatrix![f64::INFINITY]).unwrap_err();
    assert!(matches!(e, Error::NonFinite { .. }), "{e}");
    let e = Gaussian::new(dvector![0.0, 0.0], dmatrix![1.0, 0.3; 0.2, 1.0]).unwrap_err();
    assert!(matches!(e, Error::NotSymmetric { .. }), "{e}");
    let e = Gaussian::new(dvector![0.0, 0.0], dmatrix![1.0, 2.0; 2.0, 1.0]).unwrap_err();
    assert!(
        matches!(e, Error::NotPsd { min_eigenvalue, .. } if (min_eigenvalue + 1.0).abs() < 1e-12),
        "{e}"
    );
    let e = Gaussian::diagonal(dvector![0.0], &dvector![-1e-3]).unwrap_err();
    assert!(matches!(e, Error::NotPsd { .. }), "{e}");
    let e = Gaussian::isotropic(DVector::zeros(2), -1.0).unwrap_err();
    assert!(matches!(e, Error::InvalidParameter { .. }), "{e}");
}

#[test]
fn every_constructor_takes_variances() {
    let m = dvector![0.1, -0.2];
    let iso = Gaussian::isotropic(m.clone(), 0.09).unwrap();
    assert_eq!(
        iso,
        Gaussian::diagonal(m.clone(), &dvector![0.09, 0.09]).unwrap()
    );
    assert_eq!(
        iso,
        Gaussian::new(m, dmatrix![0.09, 0.0; 0.0, 0.09]).unwrap()
    );
}

#[test]
fn json_round_trip_and_validation() {
    let g = Gaussian::new(dvector![0.1, -2.5], dmatrix![0.3, 0.1; 0.1, 0.2]).unwrap();
    let json = serde_json::to_string(&g).unwrap();
    assert_eq!(serde_json::from_str::<Gaussian>(&json).unwrap(), g);
    let bad = r#"{"mean":[0.0,0.0],"cov":[[1.0,2.0],[2.0,1.0]]}"#;
    assert!(
        serde_json::from_str::<Gaussian>(bad)
            .unwrap_err()
            .to_string()
            .contains("positive semi-definite")
    );
    let ragged = r#"{"mean":[0.0,0.0],"cov":[[1.0],[0.0,1.0]]}"#;
    assert!(serde_json::from_str::<Gaussian>(ragged).is_err());
}

/// Models and distributions cross threads (trials run in parallel, models are shared).
#[test]
fn public_types_are_send_and_sync() {
    fn check<T: Send + Sync>() {}
    check::<Gaussian>();
    check::<nnddp::nn::NnModel>();
    check::<nnddp::nn::Mlp>();
    check::<nnddp::lwr::Lwr>();
    check::<nnddp::Prediction>();
    check::<nnddp::Error>();
}

/// Models behind `Box`, `Arc` and `&` are process models too (the planner stores them so).
#[test]
fn process_models_behind_pointers() {
    use nnddp::ProcessModel;
    let lwr = nnddp::lwr::Lwr::new(2, 1, Default::default()).unwrap();
    let boxed: Box<dyn ProcessModel> = Box::new(lwr.clone());
    let shared: std::sync::Arc<dyn ProcessModel + Send + Sync> = std::sync::Arc::new(lwr.clone());
    let by_ref: &dyn ProcessModel = &lwr;
    for m in [
        &boxed as &dyn ProcessModel,
        &shared as &dyn ProcessModel,
        &by_ref as &dyn ProcessModel,
    ] {
        assert_eq!(
            (m.input_dim(), m.output_dim(), m.can_predict()),
            (2, 1, false)
        );
    }
}
