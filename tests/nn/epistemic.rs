//! A single network's epistemic spread: the density spread of its samples, the same as
//! LWR's over the same samples, recomputed when samples arrive, kept through a save; its
//! Jacobian against central differences; the on-line wrapper reports it.

use nalgebra::{DVector, dvector};
use nnddp::Epistemic;
use nnddp::lwr::{Lwr, LwrConfig};
use nnddp::nn::{NnConfig, NnModel};
use nnddp::rl::{OnlineCapabilities, OnlineModel};
use nnddp::{LearningModel, Prediction, ProcessModel};

use crate::support::{finite_difference, rel_max_error};

fn params() -> NnConfig {
    let mut p = NnConfig::paper_training()
        .with_hidden(&[16, 16])
        .with_seed(3);
    p.train.max_updates = 200;
    p
}

/// `y = [sin x₀ + x₁, x₀ x₁]` on a 2-D grid with a hole around the origin.
fn samples() -> Vec<(DVector<f64>, DVector<f64>)> {
    let mut out = Vec::new();
    for i in 0..8 {
        for j in 0..8 {
            let x = dvector![-1.75 + 0.5 * i as f64, -1.75 + 0.5 * j as f64];
            if x.norm() < 1.1 {
                continue;
            }
            out.push((x.clone(), dvector![x[0].sin() + x[1], x[0] * x[1]]));
        }
    }
    out
}

fn fitted() -> NnModel {
    let mut m = NnModel::new(2, 2, params()).unwrap();
    for (x, y) in samples() {
        m.add_sample(&x, &y).unwrap();
    }
    m.fit().unwrap();
    m
}

#[test]
fn a_networks_spread_is_the_density_spread_of_its_samples() {
    let m = fitted();
    let mut lwr = Lwr::new(2, 2, LwrConfig::default()).unwrap();
    for (x, y) in samples() {
        lwr.add_sample(&x, &y).unwrap();
    }
    lwr.fit().unwrap();
    for x in [
        dvector![0.0, 0.0],
        dvector![1.25, -1.25],
        dvector![9.0, 9.0],
    ] {
        let own = m.epistemic_point(&x, false).unwrap();
        assert_eq!(own.std, lwr.epistemic_point(&x, false).unwrap().std);
        assert_eq!(own.mean, m.predict_point(&x, false).unwrap().mean);
    }
    // Wider in the hole than among the samples, the targets' spread far away.
    let hole = m.epistemic_point(&dvector![0.0, 0.0], false).unwrap().std;
    let among = m
        .epistemic_point(&dvector![1.25, -1.25], false)
        .unwrap()
        .std;
    let far = m.epistemic_point(&dvector![9.0, 9.0], false).unwrap().std;
    for d in 0..2 {
        assert!(hole[d] > 1.5 * among[d], "{d}: hole {hole}, among {among}");
        assert!(far[d] > hole[d], "{d}: far {far}, hole {hole}");
    }
}

#[test]
fn the_spread_follows_the_samples_and_survives_a_save() {
    let mut m = fitted();
    let origin = dvector![0.0, 0.0];
    let before = m.epistemic_point(&origin, false).unwrap().std;
    let loaded = NnModel::from_json(&m.to_json().unwrap()).unwrap();
    assert_eq!(loaded.epistemic_point(&origin, false).unwrap().std, before);
    for k in 0..6 {
        let x = dvector![0.1 * k as f64 - 0.25, 0.05];
        m.add_sample(&x, &dvector![x[0].sin() + x[1], x[0] * x[1]])
            .unwrap();
    }
    let after = m.epistemic_point(&origin, false).unwrap().std;
    for d in 0..2 {
        assert!(
            after[d] < 0.75 * before[d],
            "{d}: before {before}, after {after}"
        );
    }
}

#[test]
fn the_networks_spread_jacobian_matches_central_differences() {
    let m = fitted();
    for x in [dvector![0.3, -0.2], dvector![0.9, 0.7], dvector![-1.1, 0.4]] {
        let p = m.epistemic_point(&x, true).unwrap();
        let fd = finite_difference(|v| m.epistemic_point(v, false).unwrap().std, &x, 1e-6);
        let err = rel_max_error(&p.std_jacobian.unwrap(), &fd);
        assert!(err < 1e-6, "{x}: σ Jacobian {err:e}");
        assert_eq!(p.mean_jacobian, m.predict_point(&x, true).unwrap().jacobian);
    }
    let inputs = vec![dvector![0.3, -0.2], dvector![5.0, 5.0]];
    for (x, (mean, std)) in inputs.iter().zip(m.epistemic_points(&inputs).unwrap()) {
        let p = m.epistemic_point(x, false).unwrap();
        assert_eq!(std, p.std);
        assert!((mean - p.mean).amax() < 1e-12);
    }
    assert!(m.epistemic_point(&dvector![f64::NAN, 0.0], false).is_err());
    assert!(m.epistemic_points(&[dvector![0.0]]).is_err());
}

#[test]
fn the_online_wrapper_reports_a_networks_spread() {
    let m = fitted();
    let x = dvector![0.0, 0.0];
    let expected = m.epistemic_point(&x, false).unwrap().std;
    let online = OnlineModel::new(m);
    let got = online.epistemic().expect("a network knows its spread");
    assert_eq!(got.epistemic_point(&x, false).unwrap().std, expected);
}

/// A user's model that wraps a network and offers its spread, and one that does not.
struct Offering(NnModel, bool);

impl ProcessModel for Offering {
    crate::support::forward_dims!();
    fn predict(&self, x: &nnddp::Gaussian, with_jacobian: bool) -> nnddp::Result<Prediction> {
        self.0.predict(x, with_jacobian)
    }
}

crate::support::forward_learning!(Offering);

impl OnlineCapabilities for Offering {
    fn epistemic(&self) -> Option<&dyn Epistemic> {
        self.1.then_some(&self.0 as &dyn Epistemic)
    }
}

#[test]
fn a_users_model_reports_its_spread_through_the_same_trait() {
    let x = dvector![0.0, 0.0];
    let expected = fitted().epistemic_point(&x, true).unwrap();
    let offering = OnlineModel::new(Offering(fitted(), true));
    let got = offering
        .epistemic()
        .expect("offered")
        .epistemic_point(&x, true);
    assert_eq!(got.unwrap(), expected);
    let silent = OnlineModel::new(Offering(fitted(), false));
    assert!(silent.epistemic().is_none());
}
