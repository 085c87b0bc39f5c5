//! Moment propagation: closed forms, Monte Carlo, and Jacobians against finite differences.

use nalgebra::{DMatrix, DVector, dmatrix, dvector};
use nnddp::Gaussian;
use nnddp::nn::{Layer, MeanGradient, Mlp, Propagation};
use rand::RngExt;

use crate::support::{finite_difference, monte_carlo, rel_max_error, rng, test_network};

const BIG: [usize; 5] = [16, 200, 200, 200, 4];

/// Textbook Erelu/Vrelu (docs/method.md §3, the erf form), fine for moderate |μ/σ|.
fn textbook(mu: f64, s: f64) -> (f64, f64) {
    let sigma = s.sqrt();
    let e = libm::erf(mu / (2f64.sqrt() * sigma));
    let x = (-mu * mu / (2.0 * s)).exp();
    let tau = 2.0 * std::f64::consts::PI;
    let mean = sigma * x / tau.sqrt() + mu * (1.0 + e) / 2.0;
    let var = mu * mu * (1.0 - e * e) / 4.0 + s * (1.0 + e - x * x / std::f64::consts::PI) / 2.0
        - mu * sigma * x * e / tau.sqrt();
    (mean, var)
}

fn tiny_net() -> Mlp {
    Mlp::from_layers(vec![
        Layer::new(dmatrix![1.0, -0.5; 0.3, 2.0], dvector![0.1, -0.2]).unwrap(),
        Layer::new(dmatrix![0.7, -1.2; 0.4, 0.9], dvector![0.05, 0.3]).unwrap(),
        Layer::new(dmatrix![1.5, -1.0], dvector![0.3]).unwrap(),
    ])
    .unwrap()
}

#[test]
fn diagonal_mode_is_exactly_eqs_13_to_16_on_a_hand_computed_net() {
    let net = tiny_net();
    let (mu0, var0) = (dvector![0.2, -0.1], dvector![0.04, 0.09]);
    // Layer 1: p = W μ + b, s = (W∘W) σ².
    let p1 = [1.0 * 0.2 - 0.5 * -0.1 + 0.1, 0.3 * 0.2 + 2.0 * -0.1 - 0.2];
    let s1 = [1.0 * 0.04 + 0.25 * 0.09, 0.09 * 0.04 + 4.0 * 0.09];
    let h1: Vec<(f64, f64)> = (0..2).map(|k| textbook(p1[k], s1[k])).collect();
    let p2 = [
        0.7 * h1[0].0 - 1.2 * h1[1].0 + 0.05,
        0.4 * h1[0].0 + 0.9 * h1[1].0 + 0.3,
    ];
    let s2 = [
        0.49 * h1[0].1 + 1.44 * h1[1].1,
        0.16 * h1[0].1 + 0.81 * h1[1].1,
    ];
    let h2: Vec<(f64, f64)> = (0..2).map(|k| textbook(p2[k], s2[k])).collect();
    let mean = 1.5 * h2[0].0 - 1.0 * h2[1].0 + 0.3;
    let var = 2.25 * h2[0].1 + 1.0 * h2[1].1;

    let x = Gaussian::diagonal(mu0, &var0).unwrap();
    let m = net.propagate(&x, Propagation::Diagonal, None).unwrap();
    // Equal up to rounding (the textbook variance form itself cancels a few digits).
    assert!(
        (m.mean[0] - mean).abs() < 1e-14 * mean.abs(),
        "{} vs {mean}",
        m.mean[0]
    );
    assert!(
        (m.cov[(0, 0)] - var).abs() < 1e-13 * var,
        "{} vs {var}",
        m.cov[(0, 0)]
    );
}

#[test]
fn networks_without_hidden_layers_give_the_linear_gaussian_result() {
    let w = dmatrix![1.0, -2.0, 0.5; 0.3, 0.0, 1.5];
    let b = dvector![0.2, -0.4];
    let net = Mlp::from_layers(vec![Layer::new(w.clone(), b.clone()).unwrap()]).unwrap();
    let mu = dvector![0.3, -1.0, 2.0];
    let cov = dmatrix![0.5, 0.1, 0.0; 0.1, 0.4, -0.2; 0.0, -0.2, 0.3];
    let x = Gaussian::new(mu.clone(), cov.clone()).unwrap();
    for mode in [Propagation::Diagonal, Propagation::Correlated] {
        let m = net.propagate(&x, mode, Some(MeanGradient::Exact)).unwrap();
        assert!((&m.mean - (&w * &mu + &b)).amax() < 1e-14);
        assert!((&m.cov - &w * &cov * w.transpose()).amax() < 1e-14);
        assert_eq!(m.jacobian.unwrap(), w);
    }
}

#[test]
fn zero_covariance_is_exactly_the_deterministic_pass() {
    let net = test_network(11, &BIG);
    let mut r = rng(12);
    let x = DVector::from_fn(16, |_, _| r.random_range(-1.0..1.0));
    let point = Gaussian::point(x.clone()).unwrap();
    for mode in [Propagation::Diagonal, Propagation::Correlated] {
        for grad in [MeanGradient::Exact, MeanGradient::Paper] {
            let m = net.propagate(&point, mode, Some(grad)).unwrap();
            assert_eq!(m.mean, net.forward(&x).unwrap());
            assert_eq!(m.cov, DMatrix::zeros(4, 4));
            assert_eq!(m.jacobian.unwrap(), net.jacobian(&x).unwrap());
        }
    }
    // The step-function Jacobian (Eq. 18) is the derivative of F away from kinks.
    let fd = finite_difference(|v| net.forward(v).unwrap(), &x, 1e-7);
    assert!(rel_max_error(&net.jacobian(&x).unwrap(), &fd) < 1e-6);
}

#[test]
fn batch_propagation_matches_single_calls() {
    let net = test_network(5, &BIG);
    let mut r = rng(6);
    let means = DMatrix::from_fn(16, 64, |_, _| r.random_range(-1.0..1.0));
    let vars = DMatrix::from_fn(16, 64, |_, _| r.random_range(0.0..0.2));
    let (mean, covs) = net.propagate_batch(&means, &vars).unwrap();
    for k in [0, 17, 63] {
        let x =
            Gaussian::diagonal(means.column(k).into_owned(), &vars.column(k).into_owned()).unwrap();
        let m = net.propagate(&x, Propagation::Diagonal, None).unwrap();
        assert!((mean.column(k) - &m.mean).amax() < 1e-12);
        assert!((&covs[k] - &m.cov).amax() < 1e-12);
    }
}

struct Errors {
    /// Worst |ΔE| in Monte-Carlo standard errors, and as a fraction of the output std-dev.
    mean_se: f64,
    mean_rel_std: f64,
    /// Worst |ΔV| / V.
    var_rel: f64,
}

fn compare(
    net: &Mlp,
    x: &Gaussian,
    mode: Propagation,
    mc: &(DVector<f64>, DMatrix<f64>),
    n: usize,
) -> Errors {
    let m = net.propagate(x, mode, None).unwrap();
    let mut e = Errors {
        mean_se: 0.0,
        mean_rel_std: 0.0,
        var_rel: 0.0,
    };
    for i in 0..m.mean.len() {
        let v = mc.1[(i, i)];
        let d = (m.mean[i] - mc.0[i]).abs();
        e.mean_se = e.mean_se.max(d / (v / n as f64).sqrt());
        e.mean_rel_std = e.mean_rel_std.max(d / v.sqrt());
        e.var_rel = e.var_rel.max((m.cov[(i, i)] - v).abs() / v);
    }
    e
}

/// Where the input is centred.
#[derive(Clone, Copy, Debug)]
enum InputMean {
    /// μ = 0.
    Zero,
    /// μ ~ U[-1, 1]^16 (seeded).
    Uniform,
}

fn input_mean(kind: InputMean, seed: u64) -> DVector<f64> {
    let mut r = rng(100 + seed);
    match kind {
        InputMean::Zero => DVector::zeros(16),
        InputMean::Uniform => DVector::from_fn(16, |_, _| r.random_range(-1.0..1.0)),
    }
}

/// The Monte-Carlo acceptance test for the correlated mode, on inputs centred at 0;
/// the diagonal mode's errors are printed (they go in the docs' table) and must be worse.
/// (With means drawn from U[-1, 1] the correlated mode's worst variance error at σ = 1 is
/// larger, up to 17 % over nine networks: see `propagation_error_table` and the docs.)
#[test]
fn correlated_mode_matches_monte_carlo() {
    const N: usize = 100_000;
    for seed in [1, 2, 3] {
        let net = test_network(seed, &BIG);
        let mu = input_mean(InputMean::Zero, seed);
        for (std, var_tol) in [(0.01, 0.10), (0.3, 0.10), (1.0, 0.15)] {
            let x = Gaussian::isotropic(mu.clone(), std * std).unwrap();
            let mc = monte_carlo(&net, &mu, std, N, 1000 + seed);
            let c = compare(&net, &x, Propagation::Correlated, &mc, N);
            let d = compare(&net, &x, Propagation::Diagonal, &mc, N);
            println!(
                "seed {seed} std {std}: correlated mean {:.1} SE ({:.2}% std), var {:.1}% | diagonal mean {:.1} SE ({:.1}% std), var {:.1}%",
                c.mean_se,
                100.0 * c.mean_rel_std,
                100.0 * c.var_rel,
                d.mean_se,
                100.0 * d.mean_rel_std,
                100.0 * d.var_rel
            );
            // Mean within 5 % of the output std-dev plus 4 Monte-Carlo standard errors.
            let mean_ok = c.mean_rel_std <= 0.05 + 4.0 / (N as f64).sqrt();
            assert!(
                mean_ok,
                "seed {seed} std {std}: mean off by {:.2}% of std",
                100.0 * c.mean_rel_std
            );
            assert!(
                c.var_rel <= var_tol,
                "seed {seed} std {std}: variance off by {:.1}%",
                100.0 * c.var_rel
            );
            assert!(
                c.var_rel < d.var_rel,
                "correlated should beat diagonal on variance"
            );
        }
    }
}

#[test]
fn correlated_mode_with_a_full_input_covariance_matches_monte_carlo() {
    const N: usize = 100_000;
    let net = test_network(21, &BIG);
    let mut r = rng(22);
    let mu = DVector::from_fn(16, |_, _| r.random_range(-1.0..1.0));
    let l = DMatrix::from_fn(16, 16, |i, j| {
        if j <= i {
            r.random_range(-0.12..0.12)
        } else {
            0.0
        }
    });
    let cov = &l * l.transpose();
    let x = Gaussian::new(mu.clone(), cov.clone()).unwrap();
    // Monte Carlo of x = μ + L z.
    let mut acc = crate::support::rng(23);
    let z = DMatrix::from_fn(16, N, |_, _| {
        <rand_distr::StandardNormal as rand_distr::Distribution<f64>>::sample(
            &rand_distr::StandardNormal,
            &mut acc,
        )
    });
    let mut xs = &l * z;
    for mut c in xs.column_iter_mut() {
        c += &mu;
    }
    let y = net.forward_batch(&xs).unwrap();
    let mean = y.column_mean();
    let m = net.propagate(&x, Propagation::Correlated, None).unwrap();
    for i in 0..4 {
        let var = y.row(i).iter().map(|v| (v - mean[i]).powi(2)).sum::<f64>() / (N as f64 - 1.0);
        assert!((m.mean[i] - mean[i]).abs() <= 0.05 * var.sqrt() + 4.0 * (var / N as f64).sqrt());
        assert!(
            (m.cov[(i, i)] - var).abs() <= 0.10 * var,
            "output {i}: {} vs {var}",
            m.cov[(i, i)]
        );
    }
}

/// The Jacobian of `E[y]` returned by `propagate`.
fn jacobian_of(net: &Mlp, x: &Gaussian, mode: Propagation, gradient: MeanGradient) -> DMatrix<f64> {
    net.propagate(x, mode, Some(gradient))
        .unwrap()
        .jacobian
        .unwrap()
}

fn expected_mean<'a>(
    net: &'a Mlp,
    cov: &DMatrix<f64>,
    mode: Propagation,
) -> impl Fn(&DVector<f64>) -> DVector<f64> + 'a {
    let cov = cov.clone();
    move |mu: &DVector<f64>| {
        net.propagate(&Gaussian::new(mu.clone(), cov.clone()).unwrap(), mode, None)
            .unwrap()
            .mean
    }
}

#[test]
fn exact_jacobian_matches_finite_differences() {
    for seed in [31, 32] {
        let net = test_network(seed, &BIG);
        let mut r = rng(seed + 1);
        let mu = DVector::from_fn(16, |_, _| r.random_range(-1.0..1.0));
        for std in [0.01, 0.3, 1.0] {
            let cov = DMatrix::from_diagonal_element(16, 16, std * std);
            let x = Gaussian::new(mu.clone(), cov.clone()).unwrap();
            let exact = jacobian_of(&net, &x, Propagation::Diagonal, MeanGradient::Exact);
            let fd = finite_difference(
                expected_mean(&net, &cov, Propagation::Diagonal),
                &mu,
                1e-4 * std,
            );
            let err = rel_max_error(&exact, &fd);
            assert!(
                err < 1e-5,
                "seed {seed} std {std}: exact Jacobian off by {err:e}"
            );
            let paper = jacobian_of(&net, &x, Propagation::Diagonal, MeanGradient::Paper);
            let paper_err = rel_max_error(&paper, &fd);
            println!(
                "seed {seed} std {std}: exact {err:.1e}, paper {:.2}% of max|grad|",
                100.0 * paper_err
            );
            if std == 0.3 {
                assert!(
                    paper_err < 0.05,
                    "paper gradient off by {:.1}%",
                    100.0 * paper_err
                );
            }
        }
    }
}

#[test]
fn exact_jacobian_with_a_full_input_covariance() {
    let net = test_network(41, &[5, 30, 30, 3]);
    let mu = dvector![0.3, -0.2, 0.8, -1.0, 0.1];
    let mut r = rng(42);
    let l = DMatrix::from_fn(5, 5, |_, _| r.random_range(-0.3..0.3));
    let cov = &l * l.transpose();
    let x = Gaussian::new(mu.clone(), cov.clone()).unwrap();
    let exact = jacobian_of(&net, &x, Propagation::Diagonal, MeanGradient::Exact);
    let fd = finite_difference(expected_mean(&net, &cov, Propagation::Diagonal), &mu, 1e-5);
    assert!(rel_max_error(&exact, &fd) < 1e-5);
}

#[test]
fn correlated_mode_gradient_deviation_is_small() {
    let mut worst: f64 = 0.0;
    for seed in [51, 52, 53] {
        let net = test_network(seed, &BIG);
        let mut r = rng(seed + 1);
        let mu = DVector::from_fn(16, |_, _| r.random_range(-1.0..1.0));
        let cov = DMatrix::from_diagonal_element(16, 16, 0.09);
        let x = Gaussian::new(mu.clone(), cov.clone()).unwrap();
        let g = jacobian_of(&net, &x, Propagation::Correlated, MeanGradient::Paper);
        let fd = finite_difference(
            expected_mean(&net, &cov, Propagation::Correlated),
            &mu,
            3e-5,
        );
        worst = worst.max(rel_max_error(&g, &fd));
    }
    println!(
        "correlated-mode W A_n vs finite differences at std 0.3: {:.2}% of max|grad|",
        100.0 * worst
    );
    assert!(worst < 0.05);
}

/// Prints the table of the `nn` module docs (ignored: takes a while).
#[test]
#[ignore]
fn propagation_error_table() {
    const N: usize = 200_000;
    for (kind, std) in [InputMean::Zero, InputMean::Uniform]
        .into_iter()
        .flat_map(|k| [(k, 0.01), (k, 0.3), (k, 1.0)])
    {
        let mut worst = [0.0f64; 6];
        for seed in 1..=9 {
            let net = test_network(seed, &BIG);
            let mu = input_mean(kind, seed);
            let x = Gaussian::isotropic(mu.clone(), std * std).unwrap();
            let mc = monte_carlo(&net, &mu, std, N, 1000 + seed);
            let d = compare(&net, &x, Propagation::Diagonal, &mc, N);
            let c = compare(&net, &x, Propagation::Correlated, &mc, N);
            for (w, v) in worst.iter_mut().zip([
                d.mean_se,
                d.mean_rel_std,
                d.var_rel,
                c.mean_se,
                c.mean_rel_std,
                c.var_rel,
            ]) {
                *w = w.max(v);
            }
        }
        println!(
            "| {kind:?} | {std} | {:.1} SE ({:.1} %) | {:.0} % | {:.1} SE ({:.2} %) | {:.1} % |",
            worst[0],
            100.0 * worst[1],
            100.0 * worst[2],
            worst[3],
            100.0 * worst[4],
            100.0 * worst[5]
        );
    }
}
