//! The pouring simulator: determinism, the failure modes of the paper, smooth responses,
//! no tunnelling, typed errors, and the state machine on its own.

mod machine;

use nalgebra::DVector;
use nnddp::pour::{FlowControl, PourConfig, PourTask, StateLayout};
use nnddp::{DecomposedTask, Error};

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

#[test]
fn a_good_pour_reaches_the_target_without_spilling() {
    let mut t = task();
    // The lip 5 cm short of the receiver's centre: the middle of the spill-free band
    // (-8 to -5 cm at the default time step, for seeds 0-5).
    for seed in 0..6 {
        let s = episode(&mut t, seed, 0.5, -0.05, 0.0);
        let (poured, spilled) = (s[4][0], s[4][1]);
        assert!(poured >= 0.4, "seed {seed}: poured {poured}");
        assert!(spilled <= 0.02, "seed {seed}: spilled {spilled}");
        let r4 = t.reward(4).unwrap().value(&s[4]).unwrap();
        assert!(r4 > 0.5, "seed {seed}: reward {r4}");
    }
}

#[test]
fn pouring_far_beyond_the_centre_spills_most() {
    let mut t = task();
    for seed in 0..3 {
        let s = episode(&mut t, seed, 0.5, 0.08, 0.0);
        let (poured, spilled) = (s[4][0], s[4][1]);
        // Nearly all that leaves the cup misses the receiver, and far more than the spill
        // limit (5 particles = 0.05): the stream already in the air cannot be called back.
        assert!(
            spilled >= 0.9 * (poured + spilled),
            "seed {seed}: {:?}",
            s[4]
        );
        assert!(spilled > 0.3, "seed {seed}: {:?}", s[4]);
        assert_eq!(
            t.summary().unwrap().flow_stop,
            Some(nnddp::pour::FlowStop::SpillLimit)
        );
        assert!(t.reward(4).unwrap().value(&s[4]).unwrap() < -5.0);
    }
}

#[test]
fn a_cup_lowered_below_the_rim_pushes_the_receiver() {
    // A high grasp puts the cup's bottom below the receiver's rim; over the receiver's wall
    // it hits and pushes it. A middle grasp at the same place clears the rim.
    let mut t = task();
    let pushed = episode(&mut t, 2, 0.9, 0.06, 0.0);
    let clear = episode(&mut t, 2, 0.5, 0.06, 0.0);
    let disp = |s: &[DVector<f64>]| s[2][0].hypot(s[2][1]);
    assert!(
        disp(&pushed) > 2e-3 && pushed[2][2] > 0.02,
        "pushed: {:?}",
        pushed[2]
    );
    assert!(
        disp(&clear) < 2e-4 && clear[2][2] < 0.005,
        "clear: {:?}",
        clear[2]
    );
    let r2 = t.reward(2).unwrap();
    assert!(r2.value(&pushed[2]).unwrap() < r2.value(&clear[2]).unwrap());
}

#[test]
fn a_high_pour_bounces_material_out() {
    // A low grasp raises the lip: the material falls farther and bounces out of the receiver.
    let mut t = task();
    let (mut high, mut low) = (0, 0);
    for (seed, x) in [(0, -0.06), (0, -0.04), (1, -0.06), (1, -0.04)] {
        episode(&mut t, seed, 0.2, x, 0.0);
        high += t.summary().unwrap().bounced;
        episode(&mut t, seed, 0.8, x, 0.0);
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
            let s = episode(&mut t, 3, 0.5, x, 0.0);
            s[4][0] / (s[4][0] + s[4][1]).max(1e-9)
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
    assert!(
        xs[best] < -0.02,
        "the best lip position is short of the receiver centre: {share:?}"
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
        config.material.particles = 30;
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
    let c = PourConfig::from_json("{\"material\": {\"particles\": 50}}").unwrap();
    assert_eq!(c.material.particles, 50);
    assert_eq!(c.geometry, PourConfig::default().geometry);
    let mut t = task();
    assert!(
        matches!(t.execute(&a(&[0.5])), Err(Error::InvalidParameter { .. })),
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
        matches!(t.execute(&a(&[])), Err(Error::InvalidParameter { .. })),
        "after the last stage"
    );
}
