//! Every model's adjoint ([`ProcessModel::adjoint`]) against central differences of its
//! prediction: `J = gᵀ E[y] + ⟨G, cov[y]⟩` for random `(g, G)`, differenced over each
//! component of `μ` and each symmetric pair of `Σ` (a positive definite `Σ`, so the
//! perturbed inputs stay valid).

use nalgebra::{DMatrix, DVector};
use nnddp::MeanGradient;
use nnddp::analytic::{FnModel, LinearModel};
use nnddp::lwr::{Lwr, LwrConfig};
use nnddp::nn::{NnConfig, NnModel};
use nnddp::{Gaussian, LearningModel, MomentAdjoint, ProcessModel, StateChange, UnitCircle};
use rand::RngExt;

use crate::support::rng;

/// `J(x) = gᵀ E[y] + ⟨G, cov[y]⟩`.
fn objective(model: &dyn ProcessModel, x: &Gaussian, seed: &MomentAdjoint) -> f64 {
    let p = model.predict(x, false).unwrap();
    seed.mean.dot(&p.mean) + seed.cov.dot(&p.cov)
}

/// The differenced sensitivities of [`objective`] (step `h` on `μ`, `h_cov` on `Σ`).
fn differenced(model: &dyn ProcessModel, x: &Gaussian, seed: &MomentAdjoint) -> MomentAdjoint {
    let n = x.dim();
    let (mu, cov) = (x.mean().clone(), x.cov().clone());
    let at =
        |m: DVector<f64>, c: DMatrix<f64>| objective(model, &Gaussian::new(m, c).unwrap(), seed);
    let mut out = MomentAdjoint::zeros(n);
    let h = 1e-5;
    for i in 0..n {
        let mut e = DVector::zeros(n);
        e[i] = h;
        out.mean[i] = (at(&mu + &e, cov.clone()) - at(&mu - &e, cov.clone())) / (2.0 * h);
    }
    let h_cov = 1e-6;
    for i in 0..n {
        for j in 0..=i {
            let mut e = DMatrix::zeros(n, n);
            e[(i, j)] = h_cov;
            e[(j, i)] = h_cov;
            let d = (at(mu.clone(), &cov + &e) - at(mu.clone(), &cov - &e)) / (2.0 * h_cov);
            let v = if i == j { d } else { d / 2.0 };
            out.cov[(i, j)] = v;
            out.cov[(j, i)] = v;
        }
    }
    out
}

fn random_seed(dy: usize, seed: u64) -> MomentAdjoint {
    let mut r = rng(seed);
    let mean = DVector::from_fn(dy, |_, _| r.random_range(-1.0..1.0));
    let a = DMatrix::from_fn(dy, dy, |_, _| r.random_range(-1.0..1.0));
    MomentAdjoint {
        mean,
        cov: (&a + a.transpose()) * 0.5,
    }
}

fn random_input(dx: usize, spread: f64, seed: u64) -> Gaussian {
    let mut r = rng(seed);
    let mean = DVector::from_fn(dx, |_, _| r.random_range(-0.8..0.8));
    let a = DMatrix::from_fn(dx, dx, |_, _| r.random_range(-1.0..1.0));
    let cov = (&a * a.transpose() / dx as f64 + DMatrix::identity(dx, dx) * 0.2) * spread;
    Gaussian::new(mean, cov).unwrap()
}

/// Checks the adjoint at several inputs; returns the worst relative error.
pub fn check_model(model: &dyn ProcessModel, spread: f64, tolerance: f64) -> f64 {
    assert!(model.has_adjoint());
    let mut worst: f64 = 0.0;
    for s in 0..3 {
        let x = random_input(model.input_dim(), spread, 100 + s);
        let seed = random_seed(model.output_dim(), 200 + s);
        let got = model.adjoint(&x, &seed).unwrap();
        let want = differenced(model, &x, &seed);
        let scale = want.mean.amax().max(want.cov.amax());
        let err = (&got.mean - &want.mean)
            .amax()
            .max((&got.cov - &want.cov).amax())
            / scale;
        assert!(
            err < tolerance,
            "rel. error {err:e}\ngot {got:?}\nwant {want:?}"
        );
        worst = worst.max(err);
    }
    worst
}

/// A smooth nonlinear map `R^dx → R^dy` to learn.
fn target(x: &DVector<f64>, dy: usize) -> DVector<f64> {
    DVector::from_fn(dy, |i, _| {
        (x.sum() * (0.5 + 0.3 * i as f64)).sin() + 0.4 * x[i % x.len()] - 0.2 * x[0] * x[0]
    })
}

pub fn train<M: LearningModel>(mut model: M, seed: u64, n: usize) -> M {
    let mut r = rng(seed);
    let (dx, dy) = (model.input_dim(), model.output_dim());
    for _ in 0..n {
        let x = DVector::from_fn(dx, |_, _| r.random_range(-1.5..1.5));
        model.add_sample(&x, &target(&x, dy)).unwrap();
    }
    model.fit().unwrap();
    model
}

/// The on-line network model (standardised, affine part, cross-fitted error network).
pub fn trained_nn(dx: usize, dy: usize, seed: u64) -> NnModel {
    let params = NnConfig::default().with_hidden(&[16, 16]).with_seed(seed);
    train(NnModel::new(dx, dy, params).unwrap(), seed, 40)
}

pub fn trained_lwr(dx: usize, dy: usize, gradient: MeanGradient, seed: u64) -> Lwr {
    let params = LwrConfig {
        gradient,
        ..LwrConfig::default()
    };
    train(Lwr::new(dx, dy, params).unwrap(), seed, 50)
}

#[test]
fn network_model_adjoints_match_differences() {
    // The paper's networks (no affine part) and the on-line model (affine part).
    let paper = crate::ddp::chain::nn_models(3).remove(2);
    let worst_paper = check_model(&paper, 0.05, 1e-6);
    let online = trained_nn(4, 3, 1);
    let worst = check_model(&online, 0.05, 1e-6);
    println!("network adjoints: paper {worst_paper:.2e}, on-line {worst:.2e}");
}

#[test]
fn lwr_adjoints_match_differences() {
    for gradient in [MeanGradient::Paper, MeanGradient::Exact] {
        let m = trained_lwr(3, 2, gradient, 4);
        let worst = check_model(&m, 0.05, 1e-6);
        println!("LWR {gradient:?}: {worst:.2e}");
    }
}

#[test]
fn analytic_model_adjoints_match_differences() {
    let a = DMatrix::from_row_slice(2, 3, &[1.0, -0.5, 0.2, 0.3, 0.8, -1.0]);
    let linear = LinearModel::with_noise(
        a,
        DVector::from_vec(vec![0.1, -0.2]),
        DMatrix::identity(2, 2) * 0.01,
    )
    .unwrap();
    check_model(&linear, 0.1, 1e-7);
    let f = FnModel::new(
        3,
        2,
        |x| DVector::from_vec(vec![(x[0] * x[1]).sin() + x[2], x[0] * x[0] - x[2].cos()]),
        |x| {
            let c = (x[0] * x[1]).cos();
            DMatrix::from_row_slice(
                2,
                3,
                &[x[1] * c, x[0] * c, 1.0, 2.0 * x[0], 0.0, x[2].sin()],
            )
        },
    )
    .unwrap();
    check_model(&f, 0.1, 1e-6);
}

#[test]
fn state_change_adjoints_match_differences() {
    // Inputs [x (2); a (1)], outputs x' (2): the cross-covariance through J moves with μ, Σ.
    let nn = StateChange::new(trained_nn(3, 2, 7)).unwrap();
    let worst_nn = check_model(&nn, 0.05, 1e-6);
    let lwr = StateChange::new(trained_lwr(3, 2, MeanGradient::Exact, 8)).unwrap();
    let worst_lwr = check_model(&lwr, 0.05, 1e-6);
    let slope = StateChange::new(trained_lwr(3, 2, MeanGradient::Paper, 8)).unwrap();
    let worst_slope = check_model(&slope, 0.05, 1e-6);
    println!("state change: nn {worst_nn:.2e}, lwr {worst_lwr:.2e}, local slope {worst_slope:.2e}");
}

#[test]
fn adjoints_reject_bad_sensitivities_and_unsupported_models() {
    let m = trained_lwr(3, 2, MeanGradient::Paper, 4);
    let x = random_input(3, 0.05, 1);
    let bad = MomentAdjoint::zeros(3);
    assert!(matches!(
        m.adjoint(&x, &bad),
        Err(nnddp::Error::DimensionMismatch { .. })
    ));
    let mut nan = MomentAdjoint::zeros(2);
    nan.mean[0] = f64::NAN;
    assert!(matches!(
        m.adjoint(&x, &nan),
        Err(nnddp::Error::NonFinite { .. })
    ));
    let correlated = NnModel::new(
        3,
        2,
        NnConfig {
            propagation: nnddp::nn::Propagation::Correlated,
            ..NnConfig::default()
        },
    )
    .unwrap();
    assert!(!correlated.has_adjoint());
}

#[test]
fn unit_circle_adjoints_match_differences() {
    // Outputs (cos, sin, ω) near the circle (radius about 1.1), so the projection's
    // curvature enters through the mean's dependence of T.
    let a = DMatrix::from_row_slice(3, 3, &[0.3, -0.2, 0.1, 0.2, 0.4, -0.3, 1.0, 0.5, 0.2]);
    let linear = LinearModel::with_noise(
        a,
        DVector::from_vec(vec![0.9, 0.6, 0.0]),
        DMatrix::identity(3, 3) * 0.01,
    )
    .unwrap();
    let circle = UnitCircle::new(linear, &[0]).unwrap();
    check_model(&circle, 0.1, 1e-6);
    // Around a state-change network (outputs 0, 1 of the state `x + Δ`).
    let nn = UnitCircle::new(StateChange::new(trained_nn(3, 2, 9)).unwrap(), &[0]).unwrap();
    check_model(&nn, 0.05, 1e-6);
}
