//! The study archive and the tables computed from it: the CSV round-trips bit for bit, its
//! pooled one-step figures equal the episode logs' model health, malformed files get
//! errors naming the line, the report's verdicts follow the pre-stated rule, and the
//! tables of RESULTS.md are what the committed archive gives.

use std::path::Path;

use nnddp::Error;
use nnddp::rl::{EpisodeRecord, PredictionRecord, model_health};
use nnddp_lab::archive::{ArchiveMeta, ArmArchive};
use nnddp_lab::report::{
    POURING, Pairing, ReportSpec, Verdict, arm_figures, family, render_blocks, significant,
};
use rand::RngExt;

use crate::one_record;
use crate::rng;

/// A 2-process episode: returns near `level`, `spill` particles, predictions off by
/// random amounts with std-dev 0.1.
fn episode(k: usize, level: f64, spill: f64, r: &mut impl rand::Rng) -> EpisodeRecord {
    let mut e = one_record();
    e.episode = k;
    e.random = k < 3;
    e.total_reward = level + 0.01 * r.random_range(-1.0..1.0);
    e.outcome = vec![("spilled_particles".into(), spill), ("poured".into(), 0.3)];
    e.states = vec![
        vec![0.0],
        vec![0.2 + 0.1 * r.random_range(-3.0..3.0), 1.0],
        vec![0.5],
    ];
    e.actions = vec![vec![0.1], vec![0.2]];
    e.predictions = vec![
        Some(PredictionRecord {
            mean: vec![0.2, 1.0 + 0.1 * r.random_range(-3.0..3.0)],
            variance: vec![0.01, 0.01],
            noise_scale: 1.0,
            epistemic_variance: None,
        }),
        if k < 3 {
            None
        } else {
            Some(PredictionRecord {
                mean: vec![0.5 + 0.05 * r.random_range(-3.0..3.0)],
                variance: vec![0.0025],
                noise_scale: 1.0,
                epistemic_variance: None,
            })
        },
    ];
    e
}

/// An arm of `trials` trials × 30 episodes whose late return is `level(k)` for trial `k`.
fn arm(label: &str, trials: &[usize], level: &dyn Fn(usize) -> f64, seed: u64) -> ArmArchive {
    let mut r = rng(seed);
    let logged: Vec<(usize, Vec<EpisodeRecord>)> = trials
        .iter()
        .map(|&k| {
            let spill = if k % 3 == 0 { 1.0 } else { 0.0 };
            (
                k,
                (0..30)
                    .map(|i| episode(i, level(k), spill, &mut r))
                    .collect(),
            )
        })
        .collect();
    let meta = ArchiveMeta {
        label: label.into(),
        seed: 1000,
        command: "test".into(),
        commit: "abc".into(),
        builds: Vec::new(),
    };
    ArmArchive::from_trials(meta, &["spilled_particles", "poured"], &logged).unwrap()
}

#[test]
fn the_archive_round_trips_bit_for_bit() {
    let a = arm(
        "A, with a comma-free label",
        &[0, 1, 2, 5],
        &|k| -0.1 * k as f64,
        1,
    );
    let text = a.to_csv().unwrap();
    let back = ArmArchive::from_csv(&text).unwrap();
    assert_eq!(back, a);
    assert_eq!(back.to_csv().unwrap(), text);
    let dir = std::env::temp_dir().join(format!("nnddp-archive-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    a.write(dir.join("a.csv")).unwrap();
    assert_eq!(ArmArchive::read(dir.join("a.csv")).unwrap(), a);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn pooled_checks_equal_the_logs_model_health() {
    let mut r = rng(2);
    let records: Vec<EpisodeRecord> = (0..40).map(|i| episode(i, -1.0, 0.0, &mut r)).collect();
    let meta = ArchiveMeta {
        label: "x".into(),
        seed: 0,
        command: String::new(),
        commit: String::new(),
        builds: Vec::new(),
    };
    let a = ArmArchive::from_trials(meta, &["poured"], &[(0, records.clone())]).unwrap();
    let pooled = a.health(20);
    let logs = model_health(&records[20..]);
    for (n, (rms, coverage)) in pooled.iter().enumerate() {
        assert_eq!(*coverage, logs[n].coverage_2sigma, "process {n}");
        let mean_square = logs[n].rms.iter().map(|v| v * v).sum::<f64>() / logs[n].rms.len() as f64;
        assert!(
            (rms - mean_square.sqrt()).abs() < 1e-12,
            "process {n}: {rms}"
        );
    }
    // Some checks fall outside ±2σ (errors up to 3σ), so the coverage is a real count.
    assert!(pooled[0].1 < 1.0 && pooled[0].1 > 0.5, "{:?}", pooled);
}

#[test]
fn malformed_archives_name_the_line() {
    let text = arm("A", &[0, 1], &|_| -1.0, 3).to_csv().unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let with = |i: usize, line: &str| {
        let mut l = lines.clone();
        l[i] = line;
        l.join("\n")
    };
    let cases = [
        (with(0, "trial,episode"), "line 1"),
        (with(1, "trial,episode,random,score"), "line 2"),
        (with(3, "0,1,0,abc,0,0.3,0,0,2,0,0,0"), "line 4"),
        (with(3, "0,1,2,-1,0,0.3,0,0,2,0,0,0"), "line 4"),
        (with(3, "0,1,0,-1,0,0.3,0.1,3,2,0,0,0"), "line 4"),
        (with(3, "0,1,0,-1,0"), "line 4"),
        (with(3, "0,7,0,-1,0,0.3,0,0,2,0,0,0"), "line 4"),
        (with(33, "0,0,1,-1,0,0.3,0,0,0,0,0,0"), "line 34"),
    ];
    for (bad, line) in cases {
        match ArmArchive::from_csv(&bad) {
            Err(Error::Serialization(m)) => assert!(m.starts_with(line), "{line}: {m}"),
            other => panic!("{line}: {other:?}"),
        }
    }
    assert!(
        ArmArchive::from_csv(&lines[..2].join("\n")).is_err(),
        "no episodes"
    );
    let missing = ArmArchive::read("/nonexistent/arm.csv").unwrap_err();
    assert!(matches!(missing, Error::Io(_)), "{missing}");
}

const SPEC: ReportSpec<'static> = POURING;

#[test]
fn verdicts_follow_the_pre_stated_rule() {
    let trials: Vec<usize> = (0..12).collect();
    // B is worse than A by 0.2 in every trial (noise 0.01): a difference.
    let a = arm_figures(&arm("A", &trials, &|_| -0.1, 4), &SPEC).unwrap();
    let b = arm_figures(&arm("B", &trials, &|_| -0.3, 5), &SPEC).unwrap();
    // C equals A within noise much smaller than the margin: equivalent.
    let c = arm_figures(&arm("C", &trials, &|_| -0.1, 6), &SPEC).unwrap();
    // D differs from A by ±1 trial by trial: neither.
    let d = arm_figures(
        &arm("D", &trials, &|k| if k % 2 == 0 { 0.9 } else { -1.1 }, 7),
        &SPEC,
    )
    .unwrap();
    let tests = family(&[(&a, &b), (&a, &c), (&a, &d)], &SPEC, Pairing::All).unwrap();
    assert_eq!(tests.len(), 6);
    assert_eq!(tests[0].verdict, Verdict::FirstBetter);
    assert_eq!(tests[2].verdict, Verdict::Equivalent);
    assert_eq!(tests[4].verdict, Verdict::Inconclusive);
    // The spill is the same (trial-determined) in every arm: equivalent.
    assert_eq!(tests[1].verdict, Verdict::Equivalent);
    // Holm: the adjusted p is at least the raw one, and the smallest is multiplied by 6.
    let smallest = tests
        .iter()
        .min_by(|x, y| x.paired.wilcoxon_p.total_cmp(&y.paired.wilcoxon_p))
        .unwrap();
    assert_eq!(smallest.holm_p, (6.0 * smallest.paired.wilcoxon_p).min(1.0));
    assert!(tests.iter().all(|t| t.holm_p >= t.paired.wilcoxon_p));
    // Swapped, the better arm is the second.
    let swapped = family(&[(&b, &a)], &SPEC, Pairing::All).unwrap();
    assert_eq!(swapped[0].verdict, Verdict::SecondBetter);
}

#[test]
fn arms_with_fewer_trials_pair_on_the_common_ones() {
    let a = arm_figures(
        &arm("A", &(0..12).collect::<Vec<_>>(), &|k| -0.011 * k as f64, 8),
        &SPEC,
    )
    .unwrap();
    let b = arm_figures(
        &arm("B", &[2, 4, 6, 8, 10, 11], &|k| -0.011 * k as f64 - 0.5, 9),
        &SPEC,
    )
    .unwrap();
    let tests = family(&[(&a, &b)], &SPEC, Pairing::All).unwrap();
    assert_eq!(tests[0].paired.n, 6);
    assert!((tests[0].paired.mean_difference - 0.5).abs() < 0.01);
    assert_eq!(a.stuck, vec![5, 6, 7, 8, 9, 10, 11], "late return ≤ −0.05");
}

#[test]
fn blocks_are_recomputed_and_a_current_document_is_unchanged() {
    let dir = std::env::temp_dir().join(format!("nnddp-report-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("s")).unwrap();
    let trials: Vec<usize> = (0..6).collect();
    arm("A", &trials, &|_| -0.1, 10)
        .write(dir.join("s/a.csv"))
        .unwrap();
    arm("B", &trials, &|_| -0.4, 11)
        .write(dir.join("s/b.csv"))
        .unwrap();
    let stale = "# Results\n\n<!-- archive arms: s/a s/b -->\n| old |\n<!-- /archive -->\n\ntext\n<!-- archive family: s/a-s/b -->\n<!-- /archive -->\nend\n";
    let fresh = render_blocks(stale, &dir, &SPEC).unwrap();
    assert!(
        fresh.contains("| A | 6 | 0 (not seeds 1000, 1001, 1002, 1003, 1004, 1005) | −0."),
        "{fresh}"
    );
    assert!(fresh.contains("| A − B | return | 6 | 0."), "{fresh}");
    assert!(!fresh.contains("| old |"), "{fresh}");
    assert!(fresh.starts_with("# Results\n\n<!-- archive arms: s/a s/b -->\n| arm |"));
    assert!(fresh.ends_with("<!-- /archive -->\nend\n"));
    assert_eq!(render_blocks(&fresh, &dir, &SPEC).unwrap(), fresh);
    for bad in [
        "<!-- archive arms: s/a s/b -->\n",
        "<!-- archive arms: s/a s/b\n",
        "<!-- archive rows: s/a -->\n<!-- /archive -->",
        "<!-- archive family: s/a -->\n<!-- /archive -->",
        "<!-- archive arms: s/missing -->\n<!-- /archive -->",
    ] {
        assert!(render_blocks(bad, &dir, &SPEC).is_err(), "{bad}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn significant_digits() {
    assert_eq!(significant(-0.000678372, 3), "−0.000678");
    assert_eq!(significant(12.345, 3), "12.3");
    assert_eq!(significant(1234.5, 2), "1234");
    assert_eq!(significant(0.0, 3), "0");
    assert_eq!(significant(f64::NAN, 3), "–");
}

/// RESULTS.md's archive tables are what `results/archive/` gives (`pour_study --report
/// lab/RESULTS.md` rewrites them).
#[test]
fn the_results_tables_equal_the_archive() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let doc = std::fs::read_to_string(root.join("RESULTS.md")).unwrap();
    assert!(
        doc.contains("<!-- archive "),
        "RESULTS.md has archive tables"
    );
    let archive = root.join("results/archive");
    let rendered = render_blocks(&doc, &archive, &POURING).unwrap();
    let mut bytes = 0;
    for study in std::fs::read_dir(&archive).unwrap() {
        let study = study.unwrap().path();
        if study.is_dir() {
            for f in std::fs::read_dir(study).unwrap() {
                bytes += f.unwrap().metadata().unwrap().len();
            }
        }
    }
    assert!(
        bytes <= 20 << 20,
        "the archive is {bytes} bytes, over 20 MiB"
    );
    if rendered != doc {
        let first = doc
            .lines()
            .zip(rendered.lines())
            .position(|(a, b)| a != b)
            .unwrap_or(0);
        panic!(
            "RESULTS.md line {}: the committed table differs from the archive's:\n{}\n{}",
            first + 1,
            doc.lines().nth(first).unwrap_or(""),
            rendered.lines().nth(first).unwrap_or("")
        );
    }
}

/// An archived arm names the build that ran its trials (not a flag) and carries each
/// trial's setup beside it; a trial resumed by the same build records it once.
#[test]
fn a_merged_arm_records_its_build_and_its_trials_setups() {
    use nnddp_lab::pour::{ArchiveTarget, ModelChoice, StudyArgs, merge, run_trials, setups_path};
    use nnddp_lab::provenance::Build;
    let dir = std::env::temp_dir().join(format!("nnddp-provenance-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let args = StudyArgs {
        model: ModelChoice::Lwr,
        episodes: 2,
        seed: 7,
        quiet: true,
        ..StudyArgs::default()
    };
    run_trials(&dir, &args, &[0, 1], 2).unwrap();
    let longer = StudyArgs {
        episodes: 3,
        ..args.clone()
    };
    run_trials(&dir, &longer, &[0], 1).unwrap();
    let path = dir.join("archive").join("lwr.csv");
    let target = ArchiveTarget {
        path: path.clone(),
        label: Some("LWR".into()),
    };
    merge(&dir, &args, Some(&target), "test").unwrap();
    let archive = ArmArchive::read(&path).unwrap();
    let build = Build::current();
    assert_eq!(archive.meta.builds, vec![build.clone()]);
    assert_eq!(archive.meta.commit, build.label());
    assert_eq!(archive.meta.seed, 7);
    let setups: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(setups_path(&path)).unwrap()).unwrap();
    for k in [0u64, 1] {
        assert_eq!(setups[k.to_string()]["learner"]["seed"], 7 + k, "{setups}");
    }
    assert!(
        setups["0"]["model"].get("Lwr").is_some(),
        "{}",
        setups["0"]["model"]
    );
    let _ = std::fs::remove_dir_all(&dir);
}
