//! Study statistics against independent references: SciPy's paired t and exact Wilcoxon
//! tests (scipy 1.x, `scipy.stats.ttest_rel`, `scipy.stats.wilcoxon(method="exact")`),
//! a brute-force enumeration of the signed-rank null distribution with ties, and the
//! normal-theory interval for a large sample.

use nnddp_lab::stats::{bootstrap_mean_ci, mean_std, paired_comparison, zero_share};
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};

use crate::rng;

const A: [f64; 10] = [-1.2, -0.4, -2.5, 0.1, -0.9, -1.7, -0.3, -3.1, -0.8, -1.1];
const B: [f64; 10] = [
    -2.0, -0.93, -2.37, -1.3, -1.02, -2.9, -0.06, -3.67, -1.94, -1.16,
];

#[test]
fn paired_tests_match_scipy() {
    let c = paired_comparison(&A, &B).unwrap();
    assert_eq!(c.n, 10);
    // ttest_rel(A, B): statistic 2.9519898038880577, p 0.016168566579749074.
    assert!((c.t - 2.951_989_803_888_057_7).abs() < 1e-12, "{}", c.t);
    assert!(
        (c.t_p - 0.016_168_566_579_749_074).abs() < 1e-10,
        "{}",
        c.t_p
    );
    // wilcoxon(A, B, method="exact"): min(W+, W−) = 7, p = 38/1024.
    assert_eq!(c.wilcoxon_w, 48.0, "W+ = 55 − 7");
    assert!(
        (c.wilcoxon_p - 0.037_109_375).abs() < 1e-15,
        "{}",
        c.wilcoxon_p
    );
    // d_z = mean(d)/sd(d) = 0.933501140988004.
    assert!((c.effect_size - 0.933_501_140_988_004).abs() < 1e-12);
    // Swapping the arms flips the signs and keeps the p-values.
    let r = paired_comparison(&B, &A).unwrap();
    assert_eq!((r.t, r.t_p), (-c.t, c.t_p));
    assert_eq!((r.wilcoxon_w, r.wilcoxon_p), (7.0, c.wilcoxon_p));
}

/// Two-sided p of the signed-rank statistic by enumerating all sign patterns.
fn brute_force_wilcoxon(d: &[f64]) -> f64 {
    let nz: Vec<f64> = d.iter().copied().filter(|v| *v != 0.0).collect();
    let m = nz.len();
    let rank = |i: usize| {
        let a = nz[i].abs();
        let below = nz.iter().filter(|v| v.abs() < a).count() as f64;
        let equal = nz.iter().filter(|v| v.abs() == a).count() as f64;
        below + (equal + 1.0) / 2.0
    };
    let ranks: Vec<f64> = (0..m).map(rank).collect();
    let total: f64 = ranks.iter().sum();
    let observed: f64 = (0..m).filter(|&i| nz[i] > 0.0).map(|i| ranks[i]).sum();
    let far = (observed - total / 2.0).abs();
    let hits = (0..1u32 << m)
        .filter(|mask| {
            let w: f64 = (0..m)
                .filter(|i| mask >> i & 1 == 1)
                .map(|i| ranks[i])
                .sum();
            (w - total / 2.0).abs() >= far - 1e-9
        })
        .count();
    hits as f64 / (1u64 << m) as f64
}

#[test]
fn the_signed_rank_test_is_exact_with_ties_and_zeros() {
    let mut r = rng(5);
    for case in 0..20 {
        // Differences on a coarse grid: ties and zeros are common.
        let d: Vec<f64> = (0..9)
            .map(|_| (r.random_range(-4..=4) as f64) * 0.5)
            .collect();
        let zeros = vec![0.0; d.len()];
        let c = paired_comparison(&d, &zeros).unwrap();
        if d.iter().all(|v| *v == 0.0) {
            assert_eq!(c.wilcoxon_p, 1.0);
            continue;
        }
        let p = brute_force_wilcoxon(&d);
        assert!((c.wilcoxon_p - p).abs() < 1e-12, "case {case}: {d:?}");
    }
    let same = paired_comparison(&A, &A).unwrap();
    assert_eq!(
        (same.t_p, same.wilcoxon_p, same.effect_size),
        (1.0, 1.0, 0.0)
    );
}

#[test]
fn the_bootstrap_interval_matches_normal_theory_for_a_large_sample() {
    let mut r = rng(11);
    let x: Vec<f64> = (0..400)
        .map(|_| 2.0 + <StandardNormal as Distribution<f64>>::sample(&StandardNormal, &mut r))
        .collect();
    let ci = bootstrap_mean_ci(&x, 0.95, 4000, 3).unwrap();
    let (m, s) = mean_std(&x).unwrap();
    let half = 1.96 * s / 20.0;
    assert!((ci.mean - m).abs() < 1e-12);
    assert!(ci.lower < m && m < ci.upper);
    let (lo, hi) = (m - ci.lower, ci.upper - m);
    assert!(
        (lo / half - 1.0).abs() < 0.15 && (hi / half - 1.0).abs() < 0.15,
        "{ci:?} vs ±{half}"
    );
    assert_eq!(ci, bootstrap_mean_ci(&x, 0.95, 4000, 3).unwrap(), "seeded");
}

#[test]
fn bad_samples_give_typed_errors() {
    use nnddp::Error;
    assert!(matches!(mean_std(&[]), Err(Error::InvalidParameter { .. })));
    assert!(matches!(
        paired_comparison(&A, &B[..9]),
        Err(Error::DimensionMismatch { .. })
    ));
    assert!(matches!(
        paired_comparison(&[1.0, f64::NAN], &[0.0, 0.0]),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        bootstrap_mean_ci(&[1.0], 0.95, 1000, 0),
        Err(Error::InvalidParameter { .. })
    ));
    assert!(matches!(
        bootstrap_mean_ci(&A, 1.5, 1000, 0),
        Err(Error::InvalidParameter { .. })
    ));
    assert_eq!(zero_share(&[0.0, 1.0, 0.0, 2.0]), 0.5);
}

/// Holm's step-down adjustment against statsmodels 0.14 (`multipletests(p, method="holm")`).
#[test]
fn holm_adjusts_as_statsmodels_does() {
    use nnddp_lab::stats::holm_adjust;
    let adjusted = holm_adjust(&[0.01, 0.04, 0.03, 0.005, 0.2]).unwrap();
    let expected = [0.04, 0.09, 0.09, 0.025, 0.2];
    for (a, e) in adjusted.iter().zip(expected) {
        assert!((a - e).abs() < 1e-15, "{adjusted:?}");
    }
    assert_eq!(holm_adjust(&[0.7]).unwrap(), vec![0.7]);
    assert_eq!(
        holm_adjust(&[0.6, 0.6]).unwrap(),
        vec![1.0, 1.0],
        "capped at 1"
    );
    assert!(holm_adjust(&[]).is_err());
    assert!(holm_adjust(&[0.1, 1.5]).is_err());
    assert!(holm_adjust(&[f64::NAN]).is_err());
}

/// The paired TOST against statsmodels 0.14 (`ttost_paired(a, b, -0.05, 0.05)`) and the 90 %
/// interval against scipy's t quantile.
#[test]
fn paired_tost_matches_statsmodels() {
    use nnddp_lab::stats::paired_tost;
    let a = [
        -0.0021, -0.0011, -0.0001, -0.30, -0.0001, -0.0001, 0.0, -0.0001, -0.0016, -0.05,
    ];
    let b = [
        -0.0006, -0.09, -0.0005, -0.0051, -0.0005, -0.0006, -0.0006, -0.0001, -0.0046, -0.0022,
    ];
    let e = paired_tost(&a, &b, 0.05).unwrap();
    assert_eq!(e.n, 10);
    assert!((e.p - 0.22619817552603072).abs() < 1e-10, "{e:?}");
    assert!((e.ci90.0 + 0.08329603033789776).abs() < 1e-10, "{e:?}");
    assert!((e.ci90.1 - 0.03321603033789776).abs() < 1e-10, "{e:?}");
    // A wider margin shows equivalence; identical arms are equivalent for any margin.
    assert!(paired_tost(&a, &b, 0.5).unwrap().p < 0.05);
    assert_eq!(paired_tost(&a, &a, 1e-6).unwrap().p, 0.0);
    // A constant shift outside the margin is certainly not equivalent.
    let shifted: Vec<f64> = a.iter().map(|v| v + 1.0).collect();
    assert_eq!(paired_tost(&shifted, &a, 0.5).unwrap().p, 1.0);
    assert!(paired_tost(&a, &b[..9], 0.05).is_err());
    assert!(paired_tost(&a, &b, 0.0).is_err());
    assert!(paired_tost(&[1.0], &[1.0], 0.1).is_err());
}
