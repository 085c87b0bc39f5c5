//! Unit tests of the rectified-Gaussian moments' branches (the quadrature checks are in
//! tests/nn/rectified.rs).

use super::*;

#[test]
fn branches_agree_at_the_series_switch() {
    let u = U_SERIES - 1e-9;
    let r = mills_polynomial(1.0 / (1.0 + 0.25 * u));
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
fn fast_exp_of_the_normal_range_matches_std() {
    let mut worst: f64 = 0.0;
    for i in 0..=200_000 {
        let x = -700.0 * i as f64 / 200_000.0;
        let (a, b) = (exp_normal(x), x.exp());
        assert_eq!(a, exp_nonpositive(x), "the two scalings differ at {x}");
        worst = worst.max(((a - b) / b).abs());
    }
    assert!(worst < 5e-16, "worst relative error {worst:e}");
}

/// `R(u) = √(π/2) e^{u²/2} erfc(u/√2)` in 40-digit arithmetic (mpmath), rounded to `f64`.
const MILLS_REFERENCE: [(f64, f64); 14] = [
    (0.0, 1.2533141373155003),
    (0.25, 1.0378245758537268),
    (0.5, 0.8763644564536923),
    (1.0, 0.6556795424187984),
    (1.5, 0.5158156382179634),
    (2.0, 0.4213692292880545),
    (3.0, 0.3045902987101033),
    (4.0, 0.23665238291356067),
    (5.0, 0.19280810471531576),
    (6.0, 0.16237766089686745),
    (7.0, 0.14010418345305023),
    (8.0, 0.1231319632579323),
    (9.0, 0.10978728257830829),
    (9.75, 0.1015175685681028),
];

#[test]
fn mills_polynomial_matches_the_reference_and_the_series() {
    for (u, want) in MILLS_REFERENCE {
        let got = mills_polynomial(1.0 / (1.0 + 0.25 * u));
        assert!((got / want - 1.0).abs() < 1e-15, "R({u}): {got} vs {want}");
    }
    // Against the asymptotic series near the top of the range.
    for u in [9.0, 9.5, 10.0] {
        let (a, b) = (mills_polynomial(1.0 / (1.0 + 0.25 * u)), mills_series(u).0);
        assert!((a / b - 1.0).abs() < 2e-15, "R({u}): {a} vs {b}");
    }
}

#[test]
fn extreme_variances_in_the_core_range_are_rescaled_exactly() {
    // (μ, s) and (2^k μ, 4^k s) have moments in exact proportion, as long as the scaled
    // ones stay normal numbers (Vrelu(−9.5σ, σ²) ≈ 2^-75 σ², so σ = 2^-505 underflows).
    for t in [-9.5, -2.0, -1e-3, 0.0, 0.7, 9.5] {
        let base = rectified_moments(t, 1.0);
        let ks: &[i32] = if t < -2.0 {
            &[-470, 470, 505]
        } else {
            &[-505, -470, 470, 505]
        };
        for &k in ks {
            let c = 2f64.powi(k);
            let m = rectified_moments(t * c, c * c);
            let scaled = [
                m.mean / c,
                m.var / c / c,
                m.dmean_dmu,
                m.dmean_ds * c,
                m.dvar_dmu / c,
                m.dvar_ds,
            ];
            for (got, want) in scaled.iter().zip(base.to_array()) {
                assert!(
                    (got - want).abs() <= 1e-15 * want.abs(),
                    "t {t}, c 2^{k}: {scaled:?} vs {base:?}"
                );
            }
        }
    }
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
