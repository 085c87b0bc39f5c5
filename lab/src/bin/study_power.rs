//! The power of the pouring studies' pre-stated tests at a number of trials, simulated
//! from the paired differences of two archived arms (`nnddp_lab::power`), for each
//! pre-stated endpoint (`nnddp_lab::endpoints`). RESULTS.md sets its trial counts from it:
//!
//! `cargo run --release -p nnddp-lab --bin study_power -- --a lab/results/archive/s1000/dnn.csv --b lab/results/archive/s1000/lwr.csv`

use std::path::PathBuf;

use clap::Parser;
use nnddp::fsio::write_csv;
use nnddp::plot::{BLUE_, GREEN_, ORANGE_, Panel, RED_, Series, draw_grid, prepare_output};
use nnddp_lab::AppResult;
use nnddp_lab::archive::ArmArchive;
use nnddp_lab::endpoints::{AT_OPTIMUM, Endpoint, LAST20_RETURN, LATE_SPILL, LEARNING_SPEED};
use nnddp_lab::power::{PowerOf, PowerSetup, power};

#[derive(Parser)]
#[command(about = "Power of the pre-stated paired tests at a number of trials, from two archives")]
struct Args {
    /// Output folder.
    #[arg(long, default_value = "out/study_power")]
    out: PathBuf,
    /// The first arm's archive (`a` in `a − b`).
    #[arg(long)]
    a: PathBuf,
    /// The second arm's archive.
    #[arg(long)]
    b: PathBuf,
    /// Trials per arm at which the power is simulated.
    #[arg(long, value_delimiter = ',', default_value = "20,30,40,50,60")]
    trials: Vec<usize>,
    /// Tests in the family (Holm's first step for difference and non-inferiority tests).
    #[arg(long, default_value_t = 9)]
    family: usize,
    /// Simulated studies per figure.
    #[arg(long, default_value_t = 2000)]
    draws: usize,
    /// The seed of the draws.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// The pre-stated tests: per endpoint, what is tested and with which margin.
const TESTS: [(Endpoint, PowerOf); 8] = [
    (LEARNING_SPEED, PowerOf::Equivalence { margin: 0.5 }),
    (LEARNING_SPEED, PowerOf::Difference { shift: 0.5 }),
    (LEARNING_SPEED, PowerOf::ObservedDifference),
    (LATE_SPILL, PowerOf::Equivalence { margin: 0.5 }),
    (LATE_SPILL, PowerOf::Difference { shift: 0.5 }),
    (LATE_SPILL, PowerOf::ObservedDifference),
    (AT_OPTIMUM, PowerOf::NonInferiority { margin: 0.15 }),
    (LAST20_RETURN, PowerOf::Equivalence { margin: 0.05 }),
];

fn test_name(test: PowerOf) -> String {
    match test {
        PowerOf::Equivalence { margin } => format!("equivalence within ±{margin}"),
        PowerOf::Difference { shift } => format!("difference of {shift} found"),
        PowerOf::ObservedDifference => "the observed difference found".into(),
        PowerOf::NonInferiority { margin } => format!("non-inferiority within {margin}"),
    }
}

fn run(args: &Args) -> AppResult<serde_json::Value> {
    let out = prepare_output(&args.out)?;
    let (a, b) = (ArmArchive::read(&args.a)?, ArmArchive::read(&args.b)?);
    let mut rows = Vec::new();
    let mut figures = Vec::new();
    let mut lines = Vec::new();
    for (i, (endpoint, test)) in TESTS.iter().enumerate() {
        let (x, y) = endpoint.paired(&a, &b)?;
        let d: Vec<f64> = x.iter().zip(&y).map(|(p, q)| p - q).collect();
        let family = match test {
            PowerOf::Equivalence { .. } => 1,
            _ => args.family,
        };
        let setup = PowerSetup {
            draws: args.draws,
            seed: args.seed + i as u64,
            family,
            ..PowerSetup::default()
        };
        let mut points = Vec::new();
        for &n in &args.trials {
            let p = power(&d, n, *test, &setup)?;
            rows.push(vec![i as f64, n as f64, p]);
            points.push((n as f64, p));
        }
        let name = format!("{}: {}", endpoint.name, test_name(*test));
        figures.push(serde_json::json!({"test": name, "pairs": d.len(), "power": points}));
        lines.push((name, points));
    }
    write_csv(&out.join("power.csv"), &["test", "trials", "power"], &rows)?;
    // The observed-difference figures are in the CSV and the JSON line; the picture shows
    // the tests at the margins.
    let colors = [BLUE_, BLUE_, BLUE_, ORANGE_, ORANGE_, ORANGE_, GREEN_, RED_];
    let series = lines
        .into_iter()
        .zip(colors)
        .zip(TESTS)
        .filter(|(_, (_, test))| *test != PowerOf::ObservedDifference)
        .map(|(((label, points), color), (_, test))| match test {
            PowerOf::Difference { .. } => Series::Dashed {
                points,
                color,
                label,
            },
            _ => Series::Line {
                points,
                color,
                label,
            },
        })
        .collect();
    let n_max = args.trials.iter().copied().max().unwrap_or(60) as f64;
    let panel = Panel {
        title: format!("{} − {}: simulated power", a.meta.label, b.meta.label),
        x_label: "trials per arm".into(),
        y_label: "power".into(),
        x_range: (0.0, n_max + 5.0),
        y_range: (0.0, 1.5),
        series,
    };
    draw_grid(&out.join("power.png"), 900, 480, 1, &[panel])?;
    Ok(serde_json::json!({
        "example": "study_power",
        "a": a.meta.label, "b": b.meta.label,
        "family": args.family, "draws": args.draws,
        "tests": figures,
        "out": out.display().to_string(),
    }))
}

fn main() -> std::process::ExitCode {
    nnddp_lab::exit_with("study_power", run(&Args::parse()))
}
