//! The single criterion bench binary. Groups:
//!
//! * `propagation`: moment propagation through a 16 → 200×3 → 4 network (weights
//!   `N(0, 1/fan_in)`, biases `U[-1, 1]`, input std 0.3): diagonal mean+covariance, with the
//!   exact and the paper Jacobian, the correlated mode with its Jacobian, the deterministic
//!   forward pass, a batch of 64 inputs, and 50 training updates (minibatch 10).
//! * `rectified`: the rectified-Gaussian moments of 600 units (one diagonal propagation),
//!   unit by unit and through the vectorised batch kernel.
//! * `lwr`: one LWR query (mean, covariance, Jacobian) with 1000 stored samples in 8-D.
//! * `planning`: one full plan from stage 0 over the pouring task's chain (states 2, 3, 5,
//!   4, 2; actions 1, 2, 0, 0) with 3×200 NN models (random weights) and with LWR models of
//!   100 samples each: the paper's multi-criteria DDP (defaults) and CEM (defaults).
//! * `pour`: one full pouring episode (grasp, move, approach, tipping flow control, return,
//!   settle) of a good pour with 100 particles, and with 300 and 1000 smaller ones filling
//!   the cup as much; and the scene before the authors' task (taller cup, equal spheres, no
//!   vibration) with 100 particles as the peer.
//! * `control`: one control step's re-plan over the time-stepped benchmarks' horizon
//!   (`control.rs`).
//! * `peak`: a 512³ f64 matrix product through matrixmultiply (nalgebra's kernel), the
//!   practical peak the batch propagation is compared with.
//!
//! `cargo bench --bench lib`; `bash benches/peers/run.sh` adds the numpy peer and ratios.

mod control;

use control::control;
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{DMatrix, DVector};
use nnddp::ddp::{
    CemConfig, CemPlanner, Chain, DdpConfig, DdpPlanner, PlanRequest, Planner, Process,
};
use nnddp::lwr::{Lwr, LwrConfig};
use nnddp::nn::{Init, Loss, MeanGradient, Mlp, OptimizerState, Propagation, TrainConfig, train};
use nnddp::nn::{NnConfig, NnModel};
use nnddp::pour::{FlowControl, PourConfig, PourTask, TaskConfig};
use nnddp::task::DecomposedTask;
use nnddp::task::{ActionBounds, QuadraticReward, Reward};
use nnddp::{Gaussian, LearningModel, ProcessModel};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use std::hint::black_box;

fn network() -> (Mlp, Gaussian) {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let net = Mlp::random(&[16, 200, 200, 200, 4], Init::MEAN_NET, &mut rng).expect("valid sizes");
    let mean = DVector::from_fn(16, |_, _| rng.random_range(-1.0..1.0));
    (net, Gaussian::isotropic(mean, 0.09).expect("valid std"))
}

fn propagation(c: &mut Criterion) {
    let (net, x) = network();
    let mut g = c.benchmark_group("propagation");
    g.bench_function("diagonal_mean_cov", |b| {
        b.iter(|| net.propagate(black_box(&x), Propagation::Diagonal, None))
    });
    g.bench_function("diagonal_mean_cov_exact_jacobian", |b| {
        b.iter(|| {
            net.propagate(
                black_box(&x),
                Propagation::Diagonal,
                Some(MeanGradient::Exact),
            )
        })
    });
    g.bench_function("diagonal_mean_cov_paper_jacobian", |b| {
        b.iter(|| {
            net.propagate(
                black_box(&x),
                Propagation::Diagonal,
                Some(MeanGradient::Paper),
            )
        })
    });
    g.bench_function("correlated_mean_cov_jacobian", |b| {
        b.iter(|| {
            net.propagate(
                black_box(&x),
                Propagation::Correlated,
                Some(MeanGradient::Paper),
            )
        })
    });
    g.bench_function("deterministic_forward", |b| {
        b.iter(|| net.forward(black_box(x.mean())))
    });
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
    let means = DMatrix::from_fn(16, 64, |_, _| rng.random_range(-1.0..1.0));
    let vars = DMatrix::from_element(16, 64, 0.09);
    g.bench_function("diagonal_batch64_mean_cov", |b| {
        b.iter(|| net.propagate_batch(black_box(&means), &vars))
    });
    g.finish();
}

/// One training update of the 16 → 200×3 → 4 network on a minibatch of 10 (the PyTorch
/// peer times the same step), and one warm re-fit of the on-line model on 40 samples.
fn training(c: &mut Criterion) {
    use nnddp::nn::{NnConfig, NnModel, Optimizer};
    let (net, _) = network();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
    let xs = DMatrix::from_fn(16, 10, |_, _| rng.random_range(-1.0..1.0));
    let ys = DMatrix::from_fn(4, 10, |_, _| rng.random_range(-1.0..1.0));
    let mut g = c.benchmark_group("training");
    // 50 updates per call, so the once-per-call costs (checks, refreshing W ∘ W) are
    // amortised as in real training; divide by 50 for the cost of one update.
    for (name, optimizer) in [
        ("train_50_updates_batch10_adadelta", Optimizer::PAPER),
        ("train_50_updates_batch10_adam", Optimizer::ADAM),
    ] {
        let mut params = TrainConfig::paper().fixed_updates(50);
        params.optimizer = optimizer;
        // Each sample starts from the same network and fresh accumulators: trained on for
        // thousands of updates against one minibatch, the gradients (and Adam's and
        // AdaDelta's squared averages) would sink into subnormal numbers, whose arithmetic
        // is many times slower and not what training looks like.
        g.bench_function(name, |b| {
            b.iter_batched(
                || (net.clone(), OptimizerState::default()),
                |(mut trained, mut state)| {
                    train(
                        &mut trained,
                        &mut state,
                        black_box(&xs),
                        &ys,
                        Loss::Squared,
                        &params,
                        &mut rng,
                    )
                },
                criterion::BatchSize::LargeInput,
            )
        });
    }
    let mut model = NnModel::new(16, 4, NnConfig::default()).expect("valid params");
    for _ in 0..40 {
        let x: DVector<f64> = DVector::from_fn(16, |_, _| rng.random_range(-1.0..1.0));
        let y = DVector::from_fn(4, |i, _| x[i] + 0.3 * (2.0 * x[i + 4]).sin());
        model.add_sample(&x, &y).expect("valid sample");
    }
    model.fit().expect("fits");
    g.sample_size(20);
    g.bench_function("online_refit_40_samples", |b| {
        b.iter_batched(
            || model.clone(),
            |mut m| m.fit().expect("fits"),
            criterion::BatchSize::LargeInput,
        )
    });
    g.finish();
}

fn rectified(c: &mut Criterion) {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let inputs: Vec<(f64, f64)> = (0..600)
        .map(|_| (rng.random_range(-2.0..2.0), rng.random_range(0.05..1.0)))
        .collect();
    let mut g = c.benchmark_group("rectified");
    g.bench_function("moments_600_units", |b| {
        b.iter(|| {
            inputs
                .iter()
                .map(|&(m, s)| nnddp::rectified::rectified_moments(black_box(m), s).var)
                .sum::<f64>()
        })
    });
    let (mus, vars): (Vec<f64>, Vec<f64>) = inputs.iter().copied().unzip();
    let mut out = nnddp::rectified::MomentColumns::default();
    g.bench_function("moments_600_units_batch", |b| {
        b.iter(|| nnddp::rectified::rectified_moments_batch(black_box(&mus), &vars, &mut out))
    });
    let (mut mean, mut var) = (Vec::new(), Vec::new());
    g.bench_function("values_600_units_batch", |b| {
        b.iter(|| {
            nnddp::rectified::rectified_values_batch(black_box(&mus), &vars, &mut mean, &mut var)
        })
    });
    g.finish();
}

fn lwr(c: &mut Criterion) {
    use nnddp::LearningModel;
    use nnddp::MeanGradient;
    use nnddp::lwr::{Lwr, LwrConfig};
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
    let mut model = Lwr::new(8, 2, LwrConfig::default()).expect("valid params");
    for _ in 0..1000 {
        let x: DVector<f64> = DVector::from_fn(8, |_, _| rng.random_range(-1.0..1.0));
        let y = DVector::from_vec(vec![x.sum().sin(), x[0] * x[1]]);
        model.add_sample(&x, &y).expect("finite sample");
    }
    let q = Gaussian::isotropic(DVector::from_element(8, 0.1), 0.0025).expect("valid std");
    let mut g = c.benchmark_group("lwr");
    g.bench_function("query_1000x8_slope", |b| {
        b.iter(|| model.predict_with(black_box(&q), Some(MeanGradient::Paper)))
    });
    g.bench_function("query_1000x8_exact_gradient", |b| {
        b.iter(|| model.predict_with(black_box(&q), Some(MeanGradient::Exact)))
    });
    g.finish();
}

fn peak(c: &mut Criterion) {
    let a = DMatrix::from_fn(512, 512, |r, c| ((r * 7 + c * 3) % 17) as f64 * 0.1);
    let bm = DMatrix::from_fn(512, 512, |r, c| ((r * 5 + c * 11) % 13) as f64 * 0.1);
    let mut g = c.benchmark_group("peak");
    g.sample_size(20);
    g.bench_function("dgemm_512", |b| b.iter(|| black_box(&a) * black_box(&bm)));
    g.finish();
}

/// One gradient of the pouring chain from stage 0: the paper's `Sum` on the mean path
/// (a rollout with Jacobians and its backward pass), the total derivative of `ESum` (a
/// rollout and the adjoints' backward pass) and its central differences.
fn gradients(
    group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    kind: &str,
    chain: &Chain<'_>,
    x0: &Gaussian,
) {
    let a = vec![
        DVector::from_row_slice(&[0.6]),
        DVector::from_row_slice(&[0.1, -0.2]),
        DVector::zeros(0),
        DVector::zeros(0),
    ];
    group.bench_function(format!("gradient_sum_mean_path_{kind}"), |b| {
        b.iter(|| {
            let roll = chain.rollout(0, x0, &a, true).expect("rollout");
            black_box(
                chain
                    .gradient(nnddp::ddp::Criterion::Sum, &roll, None)
                    .expect("grad"),
            )
        })
    });
    group.bench_function(format!("gradient_esum_total_{kind}"), |b| {
        b.iter(|| {
            let roll = chain.rollout(0, x0, &a, false).expect("rollout");
            let c = nnddp::ddp::Criterion::ESum;
            black_box(chain.total_gradient(c, &roll, None).expect("grad"))
        })
    });
    group.bench_function(format!("gradient_esum_differenced_{kind}"), |b| {
        b.iter(|| {
            let c = nnddp::ddp::Criterion::ESum;
            black_box(
                chain
                    .differenced_gradient(c, 0, x0, &a, None, 1e-4)
                    .expect("grad"),
            )
        })
    });
}

/// The pouring chain's models: NN (3×200, random) or LWR (100 random samples of a smooth map).
fn pour_models(kind: &str) -> Vec<Box<dyn ProcessModel>> {
    let dims = [(3, 3), (5, 5), (5, 4), (4, 2)];
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    dims.iter()
        .map(|&(dx, dy)| -> Box<dyn ProcessModel> {
            if kind == "nn" {
                let sizes = [dx, 200, 200, 200, dy];
                let mean = Mlp::random(&sizes, Init::MEAN_NET, &mut rng).expect("sizes");
                let error = Mlp::random(&sizes, Init::ERROR_NET, &mut rng).expect("sizes");
                Box::new(
                    NnModel::from_networks(mean, error, NnConfig::paper_training()).expect("nets"),
                )
            } else {
                let mut m = Lwr::new(dx, dy, LwrConfig::default()).expect("params");
                for _ in 0..100 {
                    let x = DVector::from_fn(dx, |_, _| rng.random_range(-1.0..1.0));
                    let y = DVector::from_fn(dy, |i, _| (x.sum() + i as f64).sin());
                    m.add_sample(&x, &y).expect("sample");
                }
                m.fit().expect("fit");
                Box::new(m)
            }
        })
        .collect()
}

fn planning(c: &mut Criterion) {
    let bounds = [
        ActionBounds::from_pairs(&[(0.0, 1.0)]).expect("bounds"),
        ActionBounds::from_pairs(&[(-0.5, 0.5), (-0.5, 0.5)]).expect("bounds"),
        ActionBounds::none(),
        ActionBounds::none(),
    ];
    let movement = QuadraticReward::target(
        DVector::zeros(5),
        &DVector::from_row_slice(&[1.0, 1.0, 1.0, 0.0, 0.0]),
    )
    .expect("reward");
    let outcome =
        QuadraticReward::linear(0.0, DVector::from_row_slice(&[1.0, -10.0])).expect("reward");
    let x0 = Gaussian::point(DVector::from_row_slice(&[0.2, -0.1])).expect("state");
    let ddp = DdpPlanner::new(DdpConfig::paper()).expect("config");
    let cem = CemPlanner::new(CemConfig::default()).expect("config");
    let mut group = c.benchmark_group("planning");
    group.sample_size(20);
    for kind in ["nn", "lwr"] {
        let models = pour_models(kind);
        let procs = models
            .iter()
            .zip(&bounds)
            .map(|(m, b)| Process {
                model: m.as_ref(),
                bounds: b,
            })
            .collect();
        let rewards: Vec<Option<&dyn Reward>> =
            vec![None, None, Some(&movement), None, Some(&outcome)];
        let chain = Chain::new(&[2, 3, 5, 4, 2], procs, rewards).expect("chain");
        let request = PlanRequest::new(0, x0.clone()).with_seed(7);
        gradients(&mut group, kind, &chain, &x0);
        group.bench_function(format!("ddp_pour_chain_{kind}"), |b| {
            b.iter(|| black_box(ddp.plan(&chain, &request).expect("plan")))
        });
        // CEM evaluates its population on rayon's pool (feature `parallel`): one thread,
        // the serial figure, and two, this machine's cores.
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("a thread pool");
            let name = format!("cem_pour_chain_{kind}_{threads}_threads");
            group.bench_function(name, |b| {
                b.iter(|| pool.install(|| black_box(cem.plan(&chain, &request).expect("plan"))))
            });
        }
    }
    group.finish();
}

/// The scene before the authors' task: a 6 × 6 × 10 cm cup with a 1.5 cm lip,
/// equal spheres, no approach or vibration, moves without acceleration limits, tipping at
/// 0.8 rad/s with the old stops' settings; the peer of the `pour` group.
fn previous_scene() -> PourConfig {
    // The simulated robot's cup is the previous scene's.
    let mut c = nnddp::pr2::SimPr2Config::robot_scene();
    c.motion.pour_height = 0.13;
    c.motion.acceleration = 1e6;
    c.flow = FlowControl::Tipping {
        speed: 0.8,
        pour_speed: 0.8,
        slow_from: 0.0,
        back_speed: 0.8,
        vibration_amplitude: 0.0,
        vibration_frequency: 0.0,
        max_angle: 2.4,
        hold_fraction: 0.01,
    };
    c.task = TaskConfig {
        timeout: 4.0,
        ..TaskConfig::normalised()
    };
    c
}

fn pour(c: &mut Criterion) {
    let mut group = c.benchmark_group("pour");
    group.sample_size(10);
    // The default scene with 100 particles, and with 300 and 1000 smaller ones filling the
    // cup as much (the same amounts per cup); the previous scene as the peer.
    let scaled = |particles: usize, radius: f64| {
        let mut c = PourConfig::default();
        c.material.particles = particles;
        c.material.radius = radius;
        c.task.amount_per_particle *= 100.0 / particles as f64;
        c
    };
    let good = [vec![0.5], vec![-0.03, 0.0], vec![], vec![]].map(DVector::from_vec);
    let old_good = [vec![0.5], vec![-0.06, 0.0], vec![], vec![]].map(DVector::from_vec);
    let cases = [
        ("episode_100", scaled(100, 0.005), &good),
        ("episode_300", scaled(300, 0.0035), &good),
        ("episode_1000", scaled(1000, 0.00235), &good),
        ("previous_scene_episode_100", previous_scene(), &old_good),
    ];
    for (name, config, actions) in cases {
        let mut task = PourTask::new(config).expect("valid config");
        group.bench_function(name, |b| {
            b.iter(|| {
                task.reset(3).expect("reset");
                for a in actions.iter() {
                    black_box(task.execute(a).expect("stage"));
                }
            })
        });
    }
    group.finish();
}

criterion_group!(
    benches,
    propagation,
    training,
    rectified,
    lwr,
    planning,
    pour,
    control,
    peak
);
criterion_main!(benches);
