//! Fig. 2 of the paper: `relu(p)`, `Erelu(μ, σ²) ± √Vrelu(μ, σ²)` for `p ~ N(μ, σ²)`, and
//! Monte-Carlo estimates of the same moments.
//!
//! `cargo run --release --example relu_moments -- --out out/relu_moments`

use clap::Parser;
use nnddp::fsio::write_csv;
use nnddp::plot::{BLUE_, GREY_, ORANGE_, Panel, Series, draw_panels, prepare_output as prepare};

use nnddp::rectified::rectified_moments;
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::{Distribution, Normal};

/// The result type of `main`: an error prints its message and causes, not its debug form.
type AppResult<T = ()> = anyhow::Result<T>;

#[derive(Parser)]
#[command(about = "Fig. 2: moments of a rectified Gaussian")]
struct Args {
    /// Output folder for the PNG, CSV and JSON files.
    #[arg(long, default_value = "out/relu_moments")]
    out: std::path::PathBuf,
    /// Standard deviation σ of p.
    #[arg(long, default_value_t = 0.5)]
    sigma: f64,
    /// Monte-Carlo samples per μ.
    #[arg(long, default_value_t = 20_000)]
    samples: usize,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

fn main() -> AppResult {
    let args = Args::parse();
    if !(args.sigma > 0.0 && args.sigma.is_finite()) || args.samples < 2 {
        anyhow::bail!("--sigma must be positive and --samples at least 2");
    }
    let out = prepare(&args.out)?;
    let s = args.sigma * args.sigma;
    let analytic: Vec<(f64, f64, f64)> = (0..=300)
        .map(|i| {
            let mu = -3.0 + 0.02 * i as f64;
            let m = rectified_moments(mu, s);
            (mu, m.mean, m.var.sqrt())
        })
        .collect();
    let (mc_rows, worst_se) = monte_carlo(&args)?;
    let rows: Vec<Vec<f64>> = analytic
        .iter()
        .map(|&(mu, e, sd)| vec![mu, mu.max(0.0), e, sd])
        .collect();
    let header = ["mu", "relu", "erelu", "sqrt_vrelu"];
    write_csv(&out.join("relu_moments.csv"), &header, &rows)?;
    let header = ["mu", "mc_mean", "mc_std", "erelu", "sqrt_vrelu"];
    write_csv(&out.join("monte_carlo.csv"), &header, &mc_rows)?;
    let panel = moments_panel(args.sigma, &analytic, &mc_rows);
    draw_panels(&out.join("relu_moments.png"), 900, 560, &[panel])?;
    let summary = serde_json::json!({
        "example": "relu_moments",
        "sigma": args.sigma,
        "samples_per_mu": args.samples,
        "worst_mean_error_in_standard_errors": worst_se,
        "out": out.display().to_string(),
    });
    nnddp::fsio::write_atomic(out.join("summary.json"), summary.to_string().as_bytes())?;
    println!("{summary}");
    Ok(())
}

/// Monte Carlo moments of `relu(p)` at 25 means, `[μ, mean, std, Erelu, √Vrelu]` each,
/// and the worst mean error in standard errors.
fn monte_carlo(args: &Args) -> AppResult<(Vec<Vec<f64>>, f64)> {
    let s = args.sigma * args.sigma;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(args.seed);
    let mut mc_rows = Vec::new();
    let mut worst_se: f64 = 0.0;
    for i in 0..=24 {
        let mu = -3.0 + 0.25 * i as f64;
        let normal = Normal::new(mu, args.sigma)?;
        let ys: Vec<f64> = (0..args.samples)
            .map(|_| normal.sample(&mut rng).max(0.0))
            .collect();
        let n = ys.len() as f64;
        let mean = ys.iter().sum::<f64>() / n;
        let var = ys.iter().map(|y| (y - mean).powi(2)).sum::<f64>() / (n - 1.0);
        let m = rectified_moments(mu, s);
        if var > 0.0 {
            worst_se = worst_se.max((mean - m.mean).abs() / (var / n).sqrt());
        }
        mc_rows.push(vec![mu, mean, var.sqrt(), m.mean, m.var.sqrt()]);
    }
    Ok((mc_rows, worst_se))
}

/// `Erelu ± √Vrelu` against `relu(μ)` and the Monte Carlo moments.
fn moments_panel(sigma: f64, analytic: &[(f64, f64, f64)], mc_rows: &[Vec<f64>]) -> Panel {
    Panel {
        title: format!("ReLU of p ~ N(μ, {sigma}²): expectation ± std-dev"),
        x_label: "μ".into(),
        y_label: "relu(p)".into(),
        x_range: (-3.0, 3.0),
        y_range: (-0.5, 3.5),
        series: vec![
            Series::Band {
                lower: analytic.iter().map(|&(mu, e, sd)| (mu, e - sd)).collect(),
                upper: analytic.iter().map(|&(mu, e, sd)| (mu, e + sd)).collect(),
                color: BLUE_,
                label: "Erelu ± √Vrelu".into(),
            },
            Series::Dashed {
                points: analytic
                    .iter()
                    .map(|&(mu, _, _)| (mu, mu.max(0.0)))
                    .collect(),
                color: GREY_,
                label: "relu(μ)".into(),
            },
            Series::Line {
                points: analytic.iter().map(|&(mu, e, _)| (mu, e)).collect(),
                color: BLUE_,
                label: "Erelu(μ, σ²)".into(),
            },
            Series::Points {
                points: mc_rows.iter().map(|r| (r[0], r[1])).collect(),
                color: ORANGE_,
                label: "Monte Carlo mean".into(),
            },
            Series::Points {
                points: mc_rows
                    .iter()
                    .flat_map(|r| [(r[0], r[1] + r[2]), (r[0], r[1] - r[2])])
                    .collect(),
                color: ORANGE_,
                label: "Monte Carlo mean ± std".into(),
            },
        ],
    }
}
