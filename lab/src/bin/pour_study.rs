//! Studies of on-line learning on the pouring task (the paper's Section IV, Figs. 7-8).
//!
//! `cargo run --release -p nnddp-lab --bin pour_study -- --trials 10 --episodes 100` runs
//! ten trials (seeds 0-9) in parallel and merges them into learning curves. One trial per
//! job (`--trial K`, e.g. a Slurm array, see `lab/slurm/`) is followed by `--merge`;
//! `--compare A,B` draws merged studies or archives side by side with the pre-stated paired
//! tests; `--report lab/RESULTS.md` recomputes that document's tables from its archives.

use std::path::{Path, PathBuf};

use clap::Parser;
use nnddp::plot::prepare_output;
use nnddp_lab::AppResult;
use nnddp_lab::pour::{ArchiveTarget, StudyArgs, compare, merge, run_trials};
use nnddp_lab::report::{POURING, render_blocks};

#[derive(Parser)]
#[command(
    about = "Studies of on-line learning on the pouring task: trials, merge, compare, report"
)]
struct Args {
    /// Output folder.
    #[arg(long, default_value = "out/pour_study")]
    out: PathBuf,
    /// Trials (run in parallel on the available cores).
    #[arg(long, default_value_t = 1)]
    trials: usize,
    /// Run only trial K of the study (for job arrays); combine with --merge afterwards.
    #[arg(long)]
    trial: Option<usize>,
    /// Only merge the trials found in --out into the study's curves.
    #[arg(long)]
    merge: bool,
    /// Draw merged studies (comma-separated folders or archives) together and test their
    /// difference.
    #[arg(long, value_delimiter = ',')]
    compare: Vec<PathBuf>,
    /// Labels for --compare (comma-separated); with --archive, the arm's label.
    #[arg(long, value_delimiter = ',')]
    labels: Vec<String>,
    /// Also write the merged study's compact archive (`nnddp_lab::archive`) to this file,
    /// and the trials' setups beside it (`NAME.setups.json`); the study folder always gets
    /// `archive.csv`. Both name the builds that ran the trials, as the trials recorded them.
    #[arg(long)]
    archive: Option<PathBuf>,
    /// Recompute the archive tables of a Markdown file in place (`nnddp_lab::report`) and
    /// exit.
    #[arg(long)]
    report: Option<PathBuf>,
    /// The folder the --report tables' arms are read from (default: `results/archive`
    /// beside the document).
    #[arg(long)]
    archive_root: Option<PathBuf>,
    /// Parallel workers (default: the available cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Fail (after writing the summary) when a trial does not end at the optimum (last-20
    /// return ≤ −0.05): the check of a study before its results are released.
    #[arg(long)]
    require_optimum: bool,
    #[command(flatten)]
    study: StudyArgs,
}

/// Rewrites the archive tables of `doc` in place; the JSON line says whether they changed.
fn report(doc: &Path, root: Option<&Path>) -> AppResult<serde_json::Value> {
    let default_root = doc
        .parent()
        .unwrap_or(Path::new("."))
        .join("results/archive");
    let text = nnddp::fsio::read_bounded(doc, 16 << 20)?;
    let rendered = render_blocks(&text, root.unwrap_or(&default_root), &POURING)?;
    let changed = rendered != text;
    if changed {
        nnddp::fsio::write_atomic(doc, rendered.as_bytes())?;
    }
    Ok(serde_json::json!({"example": "pour_study", "report": doc, "changed": changed}))
}

fn run(args: &Args) -> AppResult<serde_json::Value> {
    if let Some(doc) = &args.report {
        return report(doc, args.archive_root.as_deref());
    }
    let out = prepare_output(&args.out)?;
    if !args.compare.is_empty() {
        return compare(&out, &args.compare, &args.labels);
    }
    if !args.merge {
        let trials: Vec<usize> = match args.trial {
            Some(k) => vec![k],
            None => (0..args.trials).collect(),
        };
        let jobs = args
            .jobs
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
        run_trials(&out, &args.study, &trials, jobs)?;
        if args.trial.is_some() {
            let out = out.display().to_string();
            return Ok(
                serde_json::json!({"example": "pour_study", "trial": args.trial, "out": out}),
            );
        }
    }
    let target = args.archive.as_ref().map(|path| ArchiveTarget {
        path: path.clone(),
        label: args.labels.first().cloned(),
    });
    let study = merge(&out, &args.study, target.as_ref(), "pour_study")?;
    let stuck = &study.summary["stuck_trials"];
    if args.require_optimum && stuck.as_array().is_some_and(|s| !s.is_empty()) {
        println!("{}", study.summary);
        anyhow::bail!("trials {stuck} do not end at the optimum");
    }
    Ok(study.summary)
}

fn main() -> std::process::ExitCode {
    nnddp_lab::exit_with("pour_study", run(&Args::parse()))
}
