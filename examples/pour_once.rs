//! One pouring episode with given actions: side and top views as PNG frames, an animated
//! GIF and a contact sheet, the per-particle trajectories as JSON, and a last JSON line with
//! the five observations, the rewards and the counts.
//!
//! `cargo run --release --example pour_once -- --grasp 0.5 --x -0.03 --y 0 --out out/pour_once`

use clap::Parser;
use nnddp::plot::prepare_output as prepare;

use nalgebra::DVector;
use nnddp::plot::plotters::prelude::*;
use nnddp::pour::{Frame, Place, PourConfig, PourTask, StateLayout};
use nnddp::task::DecomposedTask;

#[derive(Parser)]
#[command(about = "Run and draw one pouring episode")]
struct Args {
    /// Output folder.
    #[arg(long, default_value = "out/pour_once")]
    out: std::path::PathBuf,
    /// a0: grasp height ratio.
    #[arg(long, default_value_t = 0.5)]
    grasp: f64,
    /// a1[0]: lip x relative to the receiver centre (m).
    #[arg(long, default_value_t = -0.03, allow_hyphen_values = true)]
    x: f64,
    /// a1[1]: lip y relative to the receiver centre (m).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    y: f64,
    /// Episode seed (receiver position, particle jitter).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Number of particles.
    #[arg(long, default_value_t = 100)]
    particles: usize,
    /// Shake instead of tipping.
    #[arg(long)]
    shake: bool,
    /// Use the redundant state layout.
    #[arg(long)]
    redundant: bool,
    /// Physics steps between recorded frames.
    #[arg(long, default_value_t = 16)]
    every: usize,
    /// A configuration file (JSON) to start from.
    #[arg(long)]
    config: Option<std::path::PathBuf>,
}

const SIZE: (u32, u32) = (900, 420);

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let out = prepare(&args.out)?;
    let mut task = PourTask::new(configure(&args)?)?;
    task.record(Some(args.every));
    let start = std::time::Instant::now();
    let mut states = vec![task.reset(args.seed)?];
    let actions = [
        DVector::from_vec(vec![args.grasp]),
        DVector::from_vec(vec![args.x, args.y]),
        DVector::zeros(0),
        DVector::zeros(0),
    ];
    for a in &actions {
        states.push(task.execute(a)?);
    }
    let wall = start.elapsed().as_secs_f64();
    let frames = task.frames().to_vec();
    draw_animation(&out, &frames)?;
    draw_contact_sheet(&out, &frames)?;
    let trajectories: Vec<serde_json::Value> = frames
        .iter()
        .map(|f| serde_json::json!({"time": f.time, "particles": f.particles, "places": f.places}))
        .collect();
    nnddp::fsio::write_atomic(
        out.join("trajectories.json"),
        serde_json::to_string(&trajectories)?.as_bytes(),
    )?;
    let rewards: Vec<Option<f64>> = (0..states.len())
        .map(|k| task.reward(k).map(|r| r.value(&states[k])).transpose())
        .collect::<Result<_, _>>()?;
    let summary = task.summary().cloned().unwrap_or_default();
    let obs: Vec<Vec<f64>> = states.iter().map(|s| s.as_slice().to_vec()).collect();
    let result = serde_json::json!({
        "example": "pour_once",
        "actions": {"grasp": args.grasp, "x": args.x, "y": args.y},
        "observations": obs,
        "rewards": rewards,
        "return": rewards.iter().flatten().sum::<f64>(),
        "summary": summary,
        "target_particles": task.config().task.target_particles(),
        "max_in_flight": summary.max_flowing,
        "wall_seconds": wall,
        "frames": frames.len(),
        "out": out.display().to_string(),
    });
    nnddp::fsio::write_atomic(out.join("summary.json"), result.to_string().as_bytes())?;
    println!("{result}");
    Ok(())
}

/// The scene's configuration: the file's or the default, with the flags applied.
fn configure(args: &Args) -> anyhow::Result<PourConfig> {
    let mut config = match &args.config {
        Some(p) => PourConfig::from_json(&std::fs::read_to_string(p)?)?,
        None => PourConfig::default(),
    };
    config.material.particles = args.particles;
    if args.shake {
        // Held at 1.35 rad, an 8 mm shake pours the target (55-57 particles, seeds 0-2).
        config.flow = nnddp::pour::FlowControl::Shaking {
            angle: 1.35,
            amplitude: 0.008,
            frequency: 4.0,
            tilt_speed: 0.8,
        };
    }
    if args.redundant {
        config.states = StateLayout::Redundant;
    }
    Ok(config)
}

/// `pour.gif`, and every sixth frame as `frames/frame_NNNN.png`.
fn draw_animation(out: &std::path::Path, frames: &[Frame]) -> anyhow::Result<()> {
    let frames_dir = out.join("frames");
    std::fs::create_dir_all(&frames_dir)?;
    let gif = BitMapBackend::gif(out.join("pour.gif"), SIZE, 60)?.into_drawing_area();
    for (i, f) in frames.iter().enumerate() {
        draw_frame(&gif, f)?;
        gif.present()?;
        if i % 6 == 0 {
            let path = frames_dir.join(format!("frame_{i:04}.png"));
            let png = BitMapBackend::new(&path, SIZE).into_drawing_area();
            draw_frame(&png, f)?;
            png.present()?;
        }
    }
    Ok(())
}

/// `contact_sheet.png`: six frames evenly spread over the episode.
fn draw_contact_sheet(out: &std::path::Path, frames: &[Frame]) -> anyhow::Result<()> {
    let sheet_path = out.join("contact_sheet.png");
    let sheet = BitMapBackend::new(&sheet_path, (SIZE.0 * 2, SIZE.1 * 3)).into_drawing_area();
    sheet.fill(&WHITE)?;
    let tiles = sheet.split_evenly((3, 2));
    for (k, tile) in tiles.iter().enumerate() {
        let idx = (k * (frames.len().max(1) - 1)) / 5;
        if let Some(f) = frames.get(idx) {
            draw_frame(tile, f)?;
        }
    }
    sheet.present()?;
    Ok(())
}

fn place_color(p: Place) -> RGBColor {
    match p {
        Place::Source => RGBColor(31, 119, 180),
        Place::Flowing => RGBColor(255, 127, 14),
        Place::Receiver => RGBColor(44, 160, 44),
        Place::Spilled => RGBColor(214, 39, 40),
    }
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, nnddp::plot::plotters::coord::Shift>;

/// Side view (x-z) and top view (x-y) of one frame.
fn draw_frame(area: &Area<'_>, f: &Frame) -> anyhow::Result<()> {
    area.fill(&WHITE)?;
    let (side, top) = area.split_horizontally(area.dim_in_pixel().0 / 2);
    let x_range = -0.32..0.2;
    let mut chart = ChartBuilder::on(&side)
        .caption(
            format!("side view  t = {:.2} s", f.time),
            ("sans-serif", 18),
        )
        .margin(8)
        .x_label_area_size(28)
        .y_label_area_size(40)
        .build_cartesian_2d(x_range.clone(), -0.01..0.3)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .label_style(("sans-serif", 12))
        .draw()?;
    chart.draw_series(std::iter::once(PathElement::new(
        vec![(-0.4, 0.0), (0.3, 0.0)],
        BLACK.stroke_width(2),
    )))?;
    let cup: Vec<(f64, f64)> = f.cup_outline.iter().map(|p| (p[0], p[2])).collect();
    chart.draw_series(std::iter::once(PathElement::new(
        cup,
        RGBColor(60, 60, 60).stroke_width(3),
    )))?;
    let (b, m) = (&f.receiver_bottom, &f.receiver_mouth);
    let receiver = vec![
        (m[1][0], m[1][2]),
        (b[1][0], b[1][2]),
        (b[0][0], b[0][2]),
        (m[0][0], m[0][2]),
    ];
    chart.draw_series(std::iter::once(PathElement::new(
        receiver,
        RGBColor(120, 60, 160).stroke_width(3),
    )))?;
    chart.draw_series(
        f.particles
            .iter()
            .zip(&f.places)
            .map(|(p, pl)| Circle::new((p[0], p[2]), 3, place_color(*pl).filled())),
    )?;
    let mut chart = ChartBuilder::on(&top)
        .caption("top view", ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(28)
        .y_label_area_size(40)
        .build_cartesian_2d(x_range, -0.16..0.16)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .label_style(("sans-serif", 12))
        .draw()?;
    let xs: Vec<f64> = f.cup_outline.iter().map(|p| p[0]).collect();
    let (lo, hi) = xs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let cy = f.gripper.position[1];
    chart.draw_series(std::iter::once(Rectangle::new(
        [(lo, cy - f.cup_half_width), (hi, cy + f.cup_half_width)],
        RGBColor(60, 60, 60).stroke_width(2),
    )))?;
    let mut mouth: Vec<(f64, f64)> = m.iter().map(|p| (p[0], p[1])).collect();
    mouth.push(mouth[0]);
    chart.draw_series(std::iter::once(PathElement::new(
        mouth,
        RGBColor(120, 60, 160).stroke_width(2),
    )))?;
    chart.draw_series(
        f.particles
            .iter()
            .zip(&f.places)
            .map(|(p, pl)| Circle::new((p[0], p[1]), 3, place_color(*pl).filled())),
    )?;
    Ok(())
}
