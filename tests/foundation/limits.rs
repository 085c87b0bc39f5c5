//! Finite or a typed error: overflowing inputs, diverging fits, oversized declarations and
//! configurations, planners whose every candidate overflows (one test per case found).

use nalgebra::{DMatrix, DVector, dmatrix, dvector};
use nnddp::ddp::{CemConfig, CemPlanner, PlanRequest, Planner};
use nnddp::ddp::{DdpConfig, DdpPlanner};
use nnddp::lwr::{Lwr, LwrConfig};
use nnddp::nn::{MeanGradient, Mlp, NnConfig, NnModel, Propagation};
#[cfg(feature = "sim")]
use nnddp::pour::PourConfig;
use nnddp::task::ActionBounds;
use nnddp::task::QuadraticReward;
use nnddp::{Error, Gaussian, LearningModel};

use crate::support::test_network;

#[test]
fn a_covariance_whose_entries_overflow_when_summed_is_refused_where_it_enters() {
    // Finite and PSD, but its traces and sums overflow: refused, naming entry and bound.
    let big = DMatrix::from_row_slice(2, 2, &[1e308, -1e308, -1e308, 1e308]);
    match Gaussian::new(dvector![0.0, 0.0], big) {
        Err(Error::TooLarge { what, value, bound }) => {
            assert!(what.contains("covariance entry (0, 0)"), "{what}");
            assert_eq!((value, bound), (1e308, nnddp::MAX_MAGNITUDE));
        }
        other => panic!("{other:?}"),
    }
    let at_bound = DMatrix::from_diagonal_element(2, 2, nnddp::MAX_MAGNITUDE);
    assert!(Gaussian::new(dvector![0.0, 0.0], at_bound).is_ok());
    for bad in [
        Gaussian::isotropic(DVector::zeros(16), 1.7e308),
        Gaussian::point(dvector![2e100]),
        Gaussian::diagonal(dvector![0.0], &dvector![1.1e100]),
        serde_json::from_str::<Gaussian>(r#"{"mean":[0.0],"cov":[[1e200]]}"#)
            .map_err(|e| Error::Serialization(e.to_string())),
    ] {
        assert!(
            matches!(
                bad,
                Err(Error::TooLarge { .. }) | Err(Error::Serialization(_))
            ),
            "{bad:?}"
        );
    }
}

/// Every model kind refuses an input that was propagated (not constructed) beyond the
/// bound: a first linear process multiplies a unit variance by 1e120.
#[test]
fn every_model_refuses_a_propagated_input_beyond_the_bound() {
    use nnddp::ProcessModel;
    use nnddp::analytic::{FnModel, LinearModel};
    use nnddp::ddp::{Chain, Process};
    let blow_up = LinearModel::new(DMatrix::from_element(1, 2, 1e60), dvector![0.0]).unwrap();
    let mut nn = NnModel::new(2, 1, NnConfig::default().with_hidden(&[4])).unwrap();
    let mut lwr = Lwr::new(2, 1, LwrConfig::default()).unwrap();
    for i in 0..8 {
        let x = dvector![i as f64 * 0.1, 0.2];
        nn.add_sample(&x, &dvector![i as f64]).unwrap();
        lwr.add_sample(&x, &dvector![i as f64]).unwrap();
    }
    nn.fit().unwrap();
    lwr.fit().unwrap();
    let linear = LinearModel::new(dmatrix![1.0, 1.0], dvector![0.0]).unwrap();
    let function = FnModel::new(
        2,
        1,
        |x| dvector![x[0].sin()],
        |x| dmatrix![x[0].cos(), 0.0],
    )
    .unwrap();
    let change = nnddp::StateChange::new(linear.clone()).unwrap();
    let models: [&dyn ProcessModel; 5] = [&nn, &lwr, &linear, &function, &change];
    let bounds = ActionBounds::from_pairs(&[(-1.0, 1.0)]).unwrap();
    let x0 = Gaussian::isotropic(dvector![0.0], 1.0).unwrap();
    for (i, m) in models.iter().enumerate() {
        let chain = Chain::from_processes(vec![
            Process {
                model: &blow_up,
                bounds: &bounds,
            },
            Process {
                model: *m,
                bounds: &bounds,
            },
        ])
        .unwrap();
        let r = chain.rollout(0, &x0, &[dvector![0.0], dvector![0.0]], true);
        assert!(matches!(r, Err(Error::TooLarge { .. })), "model {i}: {r:?}");
    }
}

#[test]
fn predictions_after_a_failed_fit_say_so() {
    use nnddp::ProcessModel;
    let huge = |i: usize| {
        (
            dvector![1e300 * (i as f64 + 1.0)],
            dvector![-1e300 * i as f64],
        )
    };
    let probe = Gaussian::point(dvector![0.5]).unwrap();
    let mut nn = NnModel::new(1, 1, NnConfig::default().with_hidden(&[4])).unwrap();
    let mut lwr = Lwr::new(1, 1, LwrConfig::default()).unwrap();
    for i in 0..6 {
        let (x, y) = huge(i);
        nn.add_sample(&x, &y).unwrap();
        lwr.add_sample(&x, &y).unwrap();
    }
    // Never fitted: the network says so (not a sample count it has).
    let never = nn.predict(&probe, false).unwrap_err();
    assert!(
        matches!(&never, Error::InvalidState { reason, .. } if reason.contains("not been fitted")),
        "{never}"
    );
    assert!(matches!(nn.fit(), Err(Error::NonFinite { .. })));
    assert!(matches!(lwr.fit(), Err(Error::NonFinite { .. })));
    for (name, e) in [
        ("network", nn.predict(&probe, false).unwrap_err()),
        ("LWR", lwr.predict(&probe, false).unwrap_err()),
    ] {
        assert!(
            matches!(&e, Error::InvalidState { reason, .. } if reason.contains("last fit failed") && reason.contains("6 samples")),
            "{name}: {e}"
        );
    }
    // The on-line learner's models pass the same error on.
    let online = nnddp::rl::OnlineModel::new(lwr);
    assert!(matches!(
        online.predict(&probe, false),
        Err(Error::InvalidState { .. })
    ));
}

#[test]
fn the_correlated_mode_refuses_an_exact_gradient_it_cannot_give() {
    let net = test_network(4, &[3, 8, 2]);
    let x = Gaussian::isotropic(dvector![0.1, 0.2, 0.3], 0.09).unwrap();
    assert!(matches!(
        net.propagate(&x, Propagation::Correlated, Some(MeanGradient::Exact)),
        Err(Error::InvalidParameter { .. })
    ));
    assert!(
        net.propagate(&x, Propagation::Correlated, Some(MeanGradient::Paper))
            .is_ok()
    );
}

#[test]
fn data_whose_scale_overflows_leaves_the_model_as_it_was() {
    let mut m = NnModel::new(1, 1, NnConfig::default().with_hidden(&[8])).unwrap();
    for i in 0..5 {
        let v = 1e300 * (i as f64 - 2.0);
        m.add_sample(&dvector![v], &dvector![v]).unwrap();
    }
    let before = m.to_json().unwrap();
    assert!(matches!(m.fit(), Err(Error::NonFinite { .. })));
    assert_eq!(m.to_json().unwrap(), before, "rolled back");
}

#[test]
fn a_fit_that_diverges_is_an_error_and_is_rolled_back() {
    // A network imported with a weight of 1e300 overflows on its first update.
    let mut rng = crate::support::rng(5);
    let mut mean = Mlp::random(&[1, 4, 1], nnddp::nn::Init::MEAN_NET, &mut rng).unwrap();
    let error = Mlp::random(&[1, 4, 1], nnddp::nn::Init::ERROR_NET, &mut rng).unwrap();
    let mut json: serde_json::Value = serde_json::to_value(&mean).unwrap();
    json["layers"][0]["weights"][0][0] = serde_json::json!(1e300);
    mean = serde_json::from_value(json).unwrap();
    let mut m = NnModel::from_networks(mean, error, NnConfig::paper()).unwrap();
    for i in 0..4 {
        m.add_sample(&dvector![i as f64], &dvector![1.0]).unwrap();
    }
    let before = m.to_json().unwrap();
    assert!(matches!(m.fit(), Err(Error::NonFinite { .. })));
    assert_eq!(m.to_json().unwrap(), before);
}

#[test]
fn a_model_file_with_a_short_optimiser_state_is_refused() {
    let mut m = NnModel::new(2, 1, NnConfig::paper_training().with_hidden(&[6, 6])).unwrap();
    for i in 0..4 {
        m.add_sample(&dvector![i as f64, 1.0], &dvector![0.5 * i as f64])
            .unwrap();
    }
    m.fit().unwrap();
    let mut json: serde_json::Value = serde_json::from_str(&m.to_json().unwrap()).unwrap();
    json["mean_opt"]["first"].as_array_mut().unwrap().pop();
    json["mean_opt"]["second"].as_array_mut().unwrap().pop();
    assert!(matches!(
        NnModel::from_json(&json.to_string()),
        Err(Error::Serialization(_))
    ));
}

#[test]
fn oversized_models_are_refused_before_anything_is_allocated() {
    assert!(matches!(
        NnModel::new(100_000_000, 1, NnConfig::default()),
        Err(Error::InvalidParameter { .. })
    ));
    let json = serde_json::json!({
        "format": "nnddp.lwr.v1", "params": LwrConfig::default(),
        "input_dim": 100_000_000usize, "output_dim": 1, "inputs": [], "outputs": []
    });
    assert!(Lwr::from_json(&json.to_string()).is_err());
    assert!(Lwr::new(100_000_000, 1, LwrConfig::default()).is_err());
}

#[cfg(feature = "sim")]
#[test]
fn pour_configs_that_would_hang_or_exhaust_memory_are_refused() {
    let mut c = PourConfig::default();
    c.solver.dt = 1e-9;
    assert!(c.validate().is_err());
    let mut c = PourConfig::default();
    c.solver.iterations = 1_000_000_000;
    assert!(c.validate().is_err());
    let mut c = PourConfig::default();
    c.material.radius = 1e-6;
    c.material.particles = 1_000_000;
    assert!(c.validate().is_err());
    PourConfig::default().validate().unwrap();
}

#[test]
fn huge_bounds_are_refused_and_an_overflowing_plan_is_never_ok() {
    assert!(ActionBounds::from_pairs(&[(-f64::MAX, f64::MAX)]).is_err());
    assert!(ActionBounds::from_pairs(&[(-1e200, 1e200)]).is_err());
    // A reward that overflows for every action: no planner returns its plan as Ok.
    let model = nnddp::analytic::LinearModel::new(
        DMatrix::from_row_slice(1, 2, &[1.0, 1e300]),
        dvector![1e300],
    )
    .unwrap();
    let bounds = ActionBounds::from_pairs(&[(-1e10, 1e10)]).unwrap();
    let reward = QuadraticReward::target(dvector![0.0], &dvector![1e300]).unwrap();
    let chain = crate::support::one_stage_chain(&model, &bounds, &reward);
    let request = PlanRequest::new(0, Gaussian::point(dvector![0.0]).unwrap()).with_seed(1);
    let planners: Vec<Box<dyn Planner>> = vec![
        Box::new(DdpPlanner::new(DdpConfig::default()).unwrap()),
        Box::new(CemPlanner::new(CemConfig::default()).unwrap()),
    ];
    for p in planners {
        match p.plan(&chain, &request) {
            Err(Error::NonFinite { .. }) => {}
            other => panic!("{other:?}"),
        }
    }
}
