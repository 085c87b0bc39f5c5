//! Angles kept on the unit circle (`UnitCircle`, `LearnerConfig::project_angles`): the
//! projected mean is on the circle, its Jacobian is the derivative of the projected mean,
//! its covariance is `T S Tᵀ`; the learner of a task that declares its angles predicts on
//! the circle; pairs that do not fit are typed errors.

use nalgebra::{DMatrix, DVector, dvector};
use nnddp::analytic::{FnModel, LinearModel};
use nnddp::control::{Pendulum, PendulumConfig};
use nnddp::ddp::{DdpConfig, DdpPlanner};
use nnddp::nn::NnConfig;
use nnddp::rl::{LearnerConfig, ModelKind, OnlineLearner};
use nnddp::task::Stepwise;
use nnddp::{Gaussian, ProcessModel, UnitCircle, check_angles};

use crate::support::finite_difference;

/// `[x, c, s] ↦ (x + 0.1 c, 1.2 c cos x − s sin x, 0.9 (c sin x + s cos x))`: a rotation
/// off the circle's radius, with its exact Jacobian.
fn off_circle() -> FnModel {
    let f = |v: &DVector<f64>| {
        let (x, c, s) = (v[0], v[1], v[2]);
        dvector![
            x + 0.1 * c,
            1.2 * (c * x.cos() - s * x.sin()),
            0.9 * (c * x.sin() + s * x.cos())
        ]
    };
    let j = |v: &DVector<f64>| {
        let (x, c, s) = (v[0], v[1], v[2]);
        let (sn, cs) = x.sin_cos();
        DMatrix::from_row_slice(
            3,
            3,
            &[
                1.0,
                0.1,
                0.0,
                1.2 * (-c * sn - s * cs),
                1.2 * cs,
                -1.2 * sn,
                0.9 * (c * cs - s * sn),
                0.9 * sn,
                0.9 * cs,
            ],
        )
    };
    FnModel::new(3, 3, f, j).unwrap()
}

#[test]
fn the_projected_mean_is_on_the_circle_with_its_exact_jacobian() {
    let model = UnitCircle::new(off_circle(), &[1]).unwrap();
    for v in [dvector![0.3, 0.8, 0.6], dvector![-1.1, -0.2, 0.9]] {
        let x = Gaussian::point(v.clone()).unwrap();
        let p = model.predict(&x, true).unwrap();
        assert!(
            (p.mean[1].hypot(p.mean[2]) - 1.0).abs() < 1e-14,
            "{}",
            p.mean
        );
        let raw = off_circle().predict(&x, false).unwrap().mean;
        assert_eq!(p.mean[0], raw[0]);
        // Same direction as the raw pair.
        assert!((p.mean[2].atan2(p.mean[1]) - raw[2].atan2(raw[1])).abs() < 1e-14);
        let mean = |u: &DVector<f64>| {
            model
                .predict(&Gaussian::point(u.clone()).unwrap(), false)
                .unwrap()
                .mean
        };
        let fd = finite_difference(mean, &v, 1e-6);
        let j = p.jacobian.unwrap();
        assert!((&j - &fd).amax() < 1e-8, "{j} vs {fd}");
    }
}

#[test]
fn the_projected_covariance_is_the_linearised_one() {
    // S of a noisy linear model, T by central differences of the projection.
    let a = DMatrix::from_row_slice(3, 3, &[0.2, 0.0, 0.1, 0.5, 0.3, 0.0, -0.4, 0.2, 0.6]);
    let b = dvector![0.0, 0.7, 0.5];
    let linear = LinearModel::with_noise(a, b, DMatrix::identity(3, 3) * 0.02).unwrap();
    let x = Gaussian::new(dvector![0.1, -0.2, 0.3], DMatrix::identity(3, 3) * 0.05).unwrap();
    let raw = linear.predict(&x, false).unwrap();
    let p = UnitCircle::new(linear, &[1])
        .unwrap()
        .predict(&x, false)
        .unwrap();
    let project = |y: &DVector<f64>| {
        let r = y[1].hypot(y[2]);
        dvector![y[0], y[1] / r, y[2] / r]
    };
    let t = finite_difference(project, &raw.mean, 1e-6);
    let want = &t * &raw.cov * t.transpose();
    assert!((&p.cov - &want).amax() < 1e-9, "{} vs {want}", p.cov);
    // No variance across the circle: the radial direction n has nᵀ cov n = 0.
    let n = dvector![0.0, p.mean[1], p.mean[2]];
    assert!((n.transpose() * &p.cov * &n)[0].abs() < 1e-12);
}

#[test]
fn pairs_that_do_not_fit_and_pairs_without_direction_are_typed_errors() {
    assert!(check_angles(&[0, 2], 4).is_ok());
    assert!(check_angles(&[2], 3).is_err());
    assert!(check_angles(&[0, 1], 4).is_err());
    assert!(UnitCircle::new(off_circle(), &[2]).is_err());
    let zero = LinearModel::new(DMatrix::zeros(3, 3), DVector::zeros(3)).unwrap();
    let model = UnitCircle::new(zero, &[1]).unwrap();
    let x = Gaussian::point(dvector![0.1, 0.2, 0.3]).unwrap();
    assert!(matches!(
        model.predict(&x, false),
        Err(nnddp::Error::InvalidParameter { .. })
    ));
}

/// One episode of a short pendulum with a small network; the largest distance of a
/// logged one-step prediction's `(cos θ, sin θ)` from the circle.
fn off_circle_after_one_episode(project_angles: bool) -> f64 {
    let config = PendulumConfig {
        steps: 20,
        ..PendulumConfig::default()
    };
    let mut task = Stepwise::new(Pendulum::new(config).unwrap()).unwrap();
    let nn = ModelKind::Nn(Box::new(NnConfig::default().with_hidden(&[16, 16])));
    let config = LearnerConfig {
        seed: 3,
        project_angles,
        ..LearnerConfig::receding_horizon(5)
    };
    let mut learner = OnlineLearner::new(&task, &nn, config).unwrap();
    let planner = DdpPlanner::new(DdpConfig {
        max_iterations: 2,
        ..DdpConfig::plain()
    })
    .unwrap();
    learner.run_episode(&mut task, &planner).unwrap(); // random actions, then a fit
    let record = learner.run_episode(&mut task, &planner).unwrap();
    let logged: Vec<_> = record.predictions.iter().flatten().collect();
    assert_eq!(logged.len(), 20);
    logged
        .iter()
        .map(|p| (p.mean[0].hypot(p.mean[1]) - 1.0).abs())
        .fold(0.0, f64::max)
}

#[test]
fn a_learner_keeps_the_declared_angles_on_the_circle() {
    assert!(off_circle_after_one_episode(true) < 1e-12);
    assert!(off_circle_after_one_episode(false) > 1e-6);
}

/// A planner that, before planning, rolls the chain it is given out at the corner of
/// every stage's bounds (full force and full hallucinated optimism) and records how far
/// the predicted `(cos θ, sin θ)` pairs leave the circle.
struct CircleSpy {
    inner: nnddp::ddp::CemPlanner,
    worst: std::sync::Mutex<f64>,
}

impl nnddp::ddp::Planner for CircleSpy {
    fn name(&self) -> &'static str {
        "spy"
    }
    fn criterion(&self) -> nnddp::ddp::Criterion {
        self.inner.criterion()
    }
    fn plan(
        &self,
        chain: &nnddp::ddp::Chain<'_>,
        request: &nnddp::ddp::PlanRequest,
    ) -> nnddp::Result<nnddp::ddp::Plan> {
        let n = request.stage;
        let corner: Vec<_> = chain.processes()[n..]
            .iter()
            .map(|p| p.bounds.upper().clone())
            .collect();
        let rollout = chain.rollout(n, &request.state, &corner, false)?;
        let off = rollout.states()[1..]
            .iter()
            .map(|x| (x.mean()[0].hypot(x.mean()[1]) - 1.0).abs())
            .fold(0.0, f64::max);
        let mut worst = self.worst.lock().unwrap();
        *worst = worst.max(off);
        self.inner.plan(chain, request)
    }
}

#[test]
fn hallucinated_optimism_keeps_the_angles_on_the_circle() {
    // Regression: the optimistic shift was added after the projection, off the circle.
    let config = PendulumConfig {
        steps: 10,
        ..PendulumConfig::default()
    };
    let mut task = Stepwise::new(Pendulum::new(config).unwrap()).unwrap();
    let kind = ModelKind::Ensemble {
        members: 3,
        params: Box::new(NnConfig::default().with_hidden(&[8, 8])),
        prior: 1.0,
    };
    let config = LearnerConfig {
        seed: 2,
        mean_propagation: true,
        optimism: Some(nnddp::rl::Optimism { beta: 2.0 }),
        ..LearnerConfig::receding_horizon(4)
    };
    let mut learner = OnlineLearner::new(&task, &kind, config).unwrap();
    let cem = nnddp::ddp::CemConfig {
        population: 8,
        max_iterations: 1,
        ..nnddp::ddp::CemConfig::default()
    };
    let spy = CircleSpy {
        inner: nnddp::ddp::CemPlanner::new(cem).unwrap(),
        worst: std::sync::Mutex::new(0.0),
    };
    learner.run_episode(&mut task, &spy).unwrap(); // random actions, then a fit
    learner.run_episode(&mut task, &spy).unwrap();
    let worst = *spy.worst.lock().unwrap();
    assert!(
        worst < 1e-12,
        "a hallucinated state {worst:e} off the circle"
    );
}
