//! A user's model that breaks the `ProcessModel` contract (the shapes and finiteness of what
//! it returns) gets a typed error from the chain and the planners, never a panic or a NaN
//! inside `Ok`.

use nalgebra::{DMatrix, DVector, dvector};
use nnddp::analytic::LinearModel;
use nnddp::ddp::{Chain, DdpPlanner, IlqrPlanner, PlanRequest, Planner, Process};
use nnddp::task::{ActionBounds, QuadraticReward, Reward};
use nnddp::{Error, Gaussian, Prediction, ProcessModel};

/// How a model breaks the contract.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Breach {
    LongMean,
    NanMean,
    WrongCovariance,
    NanCovariance,
    NegativeVariance,
    NoJacobian,
    WrongJacobian,
    NanJacobian,
}

const BREACHES: [Breach; 8] = [
    Breach::LongMean,
    Breach::NanMean,
    Breach::WrongCovariance,
    Breach::NanCovariance,
    Breach::NegativeVariance,
    Breach::NoJacobian,
    Breach::WrongJacobian,
    Breach::NanJacobian,
];

/// `x' = x + a` with one breach of the contract.
struct Broken(LinearModel, Breach);

impl ProcessModel for Broken {
    fn input_dim(&self) -> usize {
        2
    }
    fn output_dim(&self) -> usize {
        1
    }
    fn can_predict(&self) -> bool {
        true
    }
    fn predict(&self, x: &Gaussian, with_jacobian: bool) -> nnddp::Result<Prediction> {
        let mut p = self.0.predict(x, with_jacobian)?;
        match self.1 {
            Breach::LongMean => p.mean = dvector![p.mean[0], 0.0],
            Breach::NanMean => p.mean[0] = f64::NAN,
            Breach::WrongCovariance => p.cov = DMatrix::identity(2, 2),
            Breach::NanCovariance => p.cov[(0, 0)] = f64::NAN,
            Breach::NegativeVariance => p.cov[(0, 0)] = -1.0,
            Breach::NoJacobian => p.jacobian = None,
            Breach::WrongJacobian => p.jacobian = p.jacobian.map(|j| j.transpose()),
            Breach::NanJacobian => {
                if let Some(j) = p.jacobian.as_mut() {
                    j[(0, 1)] = f64::NAN;
                }
            }
        }
        Ok(p)
    }
}

/// One stage `x_0 → x_1` through a given model, the action in `[−1, 1]`, rewarded for `x_1`
/// near 0.5, from `x_0 = 0`.
pub struct OneStage {
    bounds: ActionBounds,
    reward: QuadraticReward,
    pub x0: Gaussian,
}

impl OneStage {
    pub fn new() -> Self {
        OneStage {
            bounds: ActionBounds::from_pairs(&[(-1.0, 1.0)]).unwrap(),
            reward: QuadraticReward::target(dvector![0.5], &dvector![1.0]).unwrap(),
            x0: Gaussian::point(dvector![0.0]).unwrap(),
        }
    }

    /// The chain through `model`.
    pub fn chain<'a>(&'a self, model: &'a dyn ProcessModel) -> Chain<'a> {
        let process = Process {
            model,
            bounds: &self.bounds,
        };
        Chain::new(
            &[1, 1],
            vec![process],
            vec![None, Some(&self.reward as &dyn Reward)],
        )
        .unwrap()
    }
}

/// Whether the breach shows only when a Jacobian is asked for.
fn needs_jacobian(b: Breach) -> bool {
    matches!(
        b,
        Breach::NoJacobian | Breach::WrongJacobian | Breach::NanJacobian
    )
}

#[test]
fn a_model_that_breaks_its_contract_is_a_typed_error() {
    let noisy = LinearModel::with_noise(
        DMatrix::from_row_slice(1, 2, &[1.0, 1.0]),
        DVector::zeros(1),
        DMatrix::from_element(1, 1, 0.01),
    )
    .unwrap();
    let stage = OneStage::new();
    let x0 = &stage.x0;
    for breach in BREACHES {
        let model = Broken(noisy.clone(), breach);
        let chain = stage.chain(&model);
        let rollout = chain.rollout(0, x0, &[dvector![0.2]], needs_jacobian(breach));
        let planned = [
            DdpPlanner::default().plan(&chain, &PlanRequest::new(0, x0.clone())),
            IlqrPlanner::default().plan(&chain, &PlanRequest::new(0, x0.clone())),
        ];
        for result in std::iter::once(rollout.map(|_| ())).chain(planned.map(|p| p.map(|_| ()))) {
            match result {
                Err(Error::DimensionMismatch { what, .. })
                | Err(Error::NonFinite { what })
                | Err(Error::InvalidParameter { reason: what, .. }) => {
                    assert!(what.contains("process 0"), "{breach:?}: {what}")
                }
                other => panic!("{breach:?}: {other:?}"),
            }
        }
    }
}
