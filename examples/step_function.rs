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
use nnddp::nn::{MeanGradient, NnConfig, NnModel, Propagation};
use nnddp::{Gaussian, LearningModel};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

/// The result type of `main`: an error prints its message and causes, not its debug form.
type AppResult<T = ()> = anyhow::Result<T>;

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

/// Samples `(x, y)`.
type Samples = Vec<(f64, f64)>;

/// The columns of `step_function.csv`.
const HEADER: [&str; 10] = [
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

fn main() -> AppResult {
    let args = Args::parse();
    let out = prepare(&args.out)?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(args.seed + 30);
    let (model, samples, fit) = learn_step(args.seed, &mut rng)?;
    let rows = predictions(&model, args.input_std)?;
    let mc = monte_carlo(&model, args.input_std, &mut rng)?;
    let pairs = |v: &[(f64, f64)]| v.iter().map(|&(x, y)| vec![x, y]).collect::<Vec<_>>();
    write_csv(&out.join("monte_carlo.csv"), &["x", "mc_mean"], &pairs(&mc))?;
    write_csv(&out.join("step_function.csv"), &HEADER, &rows)?;
    write_csv(&out.join("samples.csv"), &["x", "y"], &pairs(&samples))?;
    draw(&out, &rows, &samples, &mc, args.input_std)?;
    let summary = summarize(&model, &rows, &samples, &mc, fit.updates, &out);
    nnddp::fsio::write_atomic(out.join("summary.json"), summary.to_string().as_bytes())?;
    println!("{summary}");
    Ok(())
}

/// The network and its 100 noisy samples of the step `y = [x > 0] + U(−0.1, 0.1)`.
fn learn_step(
    seed: u64,
    rng: &mut Xoshiro256PlusPlus,
) -> AppResult<(NnModel, Samples, nnddp::FitReport)> {
    let params = NnConfig::paper_training()
        .with_hidden(&[200, 200])
        .with_seed(seed);
    let mut model = NnModel::new(1, 1, params)?;
    let mut samples = Vec::new();
    for _ in 0..100 {
        let x: f64 = rng.random_range(-3.0..3.0);
        let y = if x > 0.0 { 1.0 } else { 0.0 } + rng.random_range(-0.1..0.1);
        model.add_sample(&DVector::from_element(1, x), &DVector::from_element(1, y))?;
        samples.push((x, y));
    }
    let fit = model.fit()?;
    Ok((model, samples, fit))
}

/// One row of [`HEADER`] per x: the point prediction, and `N(x, σ²)` diagonal (exact
/// gradient) and correlated (the paper's).
fn predictions(model: &NnModel, input_std: f64) -> AppResult<Vec<Vec<f64>>> {
    let j = |p: &nnddp::Prediction| p.jacobian.as_ref().map_or(f64::NAN, |j| j[(0, 0)]);
    let mut rows = Vec::new();
    for i in 0..=240 {
        let x = -3.0 + 0.025 * i as f64;
        let point = Gaussian::point(DVector::from_element(1, x))?;
        let noisy = Gaussian::isotropic(DVector::from_element(1, x), input_std.powi(2))?;
        let p0 = model.predict_with(&point, Propagation::Diagonal, Some(MeanGradient::Exact))?;
        let pd = model.predict_with(&noisy, Propagation::Diagonal, Some(MeanGradient::Exact))?;
        let pc = model.predict_with(&noisy, Propagation::Correlated, Some(MeanGradient::Paper))?;
        let mut row = vec![x];
        for p in [&p0, &pd, &pc] {
            row.extend([p.mean[0], p.cov[(0, 0)].sqrt(), j(p)]);
        }
        rows.push(row);
    }
    Ok(rows)
}

/// Ground truth for the stochastic prediction: Monte Carlo of `F(x + σ z)`, 4000 draws.
fn monte_carlo(
    model: &NnModel,
    input_std: f64,
    rng: &mut Xoshiro256PlusPlus,
) -> AppResult<Vec<(f64, f64)>> {
    let normal = rand_distr::Normal::new(0.0, input_std)?;
    let mut mc = Vec::new();
    for i in 0..=60 {
        let x = -3.0 + 0.1 * i as f64;
        let n = 4000;
        let mut total = 0.0;
        for _ in 0..n {
            let xi = x + rand_distr::Distribution::sample(&normal, rng);
            total += model.predict_mean(&DVector::from_element(1, xi))?[0];
        }
        mc.push((x, total / n as f64));
    }
    Ok(mc)
}

/// `step_function.png`: predictions ± std-dev, and the gradients.
fn draw(
    out: &std::path::Path,
    rows: &[Vec<f64>],
    samples: &[(f64, f64)],
    mc: &[(f64, f64)],
    sd: f64,
) -> AppResult {
    let col = |k: usize| rows.iter().map(|r| (r[0], r[k])).collect::<Vec<_>>();
    let band = |m: usize, s: usize, color, label: &str| Series::Band {
        lower: rows.iter().map(|r| (r[0], r[m] - r[s])).collect(),
        upper: rows.iter().map(|r| (r[0], r[m] + r[s])).collect(),
        color,
        label: label.into(),
    };
    let line = |k: usize, color, label: String| Series::Line {
        points: col(k),
        color,
        label,
    };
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
                points: samples.to_vec(),
                color: GREY_,
                label: "samples".into(),
            },
            line(1, BLUE_, "E[y], N(x, 0)".into()),
            line(4, ORANGE_, format!("E[y], N(x, {sd}²), diagonal (paper)")),
            line(7, GREEN_, format!("E[y], N(x, {sd}²), correlated")),
            Series::Points {
                points: mc.to_vec(),
                color: RED_,
                label: format!("E[y], N(x, {sd}²), Monte Carlo"),
            },
        ],
    };
    let gradients = Panel {
        title: format!(
            "Gradients ∂E[y]/∂x (the point-input gradient is off-scale: it peaks at {:.1})",
            rows.iter().map(|r| r[3]).fold(0.0, f64::max)
        ),
        x_label: "x".into(),
        y_label: "∂E[y]/∂x".into(),
        x_range: (-3.0, 3.0),
        y_range: padded_range(rows.iter().flat_map(|r| [r[6], r[9]]).chain([0.0])),
        series: vec![
            line(6, ORANGE_, format!("N(x, {sd}²), diagonal, exact gradient")),
            line(9, GREEN_, format!("N(x, {sd}²), correlated, W A_n")),
        ],
    };
    let panels = [predictions, gradients];
    Ok(draw_panels(
        &out.join("step_function.png"),
        900,
        480,
        &panels,
    )?)
}

/// The last JSON line: errors against Monte Carlo, the fit, the gradients' peaks.
fn summarize(
    model: &NnModel,
    rows: &[Vec<f64>],
    samples: &[(f64, f64)],
    mc: &[(f64, f64)],
    fit_updates: usize,
    out: &std::path::Path,
) -> serde_json::Value {
    let mean = |x: f64| {
        model
            .predict_mean(&DVector::from_element(1, x))
            .map_or(f64::NAN, |m| m[0])
    };
    let mse = samples
        .iter()
        .map(|&(x, y)| (mean(x) - y).powi(2))
        .sum::<f64>();
    let rmse = (mse / samples.len() as f64).sqrt();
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
    serde_json::json!({
        "example": "step_function",
        "max_abs_error_vs_monte_carlo_diagonal": mc_error(4),
        "max_abs_error_vs_monte_carlo_correlated": mc_error(7),
        "train_rmse": rmse,
        "fit_updates": fit_updates,
        "gradient_peak_x_diagonal": peak(6).0,
        "gradient_peak_x_correlated": peak(9).0,
        "gradient_peak_diagonal": peak(6).1,
        "gradient_peak_correlated": peak(9).1,
        "out": out.display().to_string(),
    })
}
