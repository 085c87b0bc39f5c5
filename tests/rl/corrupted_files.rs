//! Files that are wrong in every way: a saved model, an episode log and a checkpoint, cut
//! at every byte and with a bit flipped at every byte (a seeded sample of positions for
//! the runs that resume), are a typed error or the exact original; never a panic, never
//! a model or a run with other numbers.

use nnddp::ddp::{DdpConfig, DdpPlanner};
use nnddp::lwr::{Lwr, LwrConfig};
use nnddp::nn::{NnConfig, NnModel};
use nnddp::rl::{EpisodeLog, EpisodeRecord, LearnerConfig, ModelKind, OnlineLearner};
use nnddp::rl::{Trial, TrialConfig, TrialEvent};
use rand::{RngExt, SeedableRng, rngs::StdRng};

use super::{ToyTask, without_timings};
use crate::ddp::adjoint::train;

fn temp_dir(tag: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("nnddp-corrupt-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Every cut of `bytes` and, for each byte, `bytes` with one bit of it flipped (bit
/// `i mod 8` at byte `i`, so that every bit position is hit along the file).
fn every_corruption(bytes: &[u8]) -> impl Iterator<Item = (String, Vec<u8>)> + '_ {
    let cuts = (0..bytes.len()).map(|i| (format!("cut at {i}"), bytes[..i].to_vec()));
    let flips = (0..bytes.len()).map(|i| {
        let mut b = bytes.to_vec();
        b[i] ^= 1 << (i % 8);
        (format!("bit {} of byte {i} flipped", i % 8), b)
    });
    cuts.chain(flips)
}

/// A seeded sample of `n` of [`every_corruption`]'s cases.
fn sampled_corruptions(bytes: &[u8], n: usize, seed: u64) -> Vec<(String, Vec<u8>)> {
    let all: Vec<_> = every_corruption(bytes).collect();
    let mut rng = StdRng::seed_from_u64(seed);
    (0..n)
        .map(|_| all[rng.random_range(0..all.len())].clone())
        .collect()
}

/// `load` of every corruption of `text` is an error or equals `original`; returns how
/// many were refused.
fn sweep_model<M: PartialEq + std::fmt::Debug>(
    text: &str,
    original: &M,
    load: impl Fn(&str) -> nnddp::Result<M>,
) -> usize {
    let mut refused = 0;
    for (what, bytes) in every_corruption(text.as_bytes()) {
        // Invalid UTF-8 never reaches the parser: reading the file refuses it.
        let Ok(text) = String::from_utf8(bytes) else {
            refused += 1;
            continue;
        };
        match load(&text) {
            Ok(m) => assert!(&m == original, "{what}: loaded a different model"),
            Err(_) => refused += 1,
        }
    }
    refused
}

#[test]
fn a_saved_model_changed_anywhere_is_refused_or_the_original() {
    let params = NnConfig::default().with_hidden(&[3]).with_seed(4);
    let nn = train(NnModel::new(2, 1, params).unwrap(), 4, 6);
    let text = nn.to_json().unwrap();
    let refused = sweep_model(&text, &nn, NnModel::from_json);
    // Only a flip that leaves the parsed values as they were (spacing, a digit of a
    // number that rounds to the same float) may load, and only to the original.
    assert!(
        refused > 2 * text.len() * 9 / 10,
        "{refused} of {}",
        2 * text.len()
    );
    let lwr = train(Lwr::new(2, 1, LwrConfig::default()).unwrap(), 5, 6);
    let text = lwr.to_json().unwrap();
    let refused = sweep_model(&text, &lwr, Lwr::from_json);
    assert!(
        refused > 2 * text.len() * 9 / 10,
        "{refused} of {}",
        2 * text.len()
    );
    // A file with invalid UTF-8 is a typed error too.
    let dir = temp_dir("model");
    let mut bytes = text.into_bytes();
    bytes[3] = 0xff;
    std::fs::write(dir.join("m.json"), &bytes).unwrap();
    assert!(Lwr::load(dir.join("m.json")).is_err());
    let _ = std::fs::remove_dir_all(&dir);
}

fn lwr_kind() -> ModelKind {
    ModelKind::Lwr(LwrConfig::default())
}

fn small_nn_kind() -> ModelKind {
    ModelKind::Nn(Box::new(NnConfig::default().with_hidden(&[6])))
}

/// Runs (or resumes) trial `dir` to `episodes` with a fresh learner: the records, and
/// whether a checkpoint was ignored.
fn run(
    dir: &std::path::Path,
    kind: &ModelKind,
    episodes: usize,
    checkpoint_every: usize,
) -> nnddp::Result<(Vec<EpisodeRecord>, bool)> {
    let planner = DdpPlanner::new(DdpConfig::default())?;
    let config = LearnerConfig {
        seed: 9,
        ..LearnerConfig::default()
    };
    let mut learner = OnlineLearner::new(&ToyTask::new(), kind, config)?;
    let trial = Trial::open(dir, &serde_json::json!({ "model": kind }))?;
    let mut ignored = false;
    let options = TrialConfig {
        episodes,
        checkpoint_every,
    };
    trial.run(
        &mut learner,
        &mut ToyTask::new(),
        &planner,
        options,
        &mut |e| {
            ignored |= matches!(e, TrialEvent::CheckpointIgnored(_));
        },
    )?;
    Ok((learner.history().to_vec(), ignored))
}

fn same_runs(a: &[EpisodeRecord], b: &[EpisodeRecord], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}");
    for (x, y) in a.iter().zip(b) {
        assert!(
            without_timings(x.clone()) == without_timings(y.clone()),
            "{what}: episode {} differs",
            x.episode
        );
    }
}

/// Copies the files of trial `from` into a fresh `to`, with `file` replaced by `bytes`.
fn corrupted_copy(from: &std::path::Path, to: &std::path::Path, file: &str, bytes: &[u8]) {
    let _ = std::fs::remove_dir_all(to);
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let path = entry.unwrap().path();
        if path.is_file() && !path.ends_with("episodes.lock") {
            std::fs::copy(&path, to.join(path.file_name().unwrap())).unwrap();
        }
    }
    std::fs::write(to.join(file), bytes).unwrap();
}

#[test]
fn an_episode_log_changed_anywhere_is_refused_or_resumes_to_the_original_run() {
    let dir = temp_dir("log");
    let clean = dir.join("clean");
    let (original, _) = run(&clean, &lwr_kind(), 3, 0).unwrap();
    let log_path = clean.join("episodes.jsonl");
    let bytes = std::fs::read(&log_path).unwrap();
    // Reading: every cut gives the complete records before it, every flip an error or
    // the original records.
    let probe = dir.join("probe.jsonl");
    for (what, corrupted) in every_corruption(&bytes) {
        std::fs::write(&probe, &corrupted).unwrap();
        match EpisodeLog::new(&probe).load() {
            // An unterminated last line (a cut, or its newline flipped) is left out.
            Ok(records) => {
                let lines = corrupted.iter().filter(|&&b| b == b'\n').count();
                assert_eq!(records.len(), lines, "{what}");
                same_runs(&records, &original[..lines], &what);
            }
            Err(_) => assert!(what.contains("flipped"), "{what}: a cut log was refused"),
        }
    }
    // Resuming: a cut log is repaired and runs again to the same run; a flipped one is an
    // error or the same run.
    let copy = dir.join("copy");
    for (what, corrupted) in sampled_corruptions(&bytes, 48, 1) {
        corrupted_copy(&clean, &copy, "episodes.jsonl", &corrupted);
        match run(&copy, &lwr_kind(), 3, 0) {
            Ok((records, _)) => same_runs(&records, &original, &what),
            Err(e) => assert!(what.contains("flipped"), "{what}: {e}"),
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_checkpoint_changed_anywhere_is_ignored_and_the_run_is_the_original() {
    let dir = temp_dir("checkpoint");
    let clean = dir.join("clean");
    let (original, _) = run(&clean, &small_nn_kind(), 3, 1).unwrap();
    let bytes = std::fs::read(clean.join(Trial::CHECKPOINT)).unwrap();
    let copy = dir.join("copy");
    let mut ignored = 0;
    for (what, corrupted) in sampled_corruptions(&bytes, 40, 2) {
        corrupted_copy(&clean, &copy, Trial::CHECKPOINT, &corrupted);
        let (records, was_ignored) = run(&copy, &small_nn_kind(), 4, 1).unwrap();
        same_runs(&records[..3], &original, &what);
        ignored += usize::from(was_ignored);
        // The fourth episode learns from the same models as an uninterrupted run's.
        if ignored == 1 && was_ignored {
            let fresh = dir.join("fresh");
            let _ = std::fs::remove_dir_all(&fresh);
            let (four, _) = run(&fresh, &small_nn_kind(), 4, 1).unwrap();
            same_runs(&records, &four, &what);
        }
    }
    // Every corruption is caught by the checksum (a flip that left the file readable
    // would have changed a number in it).
    assert_eq!(ignored, 40);
    let _ = std::fs::remove_dir_all(&dir);
}
