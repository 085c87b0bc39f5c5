//! The pouring simulator: determinism, the failure modes of the paper, smooth responses,
//! no tunnelling, typed errors, and the state machine on its own.

mod machine;
mod outcome;
mod scale_free;

use nalgebra::DVector;
use nnddp::Error;
use nnddp::pour::{FlowControl, PourConfig, PourTask, StateLayout};
use nnddp::task::DecomposedTask;

fn a(v: &[f64]) -> DVector<f64> {
    DVector::from_row_slice(v)
}

/// Runs one episode; returns the five observations.
fn episode(task: &mut PourTask, seed: u64, grasp: f64, x: f64, y: f64) -> Vec<DVector<f64>> {
    let mut states = vec![task.reset(seed).unwrap()];
    for action in [a(&[grasp]), a(&[x, y]), a(&[]), a(&[])] {
        states.push(task.execute(&action).unwrap());
    }
    states
}

fn task() -> PourTask {
    PourTask::new(PourConfig::default()).unwrap()
}

#[test]
fn same_seed_gives_bit_identical_episodes() {
    let (mut t1, mut t2) = (task(), task());
    let s1 = episode(&mut t1, 7, 0.5, -0.05, 0.01);
    let s2 = episode(&mut t2, 7, 0.5, -0.05, 0.01);
    assert_eq!(s1, s2);
    assert_eq!(t1.particle_positions(), t2.particle_positions());
    assert_eq!(t1.summary(), t2.summary());
    // The same task object replays an episode exactly too.
    let s3 = episode(&mut t1, 7, 0.5, -0.05, 0.01);
    assert_eq!(s1, s3);
    let s4 = episode(&mut t1, 8, 0.5, -0.05, 0.01);
    assert_ne!(s1[0], s4[0], "another seed places the receiver elsewhere");
}

/// The largest number of particles in flight at once, over the episode.
fn most_in_flight(t: &PourTask) -> usize {
    t.summary().unwrap().max_flowing
}

#[test]
fn a_good_pour_meters_the_target_without_spilling() {
    let mut t = task();
    let target = t.config().task.target_particles() as f64;
    assert_eq!(target, 55.0, "the authors' 0.3 at 0.0055 per particle");
    // The lip 3 cm short of the receiver's centre: the middle of the spill-free band
    // (-5 to -1 cm at a middle grasp, 12 seeds each; docs/pouring.md).
    for seed in 0..12 {
        let s = episode(&mut t, seed, 0.5, -0.03, 0.0);
        let sum = t.summary().unwrap().clone();
        let poured = sum.poured as f64;
        assert!(
            (poured - target).abs() <= 0.1 * target,
            "seed {seed}: poured {poured} for a target of {target}"
        );
        assert!(sum.spilled <= 1, "seed {seed}: {sum:?}");
        // Metered, not dumped: at most a tenth of the particles in the air at once.
        assert!(most_in_flight(&t) <= 10, "seed {seed}: {sum:?}");
        let r4 = t.reward(4).unwrap().value(&s[4]).unwrap();
        assert!(r4 > -0.03, "seed {seed}: reward {r4}");
    }
}

#[test]
fn a_wrong_place_pour_stops_near_the_spill_limit() {
    let mut t = task();
    let limit = t.config().task.spill_limit;
    for x in [0.03, 0.08] {
        let mut spills = Vec::new();
        for seed in 0..12 {
            let s = episode(&mut t, seed, 0.5, x, 0.0);
            let sum = t.summary().unwrap().clone();
            assert_eq!(sum.poured, 0, "x {x}, seed {seed}: {sum:?}");
            assert_eq!(sum.flow_stop, Some(nnddp::pour::FlowStop::SpillLimit));
            assert!(sum.spilled <= 2 * limit, "x {x}, seed {seed}: {sum:?}");
            // The flow feedback backs off from the first predicted miss.
            assert!(most_in_flight(&t) <= limit, "x {x}, seed {seed}: {sum:?}");
            // Nothing poured (−9) and the spill on top.
            assert!(t.reward(4).unwrap().value(&s[4]).unwrap() < -9.0);
            spills.push(sum.spilled as f64);
        }
        let mean = spills.iter().sum::<f64>() / spills.len() as f64;
        assert!(
            mean <= 1.5 * limit as f64,
            "x {x}: mean spill {mean}: {spills:?}"
        );
    }
}

#[test]
fn a_cup_lowered_below_the_rim_pushes_the_receiver_at_a_cost() {
    // A high grasp puts the cup's bottom below the receiver's rim; coming down over the
    // receiver's wall it hits and pushes it. A middle grasp at the same place clears the rim.
    for layout in [StateLayout::Compact, StateLayout::Redundant] {
        let mut t = PourTask::new(PourConfig {
            states: layout,
            ..PourConfig::default()
        })
        .unwrap();
        let pushed = episode(&mut t, 2, 0.9, -0.03, 0.0);
        let moved = t.summary().unwrap().receiver_displacement;
        let clear = episode(&mut t, 2, 0.5, -0.03, 0.0);
        let still = t.summary().unwrap().receiver_displacement;
        let speed =
            |s: &[DVector<f64>]| s[2][s[2].len() - 4 + usize::from(layout == StateLayout::Compact)];
        assert!(
            moved[0].hypot(moved[1]) > 5e-3 && speed(&pushed) > 0.02,
            "{layout:?} pushed: {moved:?}, {:?}",
            pushed[2]
        );
        assert!(
            still[0].hypot(still[1]) < 2e-4 && speed(&clear) < 0.005,
            "{layout:?} clear: {still:?}, {:?}",
            clear[2]
        );
        let r2 = t.reward(2).unwrap();
        let cost = r2.value(&clear[2]).unwrap() - r2.value(&pushed[2]).unwrap();
        assert!(cost >= 0.1, "{layout:?}: the push costs only {cost}");
    }
}

#[test]
fn a_high_pour_bounces_material_out() {
    // A low grasp raises the lip: the material falls farther and bounces out of the
    // receiver. At a high grasp (a low lip) the same place pours cleanly.
    let mut t = task();
    let (mut high, mut low) = (0, 0);
    for seed in 0..4 {
        episode(&mut t, seed, 0.2, -0.01, 0.0);
        high += t.summary().unwrap().bounced;
        episode(&mut t, seed, 0.8, -0.01, 0.0);
        low += t.summary().unwrap().bounced;
    }
    assert!(
        high >= 10 && high > 2 * low,
        "bounced out: high pour {high}, low pour {low}"
    );
}

#[test]
fn outcome_responds_smoothly_to_the_pour_location() {
    // Sweep the lip's x. The stop rules cut the flow at the target or the spill limit, so the
    // amounts themselves saturate; the share of the outflow that lands in the receiver is
    // what the location controls: it falls monotonically on each side of the best region.
    let mut t = task();
    let xs = [-0.11, -0.09, -0.07, -0.05, -0.03, -0.01, 0.01, 0.03, 0.05];
    let share: Vec<f64> = xs
        .iter()
        .map(|&x| {
            episode(&mut t, 3, 0.5, x, 0.0);
            let sum = t.summary().unwrap();
            sum.poured as f64 / ((sum.poured + sum.spilled) as f64).max(1.0)
        })
        .collect();
    println!("share of the outflow in the receiver over x: {share:.2?}");
    let best = (0..xs.len())
        .max_by(|&i, &j| share[i].total_cmp(&share[j]))
        .unwrap();
    let noise = 0.06;
    for w in 0..best {
        assert!(
            share[w] <= share[w + 1] + noise,
            "before the best: {share:?}"
        );
    }
    for w in best..xs.len() - 1 {
        assert!(
            share[w + 1] <= share[w] + noise,
            "after the best: {share:?}"
        );
    }
    assert!(
        share[best] > 0.95 && share[xs.len() - 1] < 0.05,
        "{share:?}"
    );
    let band: Vec<f64> = (0..xs.len())
        .filter(|&i| share[i] > 0.95)
        .map(|i| xs[i])
        .collect();
    let centre = band.iter().sum::<f64>() / band.len() as f64;
    assert!(
        centre < -0.01,
        "the clean band is centred short of the receiver centre: {band:?}"
    );
}

#[test]
fn no_particle_tunnels_out_of_a_shaken_cup() {
    // Shake hard (8 Hz, 1 cm: 2.5 g) at a small tilt: nothing can pour, so every particle
    // that leaves the cup went through a wall.
    let mut config = PourConfig {
        flow: FlowControl::Shaking {
            angle: 0.3,
            amplitude: 0.01,
            frequency: 8.0,
            tilt_speed: 0.8,
        },
        ..PourConfig::default()
    };
    config.task.timeout = 3.0;
    // A cup 10 cm deep, so a particle thrown up by the shaking cannot leave over the rim.
    config.geometry.source_inner[2] = 0.10;
    let mut t = PourTask::new(config).unwrap();
    t.record(Some(4));
    episode(&mut t, 5, 0.5, 0.0, 0.0);
    let escapes = t
        .frames()
        .iter()
        .map(|f| {
            f.places
                .iter()
                .filter(|p| **p != nnddp::pour::Place::Source)
                .count()
        })
        .max()
        .unwrap();
    assert!(t.frames().len() > 100);
    assert_eq!(escapes, 0, "particles left the shaken cup");
}

#[test]
fn states_have_the_papers_dimensions_in_both_layouts() {
    for (layout, dims) in [
        (StateLayout::Compact, [2, 3, 5, 4, 2]),
        (StateLayout::Redundant, [12, 13, 16, 4, 2]),
    ] {
        let mut config = PourConfig {
            states: layout,
            ..PourConfig::default()
        };
        config.material.particles = 60;
        let mut t = PourTask::new(config).unwrap();
        assert_eq!(t.state_dims(), dims.to_vec());
        let s = episode(&mut t, 0, 0.5, -0.05, 0.0);
        for (k, x) in s.iter().enumerate() {
            assert_eq!(x.len(), dims[k]);
            assert!(x.iter().all(|v| v.is_finite()));
            if let Some(r) = t.reward(k) {
                assert_eq!(r.dim(), dims[k]);
            }
        }
        let bounds = t.action_bounds();
        assert_eq!(
            bounds.iter().map(|b| b.dim()).collect::<Vec<_>>(),
            vec![1, 2, 0, 0]
        );
    }
}

#[test]
fn a_thousand_particles_work() {
    let mut config = PourConfig::default();
    config.material.particles = 1000;
    config.material.radius = 0.0025;
    // The same amounts for the whole cup as with 100 particles.
    config.task.amount_per_particle = 0.00055;
    config.task.spill_per_particle = 0.01;
    let mut t = PourTask::new(config).unwrap();
    let s = episode(&mut t, 0, 0.5, -0.05, 0.0);
    assert!(s[4][0] > 0.1, "{:?}", s[4]);
    let sum = t.summary().unwrap();
    assert!(sum.poured + sum.spilled + sum.in_source <= 1000);
    assert!(sum.in_source < 1000 && sum.spilled < 50, "{sum:?}");
}

#[test]
fn bad_configs_and_calls_give_typed_errors() {
    let bad = |edit: fn(&mut PourConfig)| {
        let mut c = PourConfig::default();
        edit(&mut c);
        match PourTask::new(c) {
            Err(Error::InvalidParameter { .. }) => {}
            Err(e) => panic!("wrong error {e}"),
            Ok(_) => panic!("accepted a bad config"),
        }
    };
    bad(|c| c.material.radius = -0.01);
    bad(|c| c.material.particles = 5000);
    bad(|c| c.material.particles = 0);
    bad(|c| c.solver.dt = 0.0);
    bad(|c| c.solver.iterations = 0);
    bad(|c| c.material.restitution = 1.5);
    bad(|c| c.geometry.wall = 0.0);
    bad(|c| c.motion.speed = 1.0); // 4.2 mm per step: as far as a wall is thick
    bad(|c| c.task.target = 0.0);
    assert!(matches!(
        PourConfig::from_json("{\"material\": {\"radius\": -1}}"),
        Err(Error::InvalidParameter { .. })
    ));
    assert!(matches!(
        PourConfig::from_json("{\"material\": 3"),
        Err(Error::Serialization(_))
    ));
    let c = PourConfig::from_json("{\"material\": {\"particles\": 80}}").unwrap();
    assert_eq!(c.material.particles, 80);
    assert_eq!(c.geometry, PourConfig::default().geometry);
    let mut t = task();
    assert!(
        matches!(t.execute(&a(&[0.5])), Err(Error::InvalidState { .. })),
        "execute before reset"
    );
    t.reset(0).unwrap();
    assert!(matches!(
        t.execute(&a(&[0.5, 0.1])),
        Err(Error::DimensionMismatch { .. })
    ));
    assert!(matches!(
        t.execute(&a(&[1.5])),
        Err(Error::InvalidParameter { .. })
    ));
    assert!(matches!(
        t.execute(&a(&[f64::NAN])),
        Err(Error::NonFinite { .. })
    ));
    episode(&mut t, 0, 0.5, -0.05, 0.0);
    assert!(
        matches!(t.execute(&a(&[])), Err(Error::InvalidState { .. })),
        "after the last stage"
    );
}
