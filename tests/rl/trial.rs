//! Trials resume from their checkpoint: the same run as one never interrupted, with only
//! the episodes the checkpoint lacks re-fitted; a checkpoint that does not fit the log
//! (another run's, a truncated file, one ahead of the log) is reported and not trusted.

use nnddp::Error;
use nnddp::ddp::{DdpConfig, DdpPlanner};
use nnddp::lwr::LwrConfig;
use nnddp::nn::NnConfig;
use nnddp::rl::{
    EpisodeRecord, LearnerConfig, ModelKind, OnlineLearner, Trial, TrialConfig, TrialEvent,
    TrialReport,
};

use super::{ToyTask, without_timings};

fn temp_dir(tag: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("nnddp-trial-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// The on-line network preset (affine part, cross-fitted error network, Adam) at a small
/// width, so the checkpoint carries fold copies and optimiser moments.
fn small_online_nn() -> ModelKind {
    ModelKind::Nn(Box::new(NnConfig::default().with_hidden(&[12, 12])))
}

fn learner(kind: &ModelKind, seed: u64) -> OnlineLearner {
    let config = LearnerConfig {
        seed,
        ..LearnerConfig::default()
    };
    OnlineLearner::new(&ToyTask::new(), kind, config).unwrap()
}

/// Runs trial `dir` to `episodes` with a fresh learner; returns its report, the learner
/// and the warnings it heard.
fn run_trial(
    dir: &std::path::Path,
    kind: &ModelKind,
    seed: u64,
    episodes: usize,
    checkpoint_every: usize,
) -> (TrialReport, OnlineLearner, Vec<String>) {
    let planner = DdpPlanner::new(DdpConfig::default()).unwrap();
    let mut learner = learner(kind, seed);
    let trial = Trial::open(dir, &serde_json::json!({ "model": kind, "seed": seed })).unwrap();
    let mut warnings = Vec::new();
    let options = TrialConfig {
        episodes,
        checkpoint_every,
    };
    let report = trial
        .run(
            &mut learner,
            &mut ToyTask::new(),
            &planner,
            options,
            &mut |e| {
                if let TrialEvent::CheckpointIgnored(e) = e {
                    warnings.push(e.to_string());
                }
            },
        )
        .unwrap();
    (report, learner, warnings)
}

/// The models' whole states are equal byte for byte (every float bit for bit).
fn same_models(a: &OnlineLearner, b: &OnlineLearner) {
    for (k, (x, y)) in a.models().iter().zip(b.models()).enumerate() {
        let (x, y) = (x.save_state().unwrap(), y.save_state().unwrap());
        assert!(x == y, "model {k} differs");
    }
}

fn same_runs(a: &[EpisodeRecord], b: &[EpisodeRecord]) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert_eq!(without_timings(x.clone()), without_timings(y.clone()));
    }
}

#[test]
fn a_trial_resumed_from_its_checkpoint_refits_only_what_it_lacks_and_equals_one_run() {
    let ensemble = ModelKind::Ensemble {
        members: 3,
        params: Box::new(NnConfig::default().with_hidden(&[12, 12])),
        prior: 1.0,
    };
    for kind in [
        small_online_nn(),
        ModelKind::Lwr(LwrConfig::default()),
        ensemble,
    ] {
        let whole_dir = temp_dir("whole");
        let (report, whole, _) = run_trial(&whole_dir, &kind, 4, 8, 0);
        assert_eq!(
            (report.ran, report.replayed, report.from_checkpoint),
            (8, 0, 0)
        );
        assert!(
            !whole_dir.join(Trial::CHECKPOINT).exists(),
            "checkpoint_every 0 writes none"
        );

        let dir = temp_dir("parts");
        // 3 episodes with a checkpoint after the third, then 2 more without checkpoints:
        // as a kill after episode 5 would leave it.
        let (r, _, _) = run_trial(&dir, &kind, 4, 3, 3);
        assert_eq!(r.ran, 3);
        let (r, _, _) = run_trial(&dir, &kind, 4, 5, 0);
        assert_eq!((r.from_checkpoint, r.replayed, r.ran), (3, 0, 2));
        let (r, resumed, warnings) = run_trial(&dir, &kind, 4, 8, 100);
        assert!(warnings.is_empty(), "{warnings:?}");
        assert_eq!(
            (r.from_checkpoint, r.replayed, r.ran),
            (3, 2, 3),
            "{kind:?}"
        );
        same_runs(resumed.history(), whole.history());
        same_models(&resumed, &whole);
        // The end of a run checkpoints it: the next resume re-fits nothing.
        let (r, again, _) = run_trial(&dir, &kind, 4, 8, 100);
        assert_eq!((r.from_checkpoint, r.replayed, r.ran), (8, 0, 0));
        same_models(&again, &whole);
        for d in [whole_dir, dir] {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}

#[test]
fn a_checkpoint_that_does_not_fit_the_log_is_reported_and_replaced() {
    let kind = small_online_nn();
    let whole_dir = temp_dir("fit-whole");
    let (_, whole, _) = run_trial(&whole_dir, &kind, 6, 5, 0);
    let other_dir = temp_dir("fit-other");
    let (_, _, _) = run_trial(&other_dir, &kind, 7, 4, 4);
    let dir = temp_dir("fit");
    let (_, _, _) = run_trial(&dir, &kind, 6, 4, 4);
    let checkpoint = dir.join(Trial::CHECKPOINT);
    let good = std::fs::read(&checkpoint).unwrap();
    let cases: Vec<(&str, Vec<u8>)> = vec![
        // Another seed's run: its episodes and settings are not this log's.
        (
            "another run",
            std::fs::read(other_dir.join(Trial::CHECKPOINT)).unwrap(),
        ),
        // A file cut short (as by a full disk, were it not written atomically).
        ("truncated", good[..good.len() / 2].to_vec()),
        ("garbage", b"not a checkpoint".to_vec()),
    ];
    for (what, bytes) in cases {
        std::fs::write(&checkpoint, &bytes).unwrap();
        // Ask for 4 episodes only: the log holds them, so the checkpoint would cover all.
        let (r, resumed, warnings) = run_trial(&dir, &kind, 6, 4, 4);
        assert_eq!(warnings.len(), 1, "{what}");
        assert!(
            r.checkpoint_ignored.is_some() && r.replayed == 4,
            "{what}: {r:?}"
        );
        same_runs(resumed.history(), &whole.history()[..4]);
        // The run's end wrote a fitting checkpoint over it.
        let (r, _, warnings) = run_trial(&dir, &kind, 6, 4, 4);
        assert!(
            warnings.is_empty() && r.from_checkpoint == 4,
            "{what}: {r:?}"
        );
    }
    // A checkpoint ahead of the log (the log lost its last episode): replayed, not trusted.
    let log = dir.join(Trial::LOG);
    let text = std::fs::read_to_string(&log).unwrap();
    let kept: String = text.lines().take(3).map(|l| format!("{l}\n")).collect();
    std::fs::write(&log, kept).unwrap();
    let (r, resumed, warnings) = run_trial(&dir, &kind, 6, 5, 4);
    assert!(
        warnings[0].contains("covers 4 episodes, the log holds 3"),
        "{warnings:?}"
    );
    assert_eq!((r.from_checkpoint, r.replayed, r.ran), (0, 3, 2));
    same_runs(resumed.history(), whole.history());
    same_models(&resumed, &whole);
    for d in [whole_dir, other_dir, dir] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn resuming_from_a_checkpoint_needs_a_fresh_learner_and_matching_settings() {
    let kind = small_online_nn();
    let dir = temp_dir("fresh");
    let (_, done, _) = run_trial(&dir, &kind, 2, 4, 4);
    let checkpoint = dir.join(Trial::CHECKPOINT);
    let records = done.history().to_vec();
    // A learner that has run episodes cannot take it: the log does not continue its
    // history.
    let mut used = learner(&kind, 2);
    used.restore(&records[..1], None).unwrap();
    assert!(matches!(
        used.restore(&records, Some(&checkpoint)),
        Err(Error::InvalidState { .. })
    ));
    // Other model settings: the checkpoint is set aside and the log replayed.
    let other = ModelKind::Nn(Box::new(NnConfig::default().with_hidden(&[12, 13])));
    let mut fresh = learner(&other, 2);
    let restored = fresh.restore(&records, Some(&checkpoint)).unwrap();
    match &restored.checkpoint_ignored {
        Some(Error::InvalidState { reason, .. }) => {
            assert!(reason.contains("other settings"), "{reason}")
        }
        other => panic!("{other:?}"),
    }
    assert_eq!((restored.from_checkpoint, restored.replayed), (0, 4));
    assert_eq!(fresh.history().len(), 4);
    // Another kind of model: the networks' states are not an LWR model's.
    let mut lwr = learner(&ModelKind::lwr(), 2);
    let restored = lwr.restore(&records, Some(&checkpoint)).unwrap();
    assert!(
        matches!(
            &restored.checkpoint_ignored,
            Some(Error::InvalidState { .. })
        ),
        "{:?}",
        restored.checkpoint_ignored
    );
    assert_eq!((restored.from_checkpoint, restored.replayed), (0, 4));
    // The same settings take it whole.
    let mut fresh = learner(&kind, 2);
    let restored = fresh.restore(&records, Some(&checkpoint)).unwrap();
    assert_eq!((restored.from_checkpoint, restored.replayed), (4, 0));
    assert!(restored.checkpoint_ignored.is_none());
    same_models(&fresh, &done);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_study_loads_its_trials_in_trial_order_and_refuses_broken_logs() {
    let kind = ModelKind::Lwr(LwrConfig::default());
    let study = temp_dir("study");
    // Trials 10, 2 and 0 (10 sorts before 2 as text), and an empty trial 5.
    for (k, episodes) in [(10, 2), (2, 3), (0, 1)] {
        run_trial(
            &study.join(format!("trial_{k}")),
            &kind,
            k as u64,
            episodes,
            0,
        );
    }
    std::fs::create_dir_all(study.join("trial_5")).unwrap();
    std::fs::create_dir_all(study.join("not_a_trial")).unwrap();
    let trials = nnddp::rl::load_trials(&study).unwrap();
    let shape: Vec<(usize, usize)> = trials.iter().map(|(k, r)| (*k, r.len())).collect();
    assert_eq!(shape, [(0, 1), (2, 3), (10, 2)]);
    // A log with an episode twice is refused, naming its folder.
    let log = study.join("trial_2").join(Trial::LOG);
    let text = std::fs::read_to_string(&log).unwrap();
    let first = text.lines().next().unwrap().to_string();
    std::fs::write(&log, format!("{text}{first}\n")).unwrap();
    match nnddp::rl::load_trials(&study) {
        Err(Error::InvalidState { reason, .. }) => {
            assert!(reason.contains("trial_2"), "{reason}")
        }
        other => panic!("{other:?}"),
    }
    let _ = std::fs::remove_dir_all(study);
}

#[test]
fn a_killed_runs_write_probe_is_removed_when_the_trial_resumes() {
    let dir = temp_dir("probe");
    run_trial(&dir, &small_online_nn(), 3, 1, 0);
    // What a run killed between writing and removing its probe leaves behind.
    let stale = dir.join(".write-probe-4000001");
    std::fs::write(&stale, vec![0u8; 1 << 16]).unwrap();
    let kept = dir.join("write-probe-notes.txt");
    std::fs::write(&kept, b"not a probe").unwrap();
    run_trial(&dir, &small_online_nn(), 3, 2, 0);
    assert!(!stale.exists());
    assert!(kept.exists());
    let _ = std::fs::remove_dir_all(&dir);
}
