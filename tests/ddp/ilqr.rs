//! iLQR against problems with known optima: a linear-quadratic chain (solved in closed form
//! by its first iteration), the same under an active action bound (the box-constrained
//! optimum by projected gradient ascent), and the cart-pole balanced from near upright on
//! its true model.

use nalgebra::{DMatrix, DVector, dmatrix, dvector};
use nnddp::Gaussian;
use nnddp::analytic::LinearModel;
use nnddp::control::{CartPoleConfig, CartPoleReward, CartPoleSwingUp};
use nnddp::ddp::{Chain, Criterion, IlqrConfig, IlqrPlanner, PlanRequest, Planner, Process};
use nnddp::task::{ActionBounds, QuadraticReward, StepTask};

/// The LQ chain `x' = A x + B u` (2-D state, 1-D action in `±limit`), stage reward
/// `−(xᵀx + 0.1 u²)`, terminal `−10 xᵀx`, over 8 steps, and its optimum by a dense solve:
/// the value is the concave quadratic `−uᵀ H u / 2 − gᵀ u + c`, whose `H` and `g` are
/// taken by central differences, maximised over the box by projected gradient ascent
/// (the plain Newton step when the box is not active).
fn lq_chain_optimum(limit: f64) -> (nnddp::ddp::Plan, DVector<f64>) {
    let ab = dmatrix![1.0, 0.1, 0.0; 0.0, 1.0, 0.1];
    let model = LinearModel::new(ab, dvector![0.0, 0.0]).unwrap();
    let bounds = ActionBounds::from_pairs(&[(-limit, limit)]).unwrap();
    let stage = QuadraticReward::target(DVector::zeros(3), &dvector![1.0, 1.0, 0.1]).unwrap();
    let terminal = QuadraticReward::target(DVector::zeros(2), &dvector![10.0, 10.0]).unwrap();
    let p = Process {
        model: &model,
        bounds: &bounds,
    };
    let steps = 8;
    let mut chain = Chain::from_processes(vec![p; steps])
        .unwrap()
        .with_reward(steps, &terminal)
        .unwrap();
    for k in 0..steps {
        chain = chain.with_stage_reward(k, &stage).unwrap();
    }
    let x0 = Gaussian::point(dvector![1.0, -0.5]).unwrap();
    // A tolerance far below the default's 1e-6: the first step is exact but for the bias
    // of `μ = 1e-6` on a step of size 100, which the second removes.
    let planner = IlqrPlanner::new(IlqrConfig {
        max_iterations: 10,
        tolerance: 1e-12,
        ..IlqrConfig::default()
    })
    .unwrap();
    let plan = planner
        .plan(&chain, &PlanRequest::new(0, x0.clone()).with_seed(3))
        .unwrap();
    let value = |u: &DVector<f64>| {
        let a: Vec<DVector<f64>> = (0..steps).map(|k| dvector![u[k]]).collect();
        let r = chain.rollout(0, &x0, &a, false).unwrap();
        chain.value(Criterion::Sum, &r)
    };
    let (h, mut grad, zero) = (1e-3, DVector::zeros(steps), DVector::zeros(steps));
    let mut hess = DMatrix::zeros(steps, steps);
    for i in 0..steps {
        let mut e = zero.clone();
        e[i] = h;
        grad[i] = (value(&e) - value(&-&e)) / (2.0 * h);
        for j in 0..steps {
            let mut f = zero.clone();
            f[j] = h;
            hess[(i, j)] = (value(&(&e + &f)) - value(&(&e - &f)) - value(&(&f - &e))
                + value(&(-&e - &f)))
                / (4.0 * h * h);
        }
    }
    let mut best = -hess.clone().lu().solve(&grad).unwrap();
    if best.amax() > limit {
        let rate = 1.0 / hess.symmetric_eigenvalues().amax();
        best = DVector::zeros(steps);
        for _ in 0..200_000 {
            best = (&best + (&grad + &hess * &best) * rate).map(|u| u.clamp(-limit, limit));
        }
    }
    (plan, best)
}

/// Every planned action within 1e-6 of the optimum's.
fn assert_actions_near(plan: &nnddp::ddp::Plan, best: &DVector<f64>) {
    for k in 0..best.len() {
        let a = plan.actions[k][0];
        assert!((a - best[k]).abs() < 1e-6, "{k}: {a} vs {}", best[k]);
    }
}

#[test]
fn ilqr_solves_a_linear_quadratic_chain_exactly() {
    let (plan, best) = lq_chain_optimum(100.0);
    assert_actions_near(&plan, &best);
    assert!(plan.report.iterations <= 3, "{:?}", plan.report);
}

#[test]
fn ilqr_reaches_the_box_constrained_optimum_of_a_linear_quadratic_chain() {
    // The unconstrained optimum pushes harder than ±0.5 at the start: the box is active.
    let (plan, best) = lq_chain_optimum(0.5);
    assert!(
        best.iter().filter(|u| u.abs() >= 0.5 - 1e-9).count() >= 1,
        "{best}"
    );
    assert_actions_near(&plan, &best);
    // Clamped controls get no feedback: iLQR settles in a few iterations, not the limit.
    assert!(plan.report.iterations <= 6, "{:?}", plan.report);
}

#[test]
fn ilqr_balances_the_cartpole_from_near_upright() {
    let mut task = CartPoleSwingUp::new(CartPoleConfig::default()).unwrap();
    let model = task.true_model();
    let bounds = task.action_bounds().clone();
    let reward = CartPoleReward::new(1.0, 0.25).unwrap();
    let terminal = reward.on_state();
    let p = Process {
        model: &model,
        bounds: &bounds,
    };
    let horizon = 15;
    let mut chain = Chain::from_processes(vec![p; horizon])
        .unwrap()
        .with_reward(horizon, &terminal)
        .unwrap();
    for k in 0..horizon {
        chain = chain.with_stage_reward(k, &reward).unwrap();
    }
    let planner = IlqrPlanner::new(IlqrConfig {
        max_iterations: 20,
        ..IlqrConfig::default()
    })
    .unwrap();
    let mut x = task.reset_to([0.1, 0.0, 0.15, 0.0]).unwrap();
    let mut guess: Vec<DVector<f64>> = vec![dvector![0.0]; horizon];
    let mut worst_last_second = 0.0f64;
    for t in 0..40 {
        let req = PlanRequest::new(0, Gaussian::point(x.clone()).unwrap())
            .with_seed(t)
            .with_guesses(vec![guess.clone()]);
        let plan = planner.plan(&chain, &req).unwrap();
        x = task.step(plan.first()).unwrap().state;
        guess = plan.actions[1..].to_vec();
        guess.push(plan.actions[horizon - 1].clone());
        if t >= 30 {
            // |θ| and the tip's distance from upright (pole length 1 m).
            let theta = x[3].atan2(x[2]);
            let tip = ((x[0] + x[3]).powi(2) + (x[2] - 1.0).powi(2)).sqrt();
            assert!(
                x[0].abs() < 0.5 && tip < 0.1,
                "t = {t}: x = {}, tip {tip}",
                x[0]
            );
            worst_last_second = worst_last_second.max(theta.abs());
        }
    }
    // Held from a 0.15 rad tilt: within 0.2 rad over the last second (the swing-up
    // benchmark's criterion), though the tip-only cost leaves a slow oscillation.
    assert!(worst_last_second < 0.2, "{worst_last_second}");
}
