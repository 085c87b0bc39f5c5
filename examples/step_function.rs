//! Fig. 3 of the paper: a ReLU network learns a step function from 100 noisy samples; the
//! prediction for a point input `N(x, 0)` and for `N(x, 0.5²)` (a smooth ramp), with the
//! gradients of both. The correlated propagation mode is drawn beside the paper's diagonal one.
//!
//! `cargo run --release --example step_function -- --out out/step_function`

use clap::Parser;
use nnddp::fsio::write_csv;
use nnddp::plot::{
    BLUE_, GREEN_, GREY_, ORANGE_, Panel, RED_, Series, draw_panels, padded_range,
    prepare_output as prepare,
};

use nalgebra::DVector;
use nnddp::nn::{MeanGradient, NnModel, NnParams, Propagation};
use nnddp::{Gaussian, LearningModel};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

/// The result type of `main`.
type AppResult<T = ()> = Result<T, Box<dyn std::error::Error>>;

#[derive(Parser)]
#[command(about = "Fig. 3: learning a step function")]
struct Args {
    /// Output folder for the PNG, CSV and JSON files.
    #[arg(long, default_value = "out/step_function")]
    out: std::path::PathBuf,
    /// Input standard deviation of the stochastic prediction.
    #[arg(long, default_value_t = 0.5)]
    input_std: f64,
    /// Random seed (data and network).
    #[arg(long, default_value_t = 3)]
    seed: u64,
}

fn main() -> AppResult {
    let args = Args::parse();
    let out = prepare(&args.out)?;
    let mut model = NnModel::new(
        1,
        1,
        NnParams::paper_training()
            .with_hidden(&[200, 200])
            .with_seed(args.seed),
    )?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(args.seed + 30);
    let mut samples = Vec::new();
    for _ in 0..100 {
        let x: f64 = rng.random_range(-3.0..3.0);
        let y = if x > 0.0 { 1.0 } else { 0.0 } + rng.random_range(-0.1..0.1);
        model.add_sample(&DVector::from_element(1, x), &DVector::from_element(1, y))?;
        samples.push((x, y));
    }
    let fit = model.fit()?;

    let mut rows = Vec::new();
    for i in 0..=240 {
        let x = -3.0 + 0.025 * i as f64;
        let point = Gaussian::point(DVector::from_element(1, x))?;
        let noisy = Gaussian::isotropic(DVector::from_element(1, x), args.input_std.powi(2))?;
        let p0 = model.predict_with(&point, Propagation::Diagonal, Some(MeanGradient::Exact))?;
        let pd = model.predict_with(&noisy, Propagation::Diagonal, Some(MeanGradient::Exact))?;
        let pc = model.predict_with(&noisy, Propagation::Correlated, Some(MeanGradient::Paper))?;
        let j = |p: &nnddp::Prediction| p.jacobian.as_ref().map_or(f64::NAN, |j| j[(0, 0)]);
        rows.push(vec![
            x,
            p0.mean[0],
            p0.cov[(0, 0)].sqrt(),
            j(&p0),
            pd.mean[0],
            pd.cov[(0, 0)].sqrt(),
            j(&pd),
            pc.mean[0],
            pc.cov[(0, 0)].sqrt(),
            j(&pc),
        ]);
    }
    // Ground truth for the stochastic prediction: Monte Carlo of F(x + σ z).
    let normal = rand_distr::Normal::new(0.0, args.input_std)?;
    let mut mc = Vec::new();
    for i in 0..=60 {
        let x = -3.0 + 0.1 * i as f64;
        let n = 4000;
        let xs = nalgebra::DMatrix::from_fn(1, n, |_, _| {
            x + rand_distr::Distribution::sample(&normal, &mut rng)
        });
        let total: f64 = (0..n)
            .map(|k| {
                model
                    .predict_mean(&DVector::from_element(1, xs[(0, k)]))
                    .map_or(f64::NAN, |m| m[0])
            })
            .sum();
        mc.push((x, total / n as f64));
    }
    write_csv(
        &out.join("monte_carlo.csv"),
        &["x", "mc_mean"],
        &mc.iter().map(|&(x, y)| vec![x, y]).collect::<Vec<_>>(),
    )?;
    let header = [
        "x",
        "mean_point",
        "std_point",
        "grad_point",
        "mean_diag",
        "std_diag",
        "grad_diag",
        "mean_corr",
        "std_corr",
        "grad_corr",
    ];
    write_csv(&out.join("step_function.csv"), &header, &rows)?;
    write_csv(
        &out.join("samples.csv"),
        &["x", "y"],
        &samples.iter().map(|&(x, y)| vec![x, y]).collect::<Vec<_>>(),
    )?;

    let col = |k: usize| rows.iter().map(|r| (r[0], r[k])).collect::<Vec<_>>();
    let band = |m: usize, s: usize, color, label: &str| Series::Band {
        lower: rows.iter().map(|r| (r[0], r[m] - r[s])).collect(),
        upper: rows.iter().map(|r| (r[0], r[m] + r[s])).collect(),
        color,
        label: label.into(),
    };
    let sd = args.input_std;
    let predictions = Panel {
        title: "Step function: predictions ± std-dev".into(),
        x_label: "x".into(),
        y_label: "y".into(),
        x_range: (-3.0, 3.0),
        y_range: (-0.5, 1.5),
        series: vec![
            band(1, 2, BLUE_, "N(x, 0): F ± ΔF"),
            band(4, 5, ORANGE_, &format!("N(x, {sd}²), diagonal ± std")),
            Series::Points {
                points: samples.clone(),
                color: GREY_,
                label: "samples".into(),
            },
            Series::Line {
                points: col(1),
                color: BLUE_,
                label: "E[y], N(x, 0)".into(),
            },
            Series::Line {
                points: col(4),
                color: ORANGE_,
                label: format!("E[y], N(x, {sd}²), diagonal (paper)"),
            },
            Series::Line {
                points: col(7),
                color: GREEN_,
                label: format!("E[y], N(x, {sd}²), correlated"),
            },
            Series::Points {
                points: mc.clone(),
                color: RED_,
                label: format!("E[y], N(x, {sd}²), Monte Carlo"),
            },
        ],
    };
    let grad_range = padded_range(rows.iter().flat_map(|r| [r[6], r[9]]).chain([0.0]));
    let gradients = Panel {
        title: format!(
            "Gradients ∂E[y]/∂x (the point-input gradient is off-scale: it peaks at {:.1})",
            rows.iter().map(|r| r[3]).fold(0.0, f64::max)
        ),
        x_label: "x".into(),
        y_label: "∂E[y]/∂x".into(),
        x_range: (-3.0, 3.0),
        y_range: grad_range,
        series: vec![
            Series::Line {
                points: col(6),
                color: ORANGE_,
                label: format!("N(x, {sd}²), diagonal, exact gradient"),
            },
            Series::Line {
                points: col(9),
                color: GREEN_,
                label: format!("N(x, {sd}²), correlated, W A_n"),
            },
        ],
    };
    draw_panels(
        &out.join("step_function.png"),
        900,
        480,
        &[predictions, gradients],
    )?;

    let rmse = (samples
        .iter()
        .map(|&(x, y)| {
            (model
                .predict_mean(&DVector::from_element(1, x))
                .map_or(f64::NAN, |m| m[0])
                - y)
                .powi(2)
        })
        .sum::<f64>()
        / samples.len() as f64)
        .sqrt();
    let peak = |k: usize| {
        rows.iter().fold((0.0, f64::NEG_INFINITY), |best, r| {
            if r[k] > best.1 { (r[0], r[k]) } else { best }
        })
    };
    let mc_error = |k: usize| {
        mc.iter()
            .map(|&(x, m)| {
                let r = rows
                    .iter()
                    .min_by(|a, b| (a[0] - x).abs().total_cmp(&(b[0] - x).abs()))
                    .map_or(f64::NAN, |r| r[k]);
                (r - m).abs()
            })
            .fold(0.0, f64::max)
    };
    let summary = serde_json::json!({
        "example": "step_function",
        "max_abs_error_vs_monte_carlo_diagonal": mc_error(4),
        "max_abs_error_vs_monte_carlo_correlated": mc_error(7),
        "train_rmse": rmse,
        "fit_updates": fit.updates,
        "gradient_peak_x_diagonal": peak(6).0,
        "gradient_peak_x_correlated": peak(9).0,
        "gradient_peak_diagonal": peak(6).1,
        "gradient_peak_correlated": peak(9).1,
        "out": out.display().to_string(),
    });
    nnddp::fsio::write_atomic(out.join("summary.json"), summary.to_string().as_bytes())?;
    println!("{summary}");
    Ok(())
}
