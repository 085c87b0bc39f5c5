//! The network model against the LWR baseline on the paper's 1-D toy problems (a step and
//! the noisy line of Fig. 4) and a 2-D nonlinear function: mean ± std-dev bands side by side,
//! test RMSE and the fraction of test targets inside the predicted ±2σ band.
//!
//! `cargo run --release --example models_compare -- --out out/models_compare`

use clap::Parser;
use nnddp::fsio::write_csv;
use nnddp::plot::{
    BLUE_, GREY_, ORANGE_, Panel, Series, draw_grid, padded_range, prepare_output as prepare,
};

use nalgebra::DVector;
use nnddp::lwr::{Lwr, LwrConfig};
use nnddp::nn::{NnConfig, NnModel};
use nnddp::{Gaussian, LearningModel, ProcessModel};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

/// The result type of `main`: an error prints its message and causes, not its debug form.
type AppResult<T = ()> = anyhow::Result<T>;

#[derive(Parser)]
#[command(about = "NN vs LWR on toy problems")]
struct Args {
    /// Output folder for the PNG, CSV and JSON files.
    #[arg(long, default_value = "out/models_compare")]
    out: std::path::PathBuf,
    /// Training samples per problem.
    #[arg(long, default_value_t = 100)]
    samples: usize,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// A regression problem: input dimension, a sampler of x, and a noisy target.
struct Problem {
    name: &'static str,
    dim: usize,
    sample_x: fn(&mut Xoshiro256PlusPlus) -> DVector<f64>,
    target: fn(&DVector<f64>, &mut Xoshiro256PlusPlus) -> f64,
    truth: fn(&DVector<f64>) -> f64,
}

fn problems() -> Vec<Problem> {
    vec![
        Problem {
            name: "step",
            dim: 1,
            sample_x: |r| DVector::from_element(1, r.random_range(-3.0..3.0)),
            target: |x, r| if x[0] > 0.0 { 1.0 } else { 0.0 } + r.random_range(-0.1..0.1),
            truth: |x| if x[0] > 0.0 { 1.0 } else { 0.0 },
        },
        Problem {
            name: "noisy_linear",
            dim: 1,
            sample_x: |r| DVector::from_element(1, r.random_range(-4.0..4.0)),
            target: |x, r| {
                let a = if x[0].abs() < 2.0 { 1.0 } else { 0.25 };
                0.5 * x[0] + r.random_range(-a..a)
            },
            truth: |x| 0.5 * x[0],
        },
        Problem {
            name: "nonlinear_2d",
            dim: 2,
            sample_x: |r| DVector::from_fn(2, |_, _| r.random_range(-2.0..2.0)),
            target: |x, r| {
                (1.5 * x[0]).sin() * x[1].cos() + 0.2 * x[1] + r.random_range(-0.05..0.05)
            },
            truth: |x| (1.5 * x[0]).sin() * x[1].cos() + 0.2 * x[1],
        },
    ]
}

/// Test RMSE against noisy targets and the fraction inside ±2σ.
fn score(model: &dyn ProcessModel, test: &[(DVector<f64>, f64)]) -> AppResult<(f64, f64)> {
    let (mut sq, mut inside) = (0.0, 0usize);
    for (x, y) in test {
        let p = model.predict(&Gaussian::point(x.clone())?, false)?;
        sq += (p.mean[0] - y).powi(2);
        if (p.mean[0] - y).abs() <= 2.0 * p.cov[(0, 0)].sqrt() {
            inside += 1;
        }
    }
    Ok((
        (sq / test.len() as f64).sqrt(),
        inside as f64 / test.len() as f64,
    ))
}

/// Mean ± std along x_0 (the other inputs at 0), for plotting.
fn slice(
    model: &dyn ProcessModel,
    dim: usize,
    range: (f64, f64),
) -> AppResult<Vec<(f64, f64, f64)>> {
    (0..=200)
        .map(|i| {
            let x0 = range.0 + (range.1 - range.0) * i as f64 / 200.0;
            let mut x = DVector::zeros(dim);
            x[0] = x0;
            let p = model.predict(&Gaussian::point(x)?, false)?;
            Ok((x0, p.mean[0], p.cov[(0, 0)].sqrt()))
        })
        .collect()
}

fn main() -> AppResult {
    let args = Args::parse();
    if args.samples < 3 {
        anyhow::bail!("--samples must be at least 3");
    }
    let out = prepare(&args.out)?;
    let mut panels = Vec::new();
    let mut results = Vec::new();
    for (k, problem) in problems().iter().enumerate() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(args.seed * 100 + k as u64);
        let data = draw_samples(problem, args.samples, &mut rng);
        let test = draw_samples(problem, 1000, &mut rng);
        let (nn, lwr) = fit_both(problem, &data, args.seed + k as u64)?;
        let mut rows = Vec::new();
        for (label, model, color) in [
            ("NN", &nn as &dyn ProcessModel, BLUE_),
            ("LWR", &lwr as &dyn ProcessModel, ORANGE_),
        ] {
            let (rmse, coverage) = score(model, &test)?;
            results.push(serde_json::json!({"problem": problem.name, "model": label, "test_rmse": rmse, "inside_2sigma": coverage}));
            let range = padded_range(data.iter().map(|(x, _)| x[0]));
            let curve = slice(model, problem.dim, range)?;
            for &(x, m, s) in &curve {
                let mut probe = DVector::zeros(problem.dim);
                probe[0] = x;
                let is_lwr = if label == "NN" { 0.0 } else { 1.0 };
                rows.push(vec![is_lwr, x, m, s, (problem.truth)(&probe)]);
            }
            let title = format!(
                "{}: {label} (test RMSE {rmse:.3}, {:.0} % inside ±2σ)",
                problem.name,
                100.0 * coverage
            );
            panels.push(slice_panel(problem, &data, &curve, range, title, color));
        }
        let header = ["model_is_lwr", "x0", "mean", "std", "truth"];
        write_csv(&out.join(format!("{}.csv", problem.name)), &header, &rows)?;
    }
    draw_grid(&out.join("models_compare.png"), 620, 380, 2, &panels)?;
    let summary = serde_json::json!({"example": "models_compare", "samples": args.samples, "results": results, "out": out.display().to_string()});
    nnddp::fsio::write_atomic(out.join("summary.json"), summary.to_string().as_bytes())?;
    println!("{summary}");
    Ok(())
}

/// `n` samples `(x, y)` of a problem.
fn draw_samples(
    problem: &Problem,
    n: usize,
    rng: &mut Xoshiro256PlusPlus,
) -> Vec<(DVector<f64>, f64)> {
    (0..n)
        .map(|_| {
            let x = (problem.sample_x)(rng);
            let y = (problem.target)(&x, rng);
            (x, y)
        })
        .collect()
}

/// The network (paper training, 2×200) and LWR, both fitted on `data`.
fn fit_both(
    problem: &Problem,
    data: &[(DVector<f64>, f64)],
    seed: u64,
) -> AppResult<(NnModel, Lwr)> {
    let params = NnConfig::paper_training()
        .with_hidden(&[200, 200])
        .with_seed(seed);
    let mut nn = NnModel::new(problem.dim, 1, params)?;
    let mut lwr = Lwr::new(problem.dim, 1, LwrConfig::default())?;
    for (x, y) in data {
        let y = DVector::from_element(1, *y);
        nn.add_sample(x, &y)?;
        lwr.add_sample(x, &y)?;
    }
    nn.fit()?;
    lwr.fit()?;
    Ok((nn, lwr))
}

/// A model's slice `x₀ ↦ mean ± std-dev` (other inputs 0) over the samples near it.
fn slice_panel(
    problem: &Problem,
    data: &[(DVector<f64>, f64)],
    curve: &[(f64, f64, f64)],
    range: (f64, f64),
    title: String,
    color: nnddp::plot::plotters::style::RGBColor,
) -> Panel {
    let near_slice: Vec<(f64, f64)> = data
        .iter()
        .filter(|(x, _)| x.iter().skip(1).all(|v| v.abs() < 0.3))
        .map(|(x, y)| (x[0], *y))
        .collect();
    let y_range = padded_range(
        curve
            .iter()
            .flat_map(|&(_, m, s)| [m - 2.0 * s, m + 2.0 * s])
            .chain(near_slice.iter().map(|p| p.1)),
    );
    Panel {
        title,
        x_label: if problem.dim > 1 {
            "x₀ (x₁ = 0)".into()
        } else {
            "x".into()
        },
        y_label: "y".into(),
        x_range: range,
        y_range,
        series: vec![
            Series::Band {
                lower: curve.iter().map(|&(x, m, s)| (x, m - s)).collect(),
                upper: curve.iter().map(|&(x, m, s)| (x, m + s)).collect(),
                color,
                label: "mean ± std-dev".into(),
            },
            Series::Points {
                points: near_slice,
                color: GREY_,
                label: "samples".into(),
            },
            Series::Line {
                points: curve.iter().map(|&(x, m, _)| (x, m)).collect(),
                color,
                label: "mean".into(),
            },
        ],
    }
}
