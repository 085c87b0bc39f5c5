//! Property test: a user's model that returns anything at all (means, covariances and
//! Jacobians of drawn shapes and values, edges included) gets a typed error or a finite
//! result from rollouts and every planner, never a panic and never a non-finite value
//! inside `Ok`.

use nalgebra::{DMatrix, dvector};
use nnddp::ddp::{CemPlanner, DdpPlanner, IlqrPlanner, PlanRequest, Planner};
use nnddp::{Gaussian, Prediction, ProcessModel};
use proptest::prelude::*;

use super::properties::{all_finite, float, runner, vector};
use crate::ddp::model_contract::OneStage;

/// A model `R² → R¹` that answers every input with the same drawn prediction.
struct Drawn(Prediction);

impl ProcessModel for Drawn {
    fn input_dim(&self) -> usize {
        2
    }
    fn output_dim(&self) -> usize {
        1
    }
    fn can_predict(&self) -> bool {
        true
    }
    fn predict(&self, _: &Gaussian, _: bool) -> nnddp::Result<Prediction> {
        Ok(self.0.clone())
    }
}

/// A matrix of drawn shape (0-2 × 0-3) and values.
fn any_matrix() -> impl Strategy<Value = DMatrix<f64>> {
    (0usize..=2, 0usize..=3).prop_flat_map(|(r, c)| shaped(r, c))
}

/// A `rows × cols` matrix of drawn values.
fn shaped(rows: usize, cols: usize) -> impl Strategy<Value = DMatrix<f64>> {
    prop::collection::vec(float(), rows * cols).prop_map(move |v| DMatrix::from_vec(rows, cols, v))
}

/// Mostly the contract's shape (`rows × cols`), so that values and other breaches are
/// drawn behind it, sometimes any shape.
fn matrix(rows: usize, cols: usize) -> impl Strategy<Value = DMatrix<f64>> {
    prop_oneof![3 => shaped(rows, cols), 1 => any_matrix()]
}

#[test]
fn a_model_returning_anything_is_a_typed_error_or_a_finite_plan() {
    let stage = OneStage::new();
    let x0 = &stage.x0;
    let cases = (vector(0..=2), matrix(1, 1), prop::option::of(matrix(1, 2)));
    runner(11, 512)
        .run(&cases, |(mean, cov, jacobian)| {
            let model = Drawn(Prediction {
                mean,
                cov,
                jacobian,
            });
            let chain = stage.chain(&model);
            for with_jacobian in [false, true] {
                if let Ok(r) = chain.rollout(0, x0, &[dvector![0.2]], with_jacobian) {
                    prop_assert!(r.states().iter().all(|s| all_finite(s.mean().iter())));
                    prop_assert!(r.rewards().iter().flatten().all(|m| m.mean.is_finite()));
                }
            }
            let planners: [Box<dyn Planner>; 3] = [
                Box::new(DdpPlanner::default()),
                Box::new(IlqrPlanner::default()),
                Box::new(CemPlanner::default()),
            ];
            for planner in &planners {
                if let Ok(plan) = planner.plan(&chain, &PlanRequest::new(0, x0.clone())) {
                    prop_assert!(plan.actions.iter().all(|a| all_finite(a.iter())));
                    prop_assert!(plan.value.is_none_or(f64::is_finite), "{:?}", plan.value);
                }
            }
            Ok(())
        })
        .unwrap();
}
