//! What the episode log and the file helpers survive: kills and full disks mid-record
//! (fault injection by writing a record cut after k bytes), two writers, oversized files.

use nnddp::Error;
use nnddp::fsio::{FolderLock, check_writable, read_bounded, write_atomic};
use nnddp::rl::{EpisodeLog, EpisodeRecord, TailRepair, check_episode_sequence};

/// The setup the torn-tail logs are written under.
const SETUP: [u8; 3] = [1, 2, 3];

fn temp_dir(tag: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("nnddp-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The shared test record, as episode `episode`.
fn record(episode: usize) -> EpisodeRecord {
    let mut r = super::one_record();
    r.episode = episode;
    r.states[1] = vec![0.2 * episode as f64];
    r
}

/// Appends records 0 and 1 properly, then the first `k` bytes of record 2's line, as a
/// kill or a full disk would leave them.
fn log_with_torn_tail(dir: &std::path::Path, k: usize) -> std::path::PathBuf {
    let path = dir.join("episodes.jsonl");
    let _ = std::fs::remove_file(&path);
    let _ = std::fs::remove_file(dir.join("episodes.setup.json"));
    let log = EpisodeLog::with_setup(&path, &SETUP).unwrap();
    log.append(&record(0)).unwrap();
    log.append(&record(1)).unwrap();
    drop(log);
    let line = serde_json::to_string(&record(2)).unwrap() + "\n";
    let mut bytes = std::fs::read(&path).unwrap();
    bytes.extend_from_slice(&line.as_bytes()[..k]);
    std::fs::write(&path, bytes).unwrap();
    path
}

#[test]
fn a_record_cut_anywhere_is_repaired_on_open_and_the_run_continues() {
    let dir = temp_dir("torn");
    let full = serde_json::to_string(&record(2)).unwrap().len();
    for k in (1..full).step_by(37).chain([full - 1, full]) {
        let path = log_with_torn_tail(&dir, k);
        // Reading skips the unterminated line; the rest stays strict.
        assert_eq!(
            EpisodeLog::new(&path).load().unwrap().len(),
            2,
            "cut at {k}"
        );
        let log = EpisodeLog::with_setup(&path, &SETUP).unwrap();
        let kept = if k == full {
            assert_eq!(log.repaired(), Some(TailRepair::Completed));
            3
        } else {
            assert_eq!(
                log.repaired(),
                Some(TailRepair::Cut { bytes: k }),
                "cut at {k}"
            );
            2
        };
        let records = log.load().unwrap();
        assert_eq!(records.len(), kept);
        log.append(&record(kept)).unwrap();
        let after = log.load().unwrap();
        assert_eq!(after.len(), kept + 1);
        check_episode_sequence(&after).unwrap();
    }
}

#[test]
fn a_malformed_line_before_the_end_is_still_an_error() {
    let dir = temp_dir("strict");
    let path = dir.join("episodes.jsonl");
    let good = serde_json::to_string(&record(0)).unwrap();
    std::fs::write(&path, format!("{good}\n{{\"episode\": 1\n{good}\n")).unwrap();
    match EpisodeLog::new(&path).load() {
        Err(Error::Serialization(msg)) => assert!(msg.contains("line 2"), "{msg}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_second_writer_of_one_trial_is_refused() {
    let dir = temp_dir("lock");
    let path = dir.join("episodes.jsonl");
    let setup = serde_json::json!({"trial": 0});
    let first = EpisodeLog::with_setup(&path, &setup).unwrap();
    assert!(first.is_locked());
    match EpisodeLog::with_setup(&path, &setup) {
        Err(Error::InvalidState { reason, .. }) => {
            assert!(reason.contains("locked"), "{reason}")
        }
        other => panic!("{other:?}"),
    }
    // Readers are not writers, and the lock goes with the writer.
    assert!(EpisodeLog::new(&path).load().unwrap().is_empty());
    drop(first);
    EpisodeLog::with_setup(&path, &setup).unwrap();
    let lock = FolderLock::acquire(&dir, "other.lock").unwrap();
    assert!(FolderLock::acquire(&dir, "other.lock").is_err());
    assert!(lock.path().ends_with("other.lock"));
}

#[test]
fn duplicate_or_missing_episodes_are_refused_by_the_sequence_check() {
    let ok: Vec<_> = (0..3).map(record).collect();
    check_episode_sequence(&ok).unwrap();
    for bad in [vec![0, 1, 1, 2], vec![0, 2], vec![1], vec![0, 1, 0]] {
        let records: Vec<_> = bad.iter().map(|&e| record(e)).collect();
        assert!(
            matches!(
                check_episode_sequence(&records),
                Err(Error::InvalidState { .. })
            ),
            "{bad:?}"
        );
    }
}

#[test]
fn whole_files_are_replaced_atomically_and_reads_are_bounded() {
    let dir = temp_dir("atomic");
    let path = dir.join("model.json");
    write_atomic(&path, b"old").unwrap();
    write_atomic(&path, b"new content").unwrap();
    assert_eq!(std::fs::read_to_string(&path).unwrap(), "new content");
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(leftovers, vec!["model.json".to_string()]);
    // A failed write leaves the old file and no temp file.
    assert!(write_atomic(dir.join("missing").join("x.json"), b"x").is_err());
    assert_eq!(std::fs::read_to_string(&path).unwrap(), "new content");
    assert_eq!(read_bounded(&path, 11).unwrap(), "new content");
    assert!(matches!(
        read_bounded(&path, 10),
        Err(Error::InvalidParameter { .. })
    ));
    assert!(check_writable(&dir, 4096).is_ok());
    assert!(check_writable(dir.join("missing"), 16).is_err());
}
