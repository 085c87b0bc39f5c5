//! The pouring scene over fixed actions: for each grasp height and lip position, 12 seeds
//! (by default) of poured and spilled particles and the most in flight at once — the sweep
//! table of docs/pouring.md, a picture, the episodes as CSV, and a last JSON line with the
//! clean band per grasp and the spill of wrong-place pours.
//!
//! `cargo run --release --example pour_sweep -- --out out/pour_sweep`

use clap::Parser;
use nnddp::fsio::write_csv;
use nnddp::plot::{BLUE_, GREEN_, ORANGE_, Panel, Series, draw_panels, prepare_output as prepare};

use nnddp::pour::sweep::{PourActions, SweepCell, SweepEpisode, summarise, sweep};
use nnddp::pour::{PourConfig, StateLayout};

/// The result type of `main`: an error prints its message and causes, not its debug form.
type AppResult<T = ()> = anyhow::Result<T>;

#[derive(Parser)]
#[command(about = "Sweep the pouring scene over grasp heights and lip positions")]
struct Args {
    /// Output folder.
    #[arg(long, default_value = "out/pour_sweep")]
    out: std::path::PathBuf,
    /// Seeds per action.
    #[arg(long, default_value_t = 12)]
    seeds: u64,
    /// Grasp height ratios.
    #[arg(long, value_delimiter = ',', default_value = "0.2,0.5,0.8")]
    grasps: Vec<f64>,
    /// Lip x positions relative to the receiver's centre (m).
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        default_value = "-0.11,-0.09,-0.07,-0.05,-0.03,-0.01,0.01,0.03,0.05,0.08"
    )]
    xs: Vec<f64>,
    /// Lip y relative to the receiver's centre (m).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    y: f64,
    /// Threads (one scene each).
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// A configuration file (JSON) instead of the defaults.
    #[arg(long)]
    config: Option<std::path::PathBuf>,
    /// Use the redundant state layout.
    #[arg(long)]
    redundant: bool,
}

fn main() -> AppResult {
    let args = Args::parse();
    let out = prepare(&args.out)?;
    let mut config = match &args.config {
        Some(p) => PourConfig::from_json(&nnddp::fsio::read_bounded(p, 1 << 20)?)?,
        None => PourConfig::default(),
    };
    if args.redundant {
        config.states = StateLayout::Redundant;
    }
    let actions: Vec<PourActions> = args
        .grasps
        .iter()
        .flat_map(|&grasp| {
            args.xs.iter().map(move |&x| PourActions {
                grasp,
                lip: [x, args.y],
            })
        })
        .collect();
    let episodes = sweep(&config, &actions, args.seeds, args.threads)?;
    let cells = summarise(&episodes);
    write_episodes(&out.join("episodes.csv"), &episodes)?;
    let target = config.task.target_particles() as f64;
    nnddp::fsio::write_atomic(out.join("table.md"), table(&cells, target).as_bytes())?;
    draw(&out.join("sweep.png"), &args.grasps, &cells, target)?;
    let summary = key_figures(&args, &cells, target, &out);
    nnddp::fsio::write_atomic(out.join("summary.json"), summary.to_string().as_bytes())?;
    println!("{summary}");
    Ok(())
}

/// `episodes.csv`: one row per episode.
fn write_episodes(path: &std::path::Path, episodes: &[SweepEpisode]) -> AppResult {
    let rows: Vec<Vec<f64>> = episodes
        .iter()
        .map(|e| {
            let s = &e.summary;
            vec![
                e.actions.grasp,
                e.actions.lip[0],
                e.actions.lip[1],
                e.seed as f64,
                s.poured as f64,
                s.spilled as f64,
                s.max_flowing as f64,
                e.total_reward,
                s.sim_time,
                e.wall_seconds,
            ]
        })
        .collect();
    let header = [
        "grasp",
        "x",
        "y",
        "seed",
        "poured",
        "spilled",
        "most_in_flight",
        "return",
        "sim_s",
        "wall_s",
    ];
    Ok(write_csv(path, &header, &rows)?)
}

/// A markdown table: one row per action.
fn table(cells: &[SweepCell], target: f64) -> String {
    let mut t = format!(
        "| grasp | lip x (cm) | poured mean [min, max] (target {target}) | spilled mean [min, max] | most in flight mean / max | return |\n|---:|---:|---|---|---|---:|\n"
    );
    for c in cells {
        t += &format!(
            "| {:.1} | {:+.0} | {:.1} [{}, {}] | {:.1} [{}, {}] | {:.1} / {} | {:.2} |\n",
            c.actions.grasp,
            100.0 * c.actions.lip[0],
            c.poured[0],
            c.poured[1],
            c.poured[2],
            c.spilled[0],
            c.spilled[1],
            c.spilled[2],
            c.most_in_flight[0],
            c.most_in_flight[2],
            c.mean_reward
        );
    }
    t
}

fn draw(path: &std::path::Path, grasps: &[f64], cells: &[SweepCell], target: f64) -> AppResult {
    let colours = [BLUE_, ORANGE_, GREEN_];
    let xs: Vec<f64> = cells.iter().map(|c| 100.0 * c.actions.lip[0]).collect();
    let x_range = nnddp::plot::padded_range(xs.iter().copied());
    let panel = |title: &str, y: &str, pick: &dyn Fn(&SweepCell) -> [f64; 3], line: Option<f64>| {
        let mut series = Vec::new();
        for (k, &g) in grasps.iter().enumerate() {
            let mine: Vec<&SweepCell> = cells.iter().filter(|c| c.actions.grasp == g).collect();
            let at = |i: usize| {
                mine.iter()
                    .map(|c| (100.0 * c.actions.lip[0], pick(c)[i]))
                    .collect::<Vec<_>>()
            };
            let colour = colours[k % colours.len()];
            series.push(Series::Band {
                lower: at(1),
                upper: at(2),
                color: colour,
                label: format!("grasp {g}: min-max"),
            });
            series.push(Series::Line {
                points: at(0),
                color: colour,
                label: format!("grasp {g}: mean"),
            });
        }
        if let Some(v) = line {
            series.push(Series::Dashed {
                points: vec![(x_range.0, v), (x_range.1, v)],
                color: nnddp::plot::plotters::style::BLACK,
                label: format!("{v}"),
            });
        }
        let top = cells
            .iter()
            .map(|c| pick(c)[2])
            .fold(line.unwrap_or(0.0), f64::max);
        Panel {
            title: title.into(),
            x_label: "lip x relative to the receiver's centre (cm)".into(),
            y_label: y.into(),
            x_range,
            y_range: (0.0, 1.1 * top.max(1.0)),
            series,
        }
    };
    let panels = [
        panel(
            "Poured",
            "particles in the receiver",
            &|c| c.poured,
            Some(target),
        ),
        panel("Spilled", "particles", &|c| c.spilled, None),
        panel(
            "Most in flight at once",
            "particles",
            &|c| c.most_in_flight,
            None,
        ),
    ];
    Ok(draw_panels(path, 900, 320, &panels)?)
}

fn key_figures(
    args: &Args,
    cells: &[SweepCell],
    target: f64,
    out: &std::path::Path,
) -> serde_json::Value {
    let clean = |c: &SweepCell| {
        (c.poured[1] - target).abs() <= 0.1 * target
            && (c.poured[2] - target).abs() <= 0.1 * target
            && c.spilled[2] <= 1.0
    };
    let bands: Vec<serde_json::Value> = args
        .grasps
        .iter()
        .map(|&g| {
            let xs: Vec<f64> = cells
                .iter()
                .filter(|c| c.actions.grasp == g && clean(c))
                .map(|c| c.actions.lip[0])
                .collect();
            serde_json::json!({"grasp": g, "clean_xs": xs})
        })
        .collect();
    let wrong: Vec<&SweepCell> = cells.iter().filter(|c| c.poured[2] == 0.0).collect();
    let worst = wrong.iter().map(|c| c.spilled[2]).fold(0.0, f64::max);
    let worst_mean = wrong.iter().map(|c| c.spilled[0]).fold(0.0, f64::max);
    let wall = cells.iter().map(|c| c.wall_seconds).sum::<f64>() / cells.len().max(1) as f64;
    serde_json::json!({
        "example": "pour_sweep",
        "seeds": args.seeds,
        "target_particles": target,
        "clean_bands": bands,
        "nothing_poured_cells": wrong.len(),
        "nothing_poured_worst_spill": worst,
        "nothing_poured_worst_mean_spill": worst_mean,
        "mean_wall_seconds_per_episode": wall,
        "out": out.display().to_string(),
    })
}
