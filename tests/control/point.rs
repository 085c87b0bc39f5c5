//! `ProcessModel::predict_point` and `predict_points`, the chains on the models' means: the
//! networks, the state-change and unit-circle wrappers return the mean and Jacobian of
//! `predict` (the means of `predict_batch`) bit for bit without the covariance's work, so
//! a cart-pole re-plan through them is the plan through `predict`, action for action; bad
//! queries are typed errors.

use nalgebra::{DVector, dvector};
use nnddp::control::{CartPoleConfig, CartPoleSwingUp};
use nnddp::ddp::{
    CemConfig, CemPlanner, Chain, IlqrConfig, IlqrPlanner, PlanRequest, Planner, Process, Refined,
};
use nnddp::nn::{NnConfig, NnModel};
use nnddp::task::StepTask;
use nnddp::{Error, Gaussian, LearningModel, Prediction, ProcessModel, StateChange, UnitCircle};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

/// The change of the cart-pole's state learned from `samples` random-action steps, with
/// (`ridge`) or without the affine part.
fn learned(task: &mut CartPoleSwingUp, samples: usize, ridge: Option<f64>) -> StateChange<NnModel> {
    let params = NnConfig {
        linear_ridge: ridge,
        ..NnConfig::default().with_hidden(&[24, 24]).with_seed(4)
    };
    let mut model = StateChange::new(NnModel::new(6, 5, params).unwrap()).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(8);
    let mut x = task.reset(2).unwrap();
    for i in 0..samples {
        let u = task.action_bounds().sample(&mut rng);
        let step = task.step(&u).unwrap();
        let input = DVector::from_iterator(6, x.iter().chain(u.iter()).copied());
        model.add_sample(&input, &step.state).unwrap();
        x = if step.done || (i + 1) % task.steps() == 0 {
            task.reset(rng.random()).unwrap()
        } else {
            step.state
        };
    }
    model.fit().unwrap();
    model
}

/// A model that forwards `predict` and `predict_batch` only, so chains over it take the
/// default `predict_point` and `predict_points` (the full predictions, their covariances
/// dropped).
struct FullOnly<'a>(&'a dyn ProcessModel);

impl ProcessModel for FullOnly<'_> {
    crate::support::forward_dims!();
    fn predict(&self, x: &Gaussian, with_jacobian: bool) -> nnddp::Result<Prediction> {
        self.0.predict(x, with_jacobian)
    }
    fn predict_batch(&self, inputs: &[Gaussian]) -> nnddp::Result<Vec<Prediction>> {
        self.0.predict_batch(inputs)
    }
}

fn assert_same_points(model: &dyn ProcessModel, xs: &[DVector<f64>]) {
    let points: Vec<Gaussian> = xs
        .iter()
        .map(|x| Gaussian::point(x.clone()).unwrap())
        .collect();
    let batch: Vec<DVector<f64>> = model
        .predict_batch(&points)
        .unwrap()
        .into_iter()
        .map(|p| p.mean)
        .collect();
    assert_eq!(model.predict_points(xs).unwrap(), batch);
}

fn assert_same_point(model: &dyn ProcessModel, x: &DVector<f64>) {
    for with_jacobian in [false, true] {
        let point = model.predict_point(x, with_jacobian).unwrap();
        let full = model
            .predict(&Gaussian::point(x.clone()).unwrap(), with_jacobian)
            .unwrap();
        assert_eq!(point.mean, full.mean);
        assert_eq!(point.jacobian, full.jacobian);
        assert_eq!(point.jacobian.is_some(), with_jacobian);
    }
}

#[test]
fn point_predictions_are_the_full_ones_bit_for_bit() {
    let mut task = CartPoleSwingUp::new(CartPoleConfig::default()).unwrap();
    let inputs = [
        dvector![0.1, -0.4, -0.9, 0.3, 1.5, 4.0],
        dvector![-1.2, 2.0, 0.6, -0.8, -6.0, -9.5],
        dvector![0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
    ];
    for ridge in [Some(1e-3), None] {
        let model = learned(&mut task, 150, ridge);
        let circle = UnitCircle::new(learned(&mut task, 150, ridge), task.angles()).unwrap();
        for x in &inputs {
            assert_same_point(model.inner(), x);
            assert_same_point(&model, x);
            assert_same_point(&circle, x);
            assert_same_point(&&circle, x);
            assert_same_point(&FullOnly(&circle), x);
        }
        for xs in [&inputs[..], &inputs[..1]] {
            assert_same_points(model.inner(), xs);
            assert_same_points(&model, xs);
            assert_same_points(&circle, xs);
        }
    }
}

#[test]
fn a_re_plan_on_the_means_is_the_same_through_points() {
    let mut task = CartPoleSwingUp::new(CartPoleConfig::default()).unwrap();
    let model = UnitCircle::new(learned(&mut task, 300, Some(1e-3)), task.angles()).unwrap();
    let full = FullOnly(&model);
    let plans_on = |m: &dyn ProcessModel| -> Vec<(Vec<DVector<f64>>, Option<f64>)> {
        let p = Process {
            model: m,
            bounds: task.action_bounds(),
        };
        let mut chain = Chain::from_processes(vec![p; 10])
            .unwrap()
            .with_mean_propagation();
        for k in 0..10 {
            chain = chain.with_stage_reward(k, task.step_reward()).unwrap();
        }
        let planner = Refined::new(
            CemPlanner::new(CemConfig {
                population: 12,
                elites: 3,
                max_iterations: 2,
                initial_guesses: 2,
                ..CemConfig::default()
            })
            .unwrap(),
            IlqrPlanner::new(IlqrConfig {
                max_iterations: 6,
                initial_guesses: 1,
                ..IlqrConfig::default()
            })
            .unwrap(),
        );
        [[0.0, 0.0, 3.0, 0.0], [0.3, -1.0, 0.4, 2.0]]
            .iter()
            .map(|s| {
                let mut t = task.clone();
                let x = t.reset_to(*s).unwrap();
                let request = PlanRequest::new(0, Gaussian::point(x).unwrap()).with_seed(3);
                let plan = planner.plan(&chain, &request).unwrap();
                (plan.actions, plan.value)
            })
            .collect()
    };
    let through_points = plans_on(&model);
    assert_eq!(through_points, plans_on(&full));
    assert!(
        through_points
            .iter()
            .all(|(a, v)| a.len() == 10 && v.is_some())
    );
}

#[test]
fn bad_point_queries_are_typed_errors() {
    let mut task = CartPoleSwingUp::new(CartPoleConfig::default()).unwrap();
    let model = UnitCircle::new(learned(&mut task, 60, Some(1e-3)), task.angles()).unwrap();
    assert!(matches!(
        model.predict_point(&dvector![0.0, 1.0], false),
        Err(Error::DimensionMismatch { .. })
    ));
    let nan = dvector![0.0, 0.0, 1.0, f64::NAN, 0.0, 0.0];
    assert!(matches!(
        model.predict_point(&nan, true),
        Err(Error::NonFinite { .. })
    ));
    let fine = dvector![0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
    assert!(matches!(
        model.predict_points(&[fine.clone(), nan.clone()]),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        model.predict_points(&[fine, dvector![1.0]]),
        Err(Error::DimensionMismatch { .. })
    ));
    let huge = dvector![0.0, 0.0, 1.0, 1e300, 0.0, 0.0];
    assert!(matches!(
        model.predict_point(&huge, false),
        Err(Error::TooLarge { .. })
    ));
    let fresh = NnModel::new(6, 5, NnConfig::default()).unwrap();
    assert!(matches!(
        fresh.predict_point(&DVector::zeros(6), false),
        Err(Error::NotEnoughSamples { .. })
    ));
}
