//! The pre-stated endpoints of the studies from seeds 3000 on, per trial, and their family
//! of tests: the values are the means they are defined as, and the verdicts follow the
//! rule (a difference, equivalence, non-inferiority), also in the labelled sensitivity
//! analysis without stuck trials.

use nnddp_lab::archive::{ArchiveMeta, ArchivedEpisode, ArchivedTrial, ArmArchive};
use nnddp_lab::endpoints::{AT_OPTIMUM, LAST20_RETURN, LATE_SPILL, LEARNING_SPEED};
use nnddp_lab::report::{Pairing, TestKind, Verdict, endpoint_family, endpoint_table};
use rand::RngExt;

use crate::rng;

/// A trial of `len` episodes with the return `ret(i)` and `spill(i)` particles in episode `i`.
fn trial(
    number: usize,
    len: usize,
    ret: &dyn Fn(usize) -> f64,
    spill: &dyn Fn(usize) -> f64,
) -> ArchivedTrial {
    ArchivedTrial {
        number,
        episodes: (0..len)
            .map(|i| ArchivedEpisode {
                episode: i,
                random: i < 3,
                total_reward: ret(i),
                outcomes: vec![spill(i)],
                checks: Vec::new(),
            })
            .collect(),
    }
}

fn arm(label: &str, trials: Vec<ArchivedTrial>) -> ArmArchive {
    ArmArchive {
        meta: ArchiveMeta {
            label: label.into(),
            seed: 3000,
            command: String::new(),
            commit: String::new(),
            builds: Vec::new(),
        },
        outcomes: vec!["spilled_particles".into()],
        processes: 0,
        trials,
    }
}

#[test]
fn endpoints_are_the_means_they_name() {
    let t = trial(0, 100, &|i| -(i as f64), &|i| (i % 2) as f64);
    // Episodes 20-59: −(20 + 59)/2; episodes 80-99: −89.5; spill alternates 0, 1 → 0.5.
    assert_eq!(LEARNING_SPEED.of_trial(&t).unwrap(), -39.5);
    assert_eq!(LAST20_RETURN.of_trial(&t).unwrap(), -89.5);
    assert_eq!(LATE_SPILL.of_trial(&t).unwrap(), 0.5);
    assert_eq!(AT_OPTIMUM.of_trial(&t).unwrap(), 0.0);
    // At the optimum: the mean of episodes 90-99 above −0.05, however the rest went.
    let late = trial(1, 100, &|i| if i >= 90 { -0.04 } else { -9.0 }, &|_| 0.0);
    assert_eq!(AT_OPTIMUM.of_trial(&late).unwrap(), 1.0);
    let edge = trial(2, 100, &|_| -0.0501, &|_| 0.0);
    assert_eq!(AT_OPTIMUM.of_trial(&edge).unwrap(), 0.0);
    // A trial too short for an endpoint is an error naming it.
    let short = trial(3, 59, &|_| 0.0, &|_| 0.0);
    let e = LEARNING_SPEED.of_trial(&short).unwrap_err().to_string();
    assert!(e.contains("20-59") && e.contains("59 episodes"), "{e}");
}

#[test]
fn the_endpoint_family_follows_the_pre_stated_rule() {
    let mut r = rng(21);
    let mut noise = move || 0.05 * r.random_range(-1.0..1.0);
    let n = 20;
    // A learns by episode 10, B by episode 40 (both end at the optimum); neither spills
    // late; C is stuck in trials 0 and 1 and spills a particle in each late episode there.
    let mut a_trials = Vec::new();
    let mut b_trials = Vec::new();
    let mut c_trials = Vec::new();
    for k in 0..n {
        let (na, nb, nc) = (noise(), noise(), noise());
        a_trials.push(trial(
            k,
            100,
            &|i| if i < 10 { -9.0 } else { -0.001 + na * 0.01 },
            &|_| 0.0,
        ));
        b_trials.push(trial(
            k,
            100,
            &|i| if i < 40 { -9.0 } else { -0.001 + nb * 0.01 },
            &|_| 0.0,
        ));
        let stuck = k < 2;
        c_trials.push(trial(
            k,
            100,
            &|i| {
                if i < 10 || stuck {
                    -9.0
                } else {
                    -0.001 + nc * 0.01
                }
            },
            &|i| if stuck && i >= 60 { 1.0 } else { 0.0 },
        ));
    }
    let (a, b, c) = (arm("A", a_trials), arm("B", b_trials), arm("C", c_trials));
    let tests = endpoint_family(&[(&a, &b), (&a, &c)], Pairing::All).unwrap();
    assert_eq!(tests.len(), 6);
    let find = |b: &str, endpoint: &str| {
        tests
            .iter()
            .find(|t| t.b == b && t.endpoint == endpoint)
            .unwrap()
    };
    // A − B: faster by 9 × 20/40 = 4.5 in episodes 20-59, every pair the same way.
    let speed = find("B", LEARNING_SPEED.name);
    assert_eq!(speed.verdict, Verdict::FirstBetter, "{speed:?}");
    assert!((speed.mean_difference - 4.5).abs() < 0.01);
    assert!(speed.holm_p >= speed.p);
    // No spill on either side: equivalent; both always at the optimum: not inferior.
    assert_eq!(find("B", LATE_SPILL.name).verdict, Verdict::Equivalent);
    let optimum = find("B", AT_OPTIMUM.name);
    assert_eq!(
        (optimum.kind, optimum.verdict),
        (TestKind::NonInferiority, Verdict::NotInferior)
    );
    // A − C: two of twenty trials of C are stuck, so A is at the optimum in 0.1 more of
    // them and not inferior; C against A is 0.1 short, inside the 0.15 margin, but 2
    // discordant trials of 20 are too few to show it.
    let c_optimum = find("C", AT_OPTIMUM.name);
    assert!((c_optimum.mean_difference - 0.1).abs() < 1e-12);
    assert_eq!(c_optimum.verdict, Verdict::NotInferior, "{c_optimum:?}");
    let reversed = endpoint_family(&[(&c, &a)], Pairing::All).unwrap();
    let c_against_a = reversed
        .iter()
        .find(|t| t.endpoint == AT_OPTIMUM.name)
        .unwrap();
    assert_eq!(
        c_against_a.verdict,
        Verdict::Inconclusive,
        "{c_against_a:?}"
    );
    let c_spill = find("C", LATE_SPILL.name);
    assert!((c_spill.mean_difference + 0.1).abs() < 1e-12, "{c_spill:?}");
    // Without the stuck trials, A and C are alike: 18 pairs, no non-inferiority test, and
    // the table says that it is a sensitivity analysis.
    let sens = endpoint_family(&[(&a, &c)], Pairing::ExcludingStuck).unwrap();
    assert_eq!(sens.len(), 2);
    assert!(
        sens.iter()
            .all(|t| t.n == n - 2 && t.kind == TestKind::Difference)
    );
    assert_eq!(sens[1].verdict, Verdict::Equivalent);
    let table = endpoint_table(&sens, Pairing::ExcludingStuck);
    assert_eq!(table.matches("(sensitivity)").count(), 2, "{table}");
    // Too few pairs is an error, not a verdict.
    let one = arm("D", vec![trial(0, 100, &|_| 0.0, &|_| 0.0)]);
    assert!(endpoint_family(&[(&a, &one)], Pairing::All).is_err());
}
