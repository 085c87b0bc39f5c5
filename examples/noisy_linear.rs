//! Fig. 4 of the paper: learning `y = 0.5 x` with noise `U[-1, 1]` for `|x| < 2` and
//! `U[-0.25, 0.25]` elsewhere (200 samples). Draws `F(x) ± ΔF(x)`, the error network `ΔF`
//! against the optimum of its asymmetric loss (Eq. 23), `a / (1 + √β)`, and the envelope
//! coverage: the fraction of training errors below `ΔF` for several `β`, against
//! `1 / (1 + √β)`.
//!
//! `cargo run --release --example noisy_linear -- --out out/noisy_linear`

use clap::Parser;
use nnddp::fsio::write_csv;
use nnddp::plot::{
    BLUE_, GREY_, ORANGE_, Panel, RED_, Series, draw_panels, prepare_output as prepare,
};

use nalgebra::DVector;
use nnddp::LearningModel;
use nnddp::nn::{NnConfig, NnModel, Optimizer};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

#[derive(Parser)]
#[command(about = "Fig. 4: an error network on heteroscedastic noise")]
struct Args {
    /// Output folder for the PNG, CSV and JSON files.
    #[arg(long, default_value = "out/noisy_linear")]
    out: std::path::PathBuf,
    /// β of the asymmetric loss for the main figure.
    #[arg(long, default_value_t = 0.1)]
    beta: f64,
    /// Parameter updates of the error network (Adam, trained to convergence; F keeps the paper's AdaDelta with early stop).
    #[arg(long, default_value_t = 10_000)]
    updates: usize,
    /// Random seed (data and networks).
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

fn v1(x: f64) -> DVector<f64> {
    DVector::from_element(1, x)
}

fn noise_bound(x: f64) -> f64 {
    if x.abs() < 2.0 { 1.0 } else { 0.25 }
}

fn data(seed: u64) -> Vec<(f64, f64)> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed + 1000);
    (0..200)
        .map(|_| {
            let x: f64 = rng.random_range(-4.0..4.0);
            let a = noise_bound(x);
            (x, 0.5 * x + rng.random_range(-a..a))
        })
        .collect()
}

fn train(data: &[(f64, f64)], beta: f64, updates: usize, seed: u64) -> anyhow::Result<NnModel> {
    let mut params = NnConfig::paper_training()
        .with_hidden(&[200, 200])
        .with_seed(seed);
    params.error_beta = beta;
    let mut converge = params.train;
    converge.optimizer = Optimizer::ADAM;
    converge.max_updates = updates;
    converge.stop = nnddp::nn::StopRule::None;
    params.error_train = Some(converge);
    let mut model = NnModel::new(1, 1, params)?;
    for &(x, y) in data {
        model.add_sample(&v1(x), &v1(y))?;
    }
    model.fit()?;
    Ok(model)
}

fn coverage(model: &NnModel, data: &[(f64, f64)]) -> anyhow::Result<f64> {
    let mut below = 0;
    for &(x, y) in data {
        let (f, e) = (
            model.predict_mean(&v1(x))?[0],
            model.predict_error(&v1(x))?[0],
        );
        if (y - f).abs() <= e {
            below += 1;
        }
    }
    Ok(below as f64 / data.len() as f64)
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    if !(args.beta > 0.0 && args.beta < 1.0) {
        anyhow::bail!("--beta must be in (0, 1)");
    }
    let out = prepare(&args.out)?;
    let samples = data(args.seed);
    let model = train(&samples, args.beta, args.updates, args.seed)?;
    let k = 1.0 / (1.0 + args.beta.sqrt());
    let mut rows = Vec::new();
    for i in 0..=320 {
        let x = -4.0 + 0.025 * i as f64;
        let f = model.predict_mean(&v1(x))?[0];
        let e = model.predict_error(&v1(x))?[0];
        rows.push(vec![x, f, e, k * noise_bound(x)]);
    }
    let header = ["x", "F", "dF", "dF_optimum"];
    write_csv(&out.join("noisy_linear.csv"), &header, &rows)?;
    let pairs: Vec<Vec<f64>> = samples.iter().map(|&(x, y)| vec![x, y]).collect();
    write_csv(&out.join("samples.csv"), &["x", "y"], &pairs)?;
    let cover_rows = coverage_by_beta(&args, &model, &samples)?;
    let header = ["beta", "fraction_below_dF", "optimum"];
    write_csv(&out.join("coverage.csv"), &header, &cover_rows)?;
    let panels = [
        fit_panel(&rows, &samples),
        error_panel(&rows, &samples, args.beta),
        coverage_panel(&cover_rows),
    ];
    draw_panels(&out.join("noisy_linear.png"), 900, 420, &panels)?;
    let region = |lo: f64, hi: f64| {
        let sel: Vec<&Vec<f64>> = rows
            .iter()
            .filter(|r| (lo..hi).contains(&r[0].abs()))
            .collect();
        sel.iter().map(|r| r[2]).sum::<f64>() / sel.len() as f64
    };
    let summary = serde_json::json!({
        "example": "noisy_linear",
        "beta": args.beta,
        "mean_dF_inside": region(0.0, 1.7),
        "mean_dF_outside": region(2.3, 3.9),
        "optimum_inside": k,
        "optimum_outside": 0.25 * k,
        "coverage": cover_rows.iter().map(|r| serde_json::json!({"beta": r[0], "measured": r[1], "optimum": r[2]})).collect::<Vec<_>>(),
        "out": out.display().to_string(),
    });
    nnddp::fsio::write_atomic(out.join("summary.json"), summary.to_string().as_bytes())?;
    println!("{summary}");
    Ok(())
}

/// `[β, measured coverage, 1/(1+√β)]` for β over 0.05 … 0.7 (`model` is the one of
/// `--beta`).
fn coverage_by_beta(
    args: &Args,
    model: &NnModel,
    samples: &[(f64, f64)],
) -> anyhow::Result<Vec<Vec<f64>>> {
    let mut cover_rows = Vec::new();
    for b in [0.05, 0.1, 0.2, 0.3, 0.5, 0.7] {
        let m = if b == args.beta {
            model.clone()
        } else {
            train(samples, b, args.updates, args.seed)?
        };
        cover_rows.push(vec![b, coverage(&m, samples)?, 1.0 / (1.0 + b.sqrt())]);
    }
    Ok(cover_rows)
}

/// `F(x) ± ΔF(x)` over the samples.
fn fit_panel(rows: &[Vec<f64>], samples: &[(f64, f64)]) -> Panel {
    Panel {
        title: "y = 0.5 x with x-dependent noise: F(x) ± ΔF(x)".into(),
        x_label: "x".into(),
        y_label: "y".into(),
        x_range: (-4.0, 4.0),
        y_range: (-3.5, 3.5),
        series: vec![
            Series::Band {
                lower: rows.iter().map(|r| (r[0], r[1] - r[2])).collect(),
                upper: rows.iter().map(|r| (r[0], r[1] + r[2])).collect(),
                color: BLUE_,
                label: "F ± ΔF".into(),
            },
            Series::Points {
                points: samples.to_vec(),
                color: GREY_,
                label: "samples".into(),
            },
            Series::Line {
                points: column(rows, 1),
                color: BLUE_,
                label: "F(x)".into(),
            },
        ],
    }
}

/// `ΔF(x)` against its optimum and the samples' |noise|.
fn error_panel(rows: &[Vec<f64>], samples: &[(f64, f64)], beta: f64) -> Panel {
    Panel {
        title: format!("Error network ΔF (β = {beta})"),
        x_label: "x".into(),
        y_label: "ΔF".into(),
        x_range: (-4.0, 4.0),
        y_range: (0.0, 1.3),
        series: vec![
            Series::Line {
                points: column(rows, 2),
                color: BLUE_,
                label: "ΔF(x)".into(),
            },
            Series::Dashed {
                points: column(rows, 3),
                color: RED_,
                label: "optimum a / (1 + √β)".into(),
            },
            Series::Points {
                points: samples
                    .iter()
                    .map(|&(x, y)| (x, (y - 0.5 * x).abs()))
                    .collect(),
                color: GREY_,
                label: "|noise|".into(),
            },
        ],
    }
}

/// The measured envelope coverage against `1/(1+√β)`.
fn coverage_panel(cover_rows: &[Vec<f64>]) -> Panel {
    Panel {
        title: "Envelope coverage: fraction of |y − F(x)| below ΔF(x)".into(),
        x_label: "β".into(),
        y_label: "fraction".into(),
        x_range: (0.0, 0.75),
        y_range: (0.4, 1.12),
        series: vec![
            Series::Line {
                points: (1..=75)
                    .map(|i| 0.01 * i as f64)
                    .map(|b| (b, 1.0 / (1.0 + b.sqrt())))
                    .collect(),
                color: RED_,
                label: "1 / (1 + √β)".into(),
            },
            Series::Points {
                points: cover_rows.iter().map(|r| (r[0], r[1])).collect(),
                color: ORANGE_,
                label: "measured".into(),
            },
        ],
    }
}

/// Column `j` of `rows` against column 0.
fn column(rows: &[Vec<f64>], j: usize) -> Vec<(f64, f64)> {
    rows.iter().map(|r| (r[0], r[j])).collect()
}
