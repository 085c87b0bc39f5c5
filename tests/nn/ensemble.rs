//! The ensemble's mixture moments against Monte Carlo over members and inputs, its
//! Jacobian, adjoint and epistemic spread against central differences, its bootstrap's
//! determinism and its saved form.

use nalgebra::{DMatrix, DVector};
use nnddp::Epistemic;
use nnddp::nn::{NnConfig, NnModel};
use nnddp::{Bootstrap, Ensemble, Gaussian, LearningModel, Prior, ProcessModel};
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};

use crate::ddp::adjoint::check_model;
use crate::support::rng;

fn target(x: &DVector<f64>, dy: usize) -> DVector<f64> {
    DVector::from_fn(dy, |i, _| {
        (x.sum() * (0.5 + 0.3 * i as f64)).sin() + 0.4 * x[i % x.len()] - 0.2 * x[0] * x[0]
    })
}

/// Five networks trained on samples of [`target`] in `[−1, 1]^dx` (plus noise).
fn trained(dx: usize, dy: usize, bootstrap: Bootstrap, seed: u64) -> Ensemble<NnModel> {
    let members = (0..5)
        .map(|k| {
            let params = NnConfig::default()
                .with_hidden(&[16, 16])
                .with_seed(seed * 10 + k);
            NnModel::new(dx, dy, params).unwrap()
        })
        .collect();
    let mut e = Ensemble::new(members, bootstrap, seed).unwrap();
    let mut r = rng(seed);
    for _ in 0..40 {
        let x = DVector::from_fn(dx, |_, _| r.random_range(-1.0..1.0));
        let noise = DVector::from_fn(dy, |_, _| 0.05 * r.random_range(-1.0..1.0));
        e.add_sample(&x, &(target(&x, dy) + noise)).unwrap();
    }
    e.fit().unwrap();
    e
}

#[test]
fn mixture_moments_match_monte_carlo_over_members_and_inputs() {
    let e = trained(3, 2, Bootstrap::Poisson, 1);
    // An input partly outside the data, where the members disagree.
    let x = Gaussian::new(
        DVector::from_vec(vec![0.9, -1.3, 0.4]),
        DMatrix::from_row_slice(3, 3, &[0.01, 0.002, 0.0, 0.002, 0.02, 0.0, 0.0, 0.0, 0.005]),
    )
    .unwrap();
    let split = e.predict_split(&x, false).unwrap();
    // Monte Carlo: a member uniformly, x from N(μ, Σ), y from the member's point
    // prediction N(f_k(x), Q_k(x)).
    let mut r = rng(9);
    let chol = x.cov().clone().cholesky().unwrap().l();
    let n = 40_000;
    let mut ys = Vec::with_capacity(n);
    for i in 0..n {
        let member = &e.members()[i % e.len()];
        let z = DVector::from_fn(3, |_, _| StandardNormal.sample(&mut r));
        let xi = x.mean() + &chol * z;
        let p = member
            .predict(&Gaussian::point(xi).unwrap(), false)
            .unwrap();
        let w = DVector::from_fn(2, |_, _| StandardNormal.sample(&mut r));
        let q = (p.cov + DMatrix::identity(2, 2) * 1e-300)
            .cholesky()
            .unwrap()
            .l();
        ys.push(p.mean + q * w);
    }
    let mean = ys.iter().fold(DVector::zeros(2), |a, y| a + y) / n as f64;
    let cov = ys.iter().fold(DMatrix::zeros(2, 2), |a, y| {
        let d = y - &mean;
        a + &d * d.transpose()
    }) / (n - 1) as f64;
    let p = &split.prediction;
    for i in 0..2 {
        let se = (cov[(i, i)] / n as f64).sqrt();
        assert!(
            (p.mean[i] - mean[i]).abs() < 4.0 * se + 0.02 * cov[(i, i)].sqrt(),
            "mean {i}: {} vs MC {} (se {se:e})",
            p.mean[i],
            mean[i]
        );
        for j in 0..2 {
            let scale = (cov[(i, i)] * cov[(j, j)]).sqrt();
            assert!(
                (p.cov[(i, j)] - cov[(i, j)]).abs() < 0.08 * scale,
                "cov ({i},{j}): {} vs MC {}",
                p.cov[(i, j)],
                cov[(i, j)]
            );
        }
    }
    // The epistemic part is a real share of the total off the data.
    assert!(split.epistemic.trace() > 0.05 * p.cov.trace());
    assert!((&split.aleatoric + &split.epistemic - &p.cov).amax() < 1e-15);
}

#[test]
fn epistemic_part_shrinks_where_the_data_are() {
    let e = trained(2, 1, Bootstrap::Poisson, 2);
    let inside = e
        .predict_split(
            &Gaussian::point(DVector::from_vec(vec![0.1, -0.2])).unwrap(),
            false,
        )
        .unwrap();
    let outside = e
        .predict_split(
            &Gaussian::point(DVector::from_vec(vec![3.0, -3.0])).unwrap(),
            false,
        )
        .unwrap();
    assert!(
        outside.epistemic[(0, 0)] > 20.0 * inside.epistemic[(0, 0)],
        "inside {:e}, outside {:e}",
        inside.epistemic[(0, 0)],
        outside.epistemic[(0, 0)]
    );
}

#[test]
fn jacobian_matches_differences_of_the_mixture_mean() {
    let e = trained(3, 2, Bootstrap::Poisson, 3);
    let cov = DMatrix::identity(3, 3) * 0.01;
    let mu = DVector::from_vec(vec![0.3, -0.5, 1.2]);
    let j = e
        .predict(&Gaussian::new(mu.clone(), cov.clone()).unwrap(), true)
        .unwrap()
        .jacobian
        .unwrap();
    let h = 1e-6;
    for c in 0..3 {
        let mut d = DVector::zeros(3);
        d[c] = h;
        let at = |m: DVector<f64>| {
            e.predict(&Gaussian::new(m, cov.clone()).unwrap(), false)
                .unwrap()
                .mean
        };
        let fd = (at(&mu + &d) - at(&mu - &d)) / (2.0 * h);
        assert!(
            (fd - j.column(c)).amax() < 1e-6 * (1.0 + j.amax()),
            "column {c}"
        );
    }
}

#[test]
fn adjoint_matches_differences() {
    let e = trained(3, 2, Bootstrap::Poisson, 4);
    let worst = check_model(&e, 0.05, 1e-6);
    println!("ensemble adjoint: {worst:.2e}");
}

#[test]
fn epistemic_spread_and_its_jacobian_match_differences() {
    let e = trained(3, 2, Bootstrap::Poisson, 5);
    let x = DVector::from_vec(vec![1.1, -0.4, 0.7]);
    let p = e.epistemic_point(&x, true).unwrap();
    let split = e
        .predict_split(&Gaussian::point(x.clone()).unwrap(), false)
        .unwrap();
    for j in 0..2 {
        assert!((p.std[j] - split.epistemic[(j, j)].sqrt()).abs() < 1e-12);
    }
    let dstd = p.std_jacobian.unwrap();
    let h = 1e-6;
    for c in 0..3 {
        let mut d = DVector::zeros(3);
        d[c] = h;
        let at = |y: DVector<f64>| e.epistemic_point(&y, false).unwrap().std;
        let fd = (at(&x + &d) - at(&x - &d)) / (2.0 * h);
        assert!(
            (&fd - dstd.column(c)).amax() < 1e-5 * (1.0 + dstd.amax()),
            "column {c}: {fd} vs {}",
            dstd.column(c)
        );
    }
    let point = e.predict_point(&x, true).unwrap();
    assert_eq!(point.mean, p.mean);
    assert_eq!(point.jacobian, p.mean_jacobian);
}

#[test]
fn batches_and_points_agree_with_single_predictions() {
    let e = trained(3, 2, Bootstrap::Poisson, 6);
    let inputs: Vec<Gaussian> = (0..5)
        .map(|i| {
            Gaussian::new(
                DVector::from_fn(3, |j, _| 0.2 * (i + j) as f64 - 0.5),
                DMatrix::identity(3, 3) * 0.01,
            )
            .unwrap()
        })
        .collect();
    let batch = e.predict_batch(&inputs).unwrap();
    for (x, b) in inputs.iter().zip(&batch) {
        let one = e.predict(x, false).unwrap();
        assert!((&one.mean - &b.mean).amax() < 1e-12);
        assert!((&one.cov - &b.cov).amax() < 1e-12);
    }
    // The trait's contracts: points' means as the batch's, a point's as `predict`'s.
    let points: Vec<DVector<f64>> = inputs.iter().map(|x| x.mean().clone()).collect();
    let as_gaussians: Vec<Gaussian> = points
        .iter()
        .map(|x| Gaussian::point(x.clone()).unwrap())
        .collect();
    let batch = e.predict_batch(&as_gaussians).unwrap();
    for ((x, g), (m, b)) in points
        .iter()
        .zip(&as_gaussians)
        .zip(e.predict_points(&points).unwrap().iter().zip(&batch))
    {
        assert_eq!(m, &b.mean);
        assert_eq!(
            e.predict_point(x, true).unwrap().mean,
            e.predict(g, true).unwrap().mean
        );
    }
}

#[test]
fn bootstrap_is_seeded_and_members_differ() {
    let a = trained(2, 1, Bootstrap::Poisson, 7);
    let b = trained(2, 1, Bootstrap::Poisson, 7);
    assert_eq!(a, b);
    let counts: Vec<usize> = a.members().iter().map(|m| m.num_samples()).collect();
    assert_eq!(a.num_samples(), 40);
    assert!(counts.iter().any(|&c| c != 40), "Poisson counts {counts:?}");
    let shared = trained(2, 1, Bootstrap::Shared, 7);
    assert!(shared.members().iter().all(|m| m.num_samples() == 40));
}

#[test]
fn saved_ensemble_predicts_the_same() {
    let e = trained(2, 1, Bootstrap::Poisson, 8);
    let json = serde_json::to_string(&e).unwrap();
    let back: Ensemble<NnModel> = serde_json::from_str(&json).unwrap();
    let x = Gaussian::isotropic(DVector::from_vec(vec![0.2, 0.4]), 0.01).unwrap();
    assert_eq!(
        e.predict(&x, true).unwrap(),
        back.predict(&x, true).unwrap()
    );
    // A file with fewer than two members, or members of other sizes, is refused on load
    // (an ensemble of none panicked when it predicted).
    let mut v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let members = v["members"].as_array().unwrap().clone();
    for few in [vec![], members[..1].to_vec()] {
        v["members"] = serde_json::Value::Array(few);
        let e = serde_json::from_value::<Ensemble<NnModel>>(v.clone()).unwrap_err();
        assert!(e.to_string().contains("at least 2"), "{e}");
    }
    let other = serde_json::to_value(trained(3, 1, Bootstrap::Poisson, 9)).unwrap();
    let mut mixed = members.clone();
    mixed.push(other["members"][0].clone());
    let odd = mixed.len() - 1;
    v["members"] = serde_json::Value::Array(mixed);
    let e = serde_json::from_value::<Ensemble<NnModel>>(v).unwrap_err();
    assert!(
        e.to_string().contains(&format!("member {odd} input")),
        "{e}"
    );
}

#[test]
fn bad_ensembles_and_samples_are_refused() {
    let one = vec![NnModel::new(2, 1, NnConfig::default()).unwrap()];
    assert!(matches!(
        Ensemble::new(one, Bootstrap::Poisson, 0),
        Err(nnddp::Error::InvalidParameter { .. })
    ));
    let mixed = vec![
        NnModel::new(2, 1, NnConfig::default()).unwrap(),
        NnModel::new(3, 1, NnConfig::default()).unwrap(),
    ];
    assert!(matches!(
        Ensemble::new(mixed, Bootstrap::Poisson, 0),
        Err(nnddp::Error::DimensionMismatch { .. })
    ));
    let mut e = trained(2, 1, Bootstrap::Poisson, 9);
    let before = e.clone();
    let nan = DVector::from_vec(vec![f64::NAN, 0.0]);
    assert!(e.add_sample(&nan, &DVector::zeros(1)).is_err());
    assert!(
        e.add_sample(&DVector::zeros(3), &DVector::zeros(1))
            .is_err()
    );
    assert_eq!(e, before);
}

fn trained_with_prior(scale: f64, seed: u64) -> Ensemble<Prior<NnModel>> {
    let members = (0..5)
        .map(|k| {
            let params = NnConfig::default()
                .with_hidden(&[16, 16])
                .with_seed(seed * 10 + k);
            let net = NnModel::new(2, 1, params).unwrap();
            Prior::new(net, &[16, 16], scale, seed * 100 + k).unwrap()
        })
        .collect();
    let mut e = Ensemble::new(members, Bootstrap::Poisson, seed).unwrap();
    let mut r = rng(seed);
    for _ in 0..60 {
        let x = DVector::from_fn(2, |_, _| r.random_range(-1.0..1.0));
        e.add_sample(&x, &target(&x, 1)).unwrap();
    }
    e.fit().unwrap();
    e
}

#[test]
fn priors_widen_the_spread_off_the_data_and_keep_the_trait_contracts() {
    let (plain, prior) = (trained_with_prior(0.0, 3), trained_with_prior(1.0, 3));
    let far = DVector::from_vec(vec![3.0, -2.5]);
    let spread = |e: &Ensemble<Prior<NnModel>>, x: &DVector<f64>| {
        e.epistemic_point(x, false).unwrap().std[0]
    };
    assert!(spread(&prior, &far) > 3.0 * spread(&plain, &far));
    // Near the data the members still agree with the targets.
    let near = DVector::from_vec(vec![0.2, -0.3]);
    let mean = prior.predict_point(&near, false).unwrap().mean[0];
    assert!((mean - target(&near, 1)[0]).abs() < 0.1, "{mean}");
    // Points through the batch as the batch of points, bit for bit; Jacobian by differences.
    let points = vec![near.clone(), far.clone()];
    let gaussians: Vec<Gaussian> = points
        .iter()
        .map(|x| Gaussian::point(x.clone()).unwrap())
        .collect();
    let batch = prior.predict_batch(&gaussians).unwrap();
    for (m, b) in prior.predict_points(&points).unwrap().iter().zip(&batch) {
        assert_eq!(m, &b.mean);
    }
    let j = prior.predict_point(&far, true).unwrap().jacobian.unwrap();
    for c in 0..2 {
        let mut d = DVector::zeros(2);
        d[c] = 1e-6;
        let at = |y: DVector<f64>| prior.predict_point(&y, false).unwrap().mean;
        let fd = (at(&far + &d) - at(&far - &d)) / 2e-6;
        assert!(
            (fd - j.column(c)).amax() < 1e-6 * (1.0 + j.amax()),
            "column {c}"
        );
    }
    // A Gaussian input: the prior's propagated moments are added to the model's.
    let x = Gaussian::isotropic(near, 0.01).unwrap();
    let p = prior.predict(&x, true).unwrap();
    assert!(p.cov[(0, 0)] > 0.0 && p.mean[0].is_finite());
    assert!(
        Prior::new(
            NnModel::new(2, 1, NnConfig::default()).unwrap(),
            &[4],
            -1.0,
            0
        )
        .is_err()
    );
}

/// A member that breaks the `ProcessModel` contract: it never gives a Jacobian.
struct NoJacobian(nnddp::lwr::Lwr);

impl ProcessModel for NoJacobian {
    crate::support::forward_dims!();
    fn predict(&self, x: &Gaussian, _: bool) -> nnddp::Result<nnddp::Prediction> {
        self.0.predict(x, false)
    }
    fn predict_point(&self, x: &DVector<f64>, _: bool) -> nnddp::Result<nnddp::PointPrediction> {
        self.0.predict_point(x, false)
    }
}

crate::support::forward_learning!(NoJacobian);

/// Found on review: such a member panicked the ensemble (an `expect` on its Jacobian);
/// it is a typed error naming the member.
#[test]
fn a_member_without_the_jacobian_it_was_asked_for_is_an_error() {
    let members = (0..3)
        .map(|_| NoJacobian(nnddp::lwr::Lwr::new(1, 1, Default::default()).unwrap()))
        .collect();
    let mut e = Ensemble::new(members, Bootstrap::Shared, 1).unwrap();
    let mut r = rng(4);
    for _ in 0..20 {
        let x = DVector::from_element(1, r.random_range(-1.0..1.0));
        e.add_sample(&x, &(&x * 2.0)).unwrap();
    }
    e.fit().unwrap();
    let x = DVector::from_element(1, 0.3);
    for result in [
        e.predict_point(&x, true).map(|_| ()),
        e.predict(&Gaussian::point(x.clone()).unwrap(), true)
            .map(|_| ()),
        e.epistemic_point(&x, true).map(|_| ()),
    ] {
        let msg = result.unwrap_err().to_string();
        assert!(msg.contains("member 0 gave no Jacobian"), "{msg}");
    }
    assert!(e.predict_point(&x, false).is_ok());
}
