//! The `control` group: one control step's plan (a re-plan from a warm start) over the
//! benchmarks' receding horizon, with the examples' default planner and network (64×64,
//! trained on 2000 random-action transitions of the state change, its angles kept on the
//! unit circle as the learner does):
//!
//! * `pendulum_ddp_nn`: Pendulum-v1, 20 steps, gradient ascent with a line search, 5
//!   iterations, 3 starting guesses (the `pendulum` example's defaults);
//! * `pendulum_ddp_true`: the same on the true model;
//! * `pendulum_ddp_nn_episode`: every re-plan of one 10 s episode (200 control steps
//!   from `reset(3)`, Gaussian propagation as in the example), the figure per control
//!   step as the throughput;
//! * `cartpole_cem_ilqr_nn`: the swing-up, 15 steps of 0.1 s, CEM (24 × 4) refined by
//!   iLQR (10 iterations at most), 3 guesses, on the models' means (the `cartpole`
//!   example's defaults); `cartpole_cem_ilqr_nn_h12`: the same over 12 steps (the
//!   previous default); `cartpole_cem_ilqr_nn_gaussian`: 15 steps with Gaussian
//!   propagation;
//! * `cartpole_cem_ilqr_nn_episode`: every re-plan of one 4 s episode (40 control steps
//!   from the hanging start, the plans executed on the task), the figure per control step
//!   as the throughput: one state's plan is not typical (near a swing-up iLQR runs to its
//!   limit, near rest it converges in a few iterations).
//! * `mountain_car_cem_ensemble_episode`: MountainCarContinuous-v0 with the
//!   `mountain_car` example's learner (an ensemble of 5 networks of 32×32 with randomised
//!   priors, optimism β = 2, CEM 64 × 4 with correlated noise over 80 steps on the means,
//!   a re-plan every 4 steps) after one random episode: the learner's own plans
//!   (`OnlineLearner::plan_stage`) of the first 200 steps of its next episode, each
//!   executed for 4 steps; the figure per control step (a quarter of a plan) as the
//!   throughput.

use criterion::{Criterion, Throughput};
use nalgebra::DVector;
use nnddp::control::{CartPoleConfig, CartPoleSwingUp, MountainCar, Pendulum};
use nnddp::ddp::{
    CemConfig, CemPlanner, Chain, DdpConfig, DdpPlanner, IlqrConfig, IlqrPlanner, PlanRequest,
    Planner, Process, Refined, StepRule,
};
use nnddp::nn::{NnConfig, NnModel};
use nnddp::rl::{LearnerConfig, ModelKind, OnlineLearner, Optimism, StagePlan};
use nnddp::task::{DecomposedTask, StepTask, Stepwise};
use nnddp::{Gaussian, LearningModel, ProcessModel, StateChange, UnitCircle};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use std::hint::black_box;

/// A 64×64 network of the state change trained on `samples` random-action transitions,
/// the task's angles on the unit circle.
fn trained<T: StepTask>(task: &mut T, samples: usize) -> UnitCircle<StateChange<NnModel>> {
    let (dx, du) = (task.state_dim(), task.action_bounds().dim());
    let params = NnConfig::default().with_hidden(&[64, 64]).with_seed(3);
    let mut model =
        StateChange::new(NnModel::new(dx + du, dx, params).expect("params")).expect("dims");
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let mut x = task.reset(1).expect("reset");
    for i in 0..samples {
        let u = task.action_bounds().sample(&mut rng);
        let step = task.step(&u).expect("step");
        let input = DVector::from_iterator(dx + du, x.iter().chain(u.iter()).copied());
        model.add_sample(&input, &step.state).expect("sample");
        x = step.state;
        if step.done || (i + 1) % task.steps() == 0 {
            x = task.reset(rng.random()).expect("reset");
        }
    }
    model.fit().expect("fit");
    UnitCircle::new(model, task.angles()).expect("the task's angles fit its state")
}

/// The chain of `horizon` steps of `model` with the task's rewards.
fn chain_of<'a, T: StepTask>(
    task: &'a T,
    model: &'a dyn ProcessModel,
    horizon: usize,
    mean_only: bool,
) -> Chain<'a> {
    let p = Process {
        model,
        bounds: task.action_bounds(),
    };
    let mut chain = Chain::from_processes(vec![p; horizon]).expect("chain");
    if mean_only {
        chain = chain.with_mean_propagation();
    }
    for k in 0..horizon {
        chain = chain
            .with_stage_reward(k, task.step_reward())
            .expect("reward");
    }
    if let Some(r) = task.terminal_reward() {
        chain = chain.with_reward(horizon, r).expect("reward");
    }
    chain
}

/// The previous plan shifted by one step, its last action repeated.
fn shifted(actions: &[DVector<f64>]) -> Vec<DVector<f64>> {
    let mut warm = actions[1..].to_vec();
    warm.push(actions[actions.len() - 1].clone());
    warm
}

/// One re-plan from `x` over `horizon` steps of `model`, from a warm start.
fn plan_step<T: StepTask>(
    c: &mut Criterion,
    (name, horizon, mean_only): (&str, usize, bool),
    task: &T,
    model: &dyn ProcessModel,
    planner: &dyn Planner,
    x: DVector<f64>,
) {
    let chain = chain_of(task, model, horizon, mean_only);
    let state = Gaussian::point(x).expect("state");
    let first = planner
        .plan(&chain, &PlanRequest::new(0, state.clone()).with_seed(1))
        .expect("plan");
    let request = PlanRequest::new(0, state)
        .with_seed(2)
        .with_guesses(vec![shifted(&first.actions)]);
    let mut group = c.benchmark_group("control");
    group.sample_size(20);
    group.bench_function(name, |b| {
        b.iter(|| black_box(planner.plan(&chain, &request).expect("plan")))
    });
    group.finish();
}

/// Every re-plan of one episode: the receding-horizon loop run once on the task itself
/// (from `reset(seed)`, each plan's first action executed, the next plan warm-started
/// from it), its requests recorded, then all of them planned again per iteration; the
/// throughput is plans (control steps) per second.
fn plan_episode<T: StepTask + Clone>(
    c: &mut Criterion,
    (name, horizon, seed, mean_only): (&str, usize, u64, bool),
    task: &T,
    model: &dyn ProcessModel,
    planner: &dyn Planner,
) {
    let chain = chain_of(task, model, horizon, mean_only);
    let mut world = task.clone();
    let mut x = world.reset(seed).expect("reset");
    let mut requests = Vec::new();
    let mut warm: Option<Vec<DVector<f64>>> = None;
    for t in 0..task.steps() {
        let state = Gaussian::point(x.clone()).expect("state");
        let request = PlanRequest::new(0, state)
            .with_seed(t as u64)
            .with_guesses(warm.iter().cloned().collect());
        let plan = planner.plan(&chain, &request).expect("plan");
        requests.push(request);
        let step = world.step(plan.first()).expect("step");
        warm = Some(shifted(&plan.actions));
        x = step.state;
        if step.done {
            break;
        }
    }
    let mut group = c.benchmark_group("control");
    group.sample_size(10);
    group.throughput(Throughput::Elements(requests.len() as u64));
    group.bench_function(name, |b| {
        b.iter(|| {
            for r in &requests {
                black_box(planner.plan(&chain, r).expect("plan"));
            }
        })
    });
    group.finish();
}

/// The `mountain_car` example's learner after one random episode, and the states and
/// previous plans of the first `steps` steps of its next episode (module docs).
fn mountain_car_episode(c: &mut Criterion, steps: usize) -> nnddp::Result<()> {
    let mut task = Stepwise::new(MountainCar::gymnasium())?;
    let kind = ModelKind::Ensemble {
        members: 5,
        params: Box::new(NnConfig {
            linear_ridge: None,
            ..NnConfig::default().with_hidden(&[32, 32])
        }),
        prior: 1.0,
    };
    let config = LearnerConfig {
        seed: 0,
        mean_propagation: true,
        refit_every: Some(200),
        project_angles: false,
        optimism: Some(Optimism { beta: 2.0 }),
        random_episodes: 1,
        replan_every: 4,
        ..LearnerConfig::receding_horizon(80)
    };
    let cem = CemPlanner::new(CemConfig {
        correlation: 0.95,
        population: 64,
        elites: 4,
        max_iterations: 4,
        initial_guesses: 2,
        ..CemConfig::default()
    })?;
    let mut learner = OnlineLearner::new(&task, &kind, config)?;
    learner.run_episode(&mut task, &cem)?;
    let mut x = task.reset(11)?;
    let mut requests: Vec<(usize, DVector<f64>, Option<StagePlan>)> = Vec::new();
    let mut previous: Option<StagePlan> = None;
    for n in (0..steps).step_by(4) {
        let plan = learner.plan_stage(&task, &cem, n, &x, n as u64, previous.as_ref())?;
        requests.push((n, x.clone(), previous.take()));
        for a in plan.actions().iter().take(4) {
            if !task.ended() {
                x = task.execute(a)?;
            }
        }
        previous = Some(plan);
        if task.ended() {
            break;
        }
    }
    let mut group = c.benchmark_group("control");
    group.sample_size(10);
    group.throughput(Throughput::Elements(4 * requests.len() as u64));
    group.bench_function("mountain_car_cem_ensemble_episode", |b| {
        b.iter(|| {
            for (n, x, previous) in &requests {
                let plan = learner.plan_stage(&task, &cem, *n, x, *n as u64, previous.as_ref());
                black_box(plan.expect("plan"));
            }
        })
    });
    group.finish();
    Ok(())
}

/// The group (module docs).
pub fn control(c: &mut Criterion) {
    let ddp = DdpPlanner::new(DdpConfig {
        step: StepRule::LINE_SEARCH,
        max_iterations: 5,
        initial_guesses: 3,
        tolerance: 0.0,
        ..DdpConfig::plain()
    })
    .expect("config");
    let mut pendulum = Pendulum::gymnasium();
    let model = trained(&mut pendulum, 2000);
    let x = pendulum.reset_to(2.5, 0.3).expect("reset");
    let case = ("pendulum_ddp_nn", 20, false);
    plan_step(c, case, &pendulum, &model, &ddp, x.clone());
    let exact = pendulum.true_model();
    let case = ("pendulum_ddp_true", 20, false);
    plan_step(c, case, &pendulum, &exact, &ddp, x);
    let case = ("pendulum_ddp_nn_episode", 20, 3, false);
    plan_episode(c, case, &pendulum, &model, &ddp);
    let mut cartpole = CartPoleSwingUp::new(CartPoleConfig::default()).expect("config");
    let model = trained(&mut cartpole, 2000);
    let cem = CemConfig {
        population: 24,
        elites: 4,
        max_iterations: 4,
        initial_guesses: 3,
        ..CemConfig::default()
    };
    let ilqr = IlqrConfig {
        max_iterations: 10,
        initial_guesses: 1,
        ..IlqrConfig::default()
    };
    let planner = Refined::new(
        CemPlanner::new(cem).expect("config"),
        IlqrPlanner::new(ilqr).expect("config"),
    );
    let x = cartpole.reset_to([0.0, 0.0, 2.0, 1.0]).expect("reset");
    let case = ("cartpole_cem_ilqr_nn", 15, true);
    plan_step(c, case, &cartpole, &model, &planner, x.clone());
    let case = ("cartpole_cem_ilqr_nn_h12", 12, true);
    plan_step(c, case, &cartpole, &model, &planner, x.clone());
    let case = ("cartpole_cem_ilqr_nn_gaussian", 15, false);
    plan_step(c, case, &cartpole, &model, &planner, x);
    let case = ("cartpole_cem_ilqr_nn_episode", 15, 7, true);
    plan_episode(c, case, &cartpole, &model, &planner);
    mountain_car_episode(c, 200).expect("the mountain car's learner");
}
