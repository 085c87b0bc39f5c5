//! Unit tests of the rectified-Gaussian moments' branches (the quadrature checks are in
//! tests/nn/rectified.rs).

use super::*;

#[test]
fn branches_agree_at_the_series_switch() {
    let u = U_SERIES - 1e-9;
    let r = mills_chebyshev(u);
    let (g, h) = (1.0 - u * r, r - u * (1.0 - u * r));
    let b = mills_series(u);
    assert!((r / b.0 - 1.0).abs() < 1e-14, "R {r} {b:?}");
    assert!((g / b.1 - 1.0).abs() < 1e-12, "g {g} {b:?}");
    assert!((h / b.2 - 1.0).abs() < 1e-10, "h {h} {b:?}");
    // And the moments themselves on both sides of the switch.
    let (lo, hi) = (
        rectified_moments(-(U_SERIES - 1e-12), 1.0),
        rectified_moments(-(U_SERIES + 1e-12), 1.0),
    );
    assert!((lo.mean / hi.mean - 1.0).abs() < 1e-9 && (lo.var / hi.var - 1.0).abs() < 1e-9);
}

#[test]
fn fast_exp_matches_std() {
    let mut worst: f64 = 0.0;
    for i in 0..=200_000 {
        let x = -745.0 * i as f64 / 200_000.0;
        let (a, b) = (exp_nonpositive(x), x.exp());
        if b >= f64::MIN_POSITIVE {
            worst = worst.max(((a - b) / b).abs());
        } else {
            assert!(
                (a - b).abs() <= 2.0 * 4.9e-324,
                "subnormal exp({x}): {a:e} vs {b:e}"
            );
        }
    }
    assert!(worst < 5e-16, "worst relative error {worst:e}");
}

#[test]
fn mills_chebyshev_matches_the_series_and_erfc() {
    // Against the asymptotic series near the top of the range ...
    for u in [9.0, 9.5, 10.0] {
        let (a, b) = (mills_chebyshev(u), mills_series(u).0);
        assert!((a / b - 1.0).abs() < 2e-15, "R({u}): {a} vs {b}");
    }
    // ... and R(0) = √(π/2) exactly.
    assert!((mills_chebyshev(0.0) / 1.253_314_137_315_500_3 - 1.0).abs() < 1e-15);
}

#[test]
fn batch_is_bit_identical_to_scalar_calls() {
    let mu: Vec<f64> = (0..997).map(|i| (i as f64 * 0.37).sin() * 15.0).collect();
    let s: Vec<f64> = (0..997)
        .map(|i| {
            if i % 13 == 0 {
                0.0
            } else {
                ((i as f64 * 0.11).cos() + 1.1).powi(4)
            }
        })
        .collect();
    let mut out = MomentColumns::default();
    rectified_moments_batch(&mu, &s, &mut out);
    for i in 0..mu.len() {
        let m = rectified_moments(mu[i], s[i]);
        let got = [
            out.mean[i],
            out.var[i],
            out.dmean_dmu[i],
            out.dmean_ds[i],
            out.dvar_dmu[i],
            out.dvar_ds[i],
        ];
        let want = m.to_array();
        assert_eq!(
            got.map(f64::to_bits),
            want.map(f64::to_bits),
            "unit {i}: ({}, {})",
            mu[i],
            s[i]
        );
    }
}

#[test]
fn zero_variance_is_relu() {
    for mu in [-2.0, -1e-300, 0.0, 1e-300, 3.0] {
        let m = rectified_moments(mu, 0.0);
        assert_eq!(m.mean, mu.max(0.0));
        assert_eq!(m.var, 0.0);
    }
}
