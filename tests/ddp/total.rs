//! The total derivative through the propagated moments ([`Chain::total_gradient`]):
//! against central differences of the criterion's value (covariances moving with the
//! actions) on nonlinear chains of networks, LWR and analytic models, for every criterion,
//! with stage rewards, pulls and mean propagation; and DDP with it reaching a criterion's
//! optimum where the mean-path gradient does not.

use nalgebra::{DMatrix, DVector, dmatrix, dvector};
use nnddp::MeanGradient;
use nnddp::analytic::FnModel;
use nnddp::ddp::{
    Actions, Chain, Criterion, DdpConfig, DdpPlanner, GradientMode, PlanRequest, Planner,
};
use nnddp::task::{ActionBounds, ClosureReward, QuadraticReward};
use nnddp::{Gaussian, ProcessModel};

use crate::ddp::adjoint::{trained_lwr, trained_nn};
use crate::ddp::chain::{ACTION_DIMS, STATE_DIMS, bounds, chain, lwr_models, nn_models};

const CRITERIA: [Criterion; 4] = [
    Criterion::Sum,
    Criterion::ESum,
    Criterion::Ucb { kappa: 1.0 },
    Criterion::Lcb { kappa: 0.7 },
];

/// A reward on `x_3` with an analytic Hessian (differenced Hessians would limit the check).
fn smooth_reward() -> ClosureReward {
    ClosureReward::new(
        1,
        |x| (2.0 * x[0]).sin() - 0.5 * x[0] * x[0],
        |x| dvector![2.0 * (2.0 * x[0]).cos() - x[0]],
    )
    .unwrap()
    .with_hessian(|x| dmatrix![-4.0 * (2.0 * x[0]).sin() - 1.0])
}

fn quadratic() -> QuadraticReward {
    crate::ddp::chain::rewards().0
}

/// A control cost on process 0's input `[x_0; a_0]` (dimension 3).
fn stage_cost() -> QuadraticReward {
    QuadraticReward::new(
        0.0,
        dvector![0.1, 0.0, 0.2],
        dvector![0.0, 0.1, 0.0],
        dmatrix![0.3, 0.1, 0.0; 0.1, 0.2, 0.0; 0.0, 0.0, 0.5],
    )
    .unwrap()
}

fn start(n: usize) -> Gaussian {
    if n == 0 {
        Gaussian::new(dvector![0.2, -0.4], dmatrix![0.04, 0.01; 0.01, 0.02]).unwrap()
    } else {
        Gaussian::diagonal(dvector![0.1, -0.3], &dvector![0.01, 0.02]).unwrap()
    }
}

fn actions(n: usize) -> Actions {
    vec![dvector![0.3], dvector![], dvector![-0.1, 0.8]][n..].to_vec()
}

/// The worst relative error of the total gradient against central differences of the
/// pulled value, over every criterion, stages 0 and 2, with and without a pull.
fn check(chain: &Chain<'_>, tolerance: f64) -> f64 {
    let mut worst: f64 = 0.0;
    for &criterion in &CRITERIA {
        for n in [0, 2] {
            let (x, a) = (start(n), actions(n));
            let refs: Vec<DVector<f64>> = (n + 1..=3)
                .map(|k| DVector::from_element(STATE_DIMS[k], 0.1))
                .collect();
            let pulled = chain.pull(n, 0.3, &refs).unwrap();
            for pull in [None, Some(&pulled)] {
                let roll = chain.rollout(n, &x, &a, false).unwrap();
                let got = chain.total_gradient(criterion, &roll, pull).unwrap();
                let (want, _) = chain
                    .differenced_gradient(criterion, n, &x, &a, pull, 1e-5)
                    .unwrap();
                let scale = want.iter().map(|v| v.amax()).fold(0.0, f64::max);
                let err = got
                    .iter()
                    .zip(&want)
                    .map(|(g, w)| (g - w).amax())
                    .fold(0.0, f64::max)
                    / scale;
                assert!(
                    err < tolerance,
                    "{criterion:?} from stage {n}, pull {}: rel. error {err:e}\n{got:?}\n{want:?}",
                    pull.is_some()
                );
                worst = worst.max(err);
            }
        }
    }
    worst
}

/// The fixture chain of `models` with the quadratic reward on `x_1`, the smooth one on
/// `x_3` and the stage cost on process 0.
fn full_chain<'a, M: ProcessModel>(
    models: &'a [M],
    b: &'a [ActionBounds],
    q: &'a QuadraticReward,
    c: &'a ClosureReward,
    s: &'a QuadraticReward,
) -> Chain<'a> {
    chain(models, b, q, c).with_stage_reward(0, s).unwrap()
}

#[test]
fn total_gradient_of_network_chains_matches_differences() {
    let (b, q, c, s) = (bounds(), quadratic(), smooth_reward(), stage_cost());
    let paper = nn_models(11);
    let worst_paper = check(&full_chain(&paper, &b, &q, &c, &s), 1e-6);
    let online: Vec<_> = (0..3)
        .map(|k| {
            trained_nn(
                STATE_DIMS[k] + ACTION_DIMS[k],
                STATE_DIMS[k + 1],
                20 + k as u64,
            )
        })
        .collect();
    let worst_online = check(&full_chain(&online, &b, &q, &c, &s), 1e-6);
    println!("networks: paper {worst_paper:.2e}, on-line {worst_online:.2e}");
}

#[test]
fn total_gradient_of_lwr_chains_matches_differences() {
    let (b, q, c, s) = (bounds(), quadratic(), smooth_reward(), stage_cost());
    let exact = lwr_models(5);
    let worst = check(&full_chain(&exact, &b, &q, &c, &s), 1e-6);
    let slope: Vec<_> = (0..3)
        .map(|k| {
            let (dx, dy) = (STATE_DIMS[k] + ACTION_DIMS[k], STATE_DIMS[k + 1]);
            trained_lwr(dx, dy, MeanGradient::Paper, 30 + k as u64)
        })
        .collect();
    let worst_slope = check(&full_chain(&slope, &b, &q, &c, &s), 1e-6);
    println!("LWR: exact gradient {worst:.2e}, local slope {worst_slope:.2e}");
}

/// `x_{k+1} = f_k([x_k; a_k])` with smooth nonlinear `f_k` and their Jacobians.
fn analytic_models() -> Vec<FnModel> {
    let f0 = FnModel::new(
        3,
        3,
        |z| {
            dvector![
                (z[0] + z[2]).sin(),
                z[1] * z[2],
                z[0] * z[1] + 0.5 * z[2] * z[2]
            ]
        },
        |z| {
            let c = (z[0] + z[2]).cos();
            dmatrix![c, 0.0, c; 0.0, z[2], z[1]; z[1], z[0], z[2]]
        },
    )
    .unwrap();
    let f1 = FnModel::new(
        3,
        2,
        |z| dvector![z[0] * z[1] + z[2], (z[1] - z[2]).tanh()],
        |z| {
            let t = 1.0 - (z[1] - z[2]).tanh().powi(2);
            dmatrix![z[1], z[0], 1.0; 0.0, t, -t]
        },
    )
    .unwrap()
    .with_noise(DMatrix::identity(2, 2) * 0.01)
    .unwrap();
    let f2 = FnModel::new(
        4,
        1,
        |z| dvector![z[0] * z[2] + (z[1] * z[3]).sin()],
        |z| {
            let c = (z[1] * z[3]).cos();
            dmatrix![z[2], z[3] * c, z[0], z[1] * c]
        },
    )
    .unwrap();
    vec![f0, f1, f2]
}

#[test]
fn total_gradient_of_analytic_chains_matches_differences() {
    let (b, q, c, s) = (bounds(), quadratic(), smooth_reward(), stage_cost());
    let models = analytic_models();
    let worst = check(&full_chain(&models, &b, &q, &c, &s), 1e-6);
    let mean_only = full_chain(&models, &b, &q, &c, &s).with_mean_propagation();
    let worst_mean = check(&mean_only, 1e-6);
    println!("analytic: {worst:.2e}, mean propagation {worst_mean:.2e}");
}

#[test]
fn total_gradient_differs_from_the_mean_path_where_covariances_move() {
    let models = nn_models(11);
    let b = bounds();
    let (q, c) = crate::ddp::chain::rewards();
    let chain = chain(&models, &b, &q, &c);
    let (x, a) = (start(0), actions(0));
    let roll = chain.rollout(0, &x, &a, true).unwrap();
    for criterion in [Criterion::ESum, Criterion::Lcb { kappa: 0.7 }] {
        let total = chain.total_gradient(criterion, &roll, None).unwrap();
        let mean_path = chain.gradient(criterion, &roll, None).unwrap();
        let diff: f64 = total
            .iter()
            .zip(&mean_path)
            .map(|(t, m)| (t - m).norm_squared())
            .sum();
        let norm: f64 = total.iter().map(|t| t.norm_squared()).sum();
        println!(
            "{criterion:?}: the mean path misses {:.1} % of the gradient",
            100.0 * (diff / norm).sqrt()
        );
        assert!((diff / norm).sqrt() > 0.01);
    }
}

/// `x_1 = a + x_0 a` from `x_0 ~ N(0, 1)`: `μ_1 = a`, `Σ_1 = a²`, reward `−(x_1 − 1)²`.
/// `ESum = −(a − 1)² − a²` peaks at `a = 0.5`. The mean path, holding `Σ_1`, points
/// towards `a = 1`; only the line search on the true value holds it back, and under `Lcb`
/// it stops short of the optimum.
#[test]
fn ddp_with_the_total_gradient_reaches_the_criterion_optimum() {
    let model = FnModel::new(
        2,
        1,
        |z| dvector![z[1] + z[0] * z[1]],
        |z| dmatrix![z[1], 1.0 + z[0]],
    )
    .unwrap();
    let bounds = ActionBounds::from_pairs(&[(-2.0, 2.0)]).unwrap();
    let reward = QuadraticReward::target(dvector![1.0], &dvector![1.0]).unwrap();
    let chain = crate::support::one_stage_chain(&model, &bounds, &reward);
    let x0 = Gaussian::new(dvector![0.0], dmatrix![1.0]).unwrap();
    for criterion in [
        Criterion::ESum,
        Criterion::Lcb { kappa: 0.5 },
        Criterion::Ucb { kappa: 0.3 },
    ] {
        // Brute force over a fine grid of the criterion's value.
        let value = |a: f64| {
            let r = chain.rollout(0, &x0, &[dvector![a]], false).unwrap();
            chain.value(criterion, &r)
        };
        let best = (0..=40_000)
            .map(|i| -2.0 + 1e-4 * i as f64)
            .max_by(|a, b| value(*a).total_cmp(&value(*b)))
            .unwrap();
        let plan_with = |gradient| {
            let config = DdpConfig {
                criterion,
                gradient,
                ..DdpConfig::default()
            };
            let planner = DdpPlanner::new(config).unwrap();
            let request = PlanRequest::new(0, x0.clone()).with_seed(3);
            planner.plan(&chain, &request).unwrap().first()[0]
        };
        let total = plan_with(GradientMode::Total);
        let mean_path = plan_with(GradientMode::MeanPath);
        println!("{criterion:?}: optimum {best:.4}, total {total:.4}, mean path {mean_path:.4}");
        assert!(
            (total - best).abs() < 2e-3,
            "{criterion:?}: {total} vs {best}"
        );
        assert!(value(total) >= value(mean_path));
        if matches!(criterion, Criterion::Lcb { .. }) {
            assert!(
                (mean_path - best).abs() > 0.05,
                "the mean path found it too"
            );
        }
    }
}
