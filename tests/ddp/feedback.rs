//! The feedback law around an iLQR plan (`Plan::feedback`, `Feedback::roll_out`): on a
//! linear-quadratic chain the law of the optimal plan is the optimal policy, so rolled out
//! from another state, or from a later stage, it gives exactly the plan iLQR finds there;
//! without gains it is the plan's actions shifted; bad input is a typed error.

use nalgebra::{DMatrix, DVector, dmatrix, dvector};
use nnddp::Gaussian;
use nnddp::analytic::LinearModel;
use nnddp::ddp::{
    CemConfig, CemPlanner, Chain, Feedback, IlqrConfig, IlqrPlanner, Plan, PlanRequest, Planner,
    Process,
};
use nnddp::task::{ActionBounds, QuadraticReward};

const STEPS: usize = 8;

/// The LQ chain `x' = A x + B u` (a double integrator, 1-D action within ±100, never
/// active here), stage reward `−(xᵀx + 0.1 u²)`, terminal `−10 xᵀx`.
struct Lq {
    model: LinearModel,
    bounds: ActionBounds,
    stage: QuadraticReward,
    terminal: QuadraticReward,
}

impl Lq {
    fn new() -> Self {
        let ab = dmatrix![1.0, 0.1, 0.0; 0.0, 1.0, 0.1];
        Lq {
            model: LinearModel::new(ab, dvector![0.0, 0.0]).unwrap(),
            bounds: ActionBounds::from_pairs(&[(-100.0, 100.0)]).unwrap(),
            stage: QuadraticReward::target(DVector::zeros(3), &dvector![1.0, 1.0, 0.1]).unwrap(),
            terminal: QuadraticReward::target(DVector::zeros(2), &dvector![10.0, 10.0]).unwrap(),
        }
    }

    fn chain(&self) -> Chain<'_> {
        let p = Process {
            model: &self.model,
            bounds: &self.bounds,
        };
        let mut chain = Chain::from_processes(vec![p; STEPS])
            .unwrap()
            .with_reward(STEPS, &self.terminal)
            .unwrap();
        for k in 0..STEPS {
            chain = chain.with_stage_reward(k, &self.stage).unwrap();
        }
        chain
    }
}

fn ilqr() -> IlqrPlanner {
    IlqrPlanner::new(IlqrConfig {
        max_iterations: 10,
        tolerance: 1e-12,
        feedback_law: true,
        ..IlqrConfig::default()
    })
    .unwrap()
}

fn plan_from(chain: &Chain<'_>, stage: usize, x: &[f64]) -> Plan {
    let x = Gaussian::point(DVector::from_row_slice(x)).unwrap();
    ilqr()
        .plan(chain, &PlanRequest::new(stage, x).with_seed(5))
        .unwrap()
}

fn assert_same_actions(a: &[DVector<f64>], b: &[DVector<f64>], tol: f64) {
    assert_eq!(a.len(), b.len());
    for (k, (u, v)) in a.iter().zip(b).enumerate() {
        assert!((u - v).amax() <= tol, "step {k}: {u} vs {v}");
    }
}

#[test]
fn the_law_of_an_lq_optimum_is_the_optimal_policy_from_another_state() {
    let lq = Lq::new();
    let chain = lq.chain();
    let plan = plan_from(&chain, 0, &[1.0, -0.5]);
    let law = plan.feedback.as_ref().expect("iLQR gives its feedback law");
    assert_eq!(law.gains.len(), STEPS);
    // The gains are not zero (else the test below would be the open-loop plan's).
    assert!(law.gains.iter().all(|k| k.amax() > 1e-3));
    let other = [1.3, -0.1];
    let start = Gaussian::point(DVector::from_row_slice(&other)).unwrap();
    let rolled = law.roll_out(&chain, 0, &start, &plan.actions, 0).unwrap();
    let optimum = plan_from(&chain, 0, &other);
    assert_same_actions(&rolled, &optimum.actions, 1e-6);
    // The plan's own actions from the other state are not optimal.
    assert!((&plan.actions[0] - &optimum.actions[0]).amax() > 1e-2);
}

#[test]
fn the_law_shifted_to_a_later_stage_is_the_optimal_tail() {
    let lq = Lq::new();
    let chain = lq.chain();
    let plan = plan_from(&chain, 0, &[1.0, -0.5]);
    let law = plan.feedback.as_ref().unwrap();
    // Two steps on, somewhere else than the plan predicted.
    let x = [0.4, 0.7];
    let start = Gaussian::point(DVector::from_row_slice(&x)).unwrap();
    let rolled = law.roll_out(&chain, 2, &start, &plan.actions, 2).unwrap();
    assert_same_actions(&rolled, &plan_from(&chain, 2, &x).actions, 1e-6);
}

#[test]
fn without_gains_the_law_is_the_plan_shifted_with_its_last_action_repeated() {
    let lq = Lq::new();
    let chain = lq.chain();
    let actions: Vec<DVector<f64>> = (0..STEPS).map(|k| dvector![k as f64 - 3.5]).collect();
    let law = Feedback {
        states: vec![DVector::zeros(2); STEPS],
        gains: vec![DMatrix::zeros(1, 2); STEPS],
    };
    let start = Gaussian::point(dvector![0.2, 0.1]).unwrap();
    let rolled = law.roll_out(&chain, 0, &start, &actions, 3).unwrap();
    let mut expected = actions[3..].to_vec();
    expected.extend(std::iter::repeat_n(actions[STEPS - 1].clone(), 3));
    assert_same_actions(&rolled, &expected, 0.0);
}

#[test]
fn a_law_that_does_not_fit_its_plan_or_chain_is_a_typed_error() {
    let lq = Lq::new();
    let chain = lq.chain();
    let plan = plan_from(&chain, 0, &[1.0, -0.5]);
    let law = plan.feedback.clone().unwrap();
    let start = Gaussian::point(dvector![0.2, 0.1]).unwrap();
    let short = &plan.actions[..STEPS - 1];
    assert!(law.roll_out(&chain, 0, &start, short, 0).is_err());
    assert!(law.roll_out(&chain, 0, &start, &[], 0).is_err());
    let wrong_state = Gaussian::point(dvector![0.2, 0.1, 0.0]).unwrap();
    assert!(
        law.roll_out(&chain, 0, &wrong_state, &plan.actions, 0)
            .is_err()
    );
    let mut bad = law.clone();
    bad.gains[3] = DMatrix::zeros(2, 2);
    assert!(bad.roll_out(&chain, 0, &start, &plan.actions, 0).is_err());
    assert!(
        law.roll_out(&chain, STEPS + 1, &start, &plan.actions, 0)
            .is_err()
    );
}

#[test]
fn planners_without_a_law_give_none_and_plans_read_without_one_unless_asked() {
    let lq = Lq::new();
    let chain = lq.chain();
    let x = Gaussian::point(dvector![1.0, -0.5]).unwrap();
    let cem = CemPlanner::new(CemConfig::default()).unwrap();
    let plan = cem
        .plan(&chain, &PlanRequest::new(0, x).with_seed(1))
        .unwrap();
    assert!(plan.feedback.is_none());
    // A plan written before the field existed reads with no law.
    let json = serde_json::to_string(&plan).unwrap();
    assert!(!json.contains("feedback"));
    let back: Plan = serde_json::from_str(&json).unwrap();
    assert_eq!(back, plan);
}
