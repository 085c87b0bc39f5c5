//! Rectified-Gaussian moments against quadrature and finite differences.

use nnddp::rectified::{erelu, rectified_moments, vrelu};

use crate::support::relu_moments_by_quadrature;

const SIGMAS: [f64; 6] = [1e-12, 1e-6, 1e-2, 1.0, 1e3, 1e6];

fn t_grid() -> Vec<f64> {
    let mut ts: Vec<f64> = (-80..=80).map(|k| k as f64 * 0.5).collect();
    ts.extend([
        -37.3, -12.7, -10.0, -9.999, -4.0, -1e-3, 1e-3, 4.0, 9.999, 10.0, 12.7, 37.3,
    ]);
    ts
}

fn check(name: &str, got: f64, want: f64, mu: f64, s: f64, worst: &mut f64) {
    assert!(got.is_finite(), "{name}({mu:e}, {s:e}) = {got}");
    if want.abs() > 1e-300 {
        let rel = ((got - want) / want).abs();
        *worst = worst.max(rel);
        assert!(
            rel < 1e-8,
            "{name}({mu:e}, {s:e}): {got:e} vs quadrature {want:e} (rel {rel:e})"
        );
    }
}

#[test]
fn moments_match_quadrature_over_the_whole_range() {
    let mut worst = [0.0f64; 4];
    for &sigma in &SIGMAS {
        for &t in &t_grid() {
            let (mu, s) = (t * sigma, sigma * sigma);
            let m = rectified_moments(mu, s);
            let (e, v, de_dmu, de_ds) = relu_moments_by_quadrature(mu, s);
            check("Erelu", m.mean, e, mu, s, &mut worst[0]);
            check("Vrelu", m.var, v, mu, s, &mut worst[1]);
            check("dErelu/dmu", m.dmean_dmu, de_dmu, mu, s, &mut worst[2]);
            check("dErelu/ds", m.dmean_ds, de_ds, mu, s, &mut worst[3]);
            assert!(m.var >= 0.0);
        }
    }
    println!("worst relative errors (Erelu, Vrelu, dE/dmu, dE/ds): {worst:?}");
}

#[test]
fn variance_derivatives_match_finite_differences() {
    for &t in &[-30.0, -9.0, -3.0, -0.5, 0.0, 0.7, 3.0, 11.0, 30.0] {
        let (mu, s) = (t * 0.8, 0.64);
        let m = rectified_moments(mu, s);
        let (hm, hs) = (1e-6 * 0.8, 1e-6 * 0.64);
        let fd_mu = (vrelu(mu + hm, s) - vrelu(mu - hm, s)) / (2.0 * hm);
        let fd_s = (vrelu(mu, s + hs) - vrelu(mu, s - hs)) / (2.0 * hs);
        let fd_e_s = (erelu(mu, s + hs) - erelu(mu, s - hs)) / (2.0 * hs);
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * (1.0 + b.abs());
        assert!(
            close(m.dvar_dmu, fd_mu),
            "dV/dmu at t={t}: {} vs {fd_mu}",
            m.dvar_dmu
        );
        assert!(
            close(m.dvar_ds, fd_s),
            "dV/ds at t={t}: {} vs {fd_s}",
            m.dvar_ds
        );
        assert!(
            close(m.dmean_ds, fd_e_s),
            "dE/ds at t={t}: {} vs {fd_e_s}",
            m.dmean_ds
        );
    }
}

#[test]
fn no_jumps_along_a_fine_scan() {
    // With σ = 1: E'' = φ(t) ≤ 0.4, so |E(t+δ) − E(t) − Φ(t) δ| ≤ 0.2 δ²; |Φ'| ≤ 0.4 and
    // |V'| = 2E(1 − Φ) ≤ 1. A cut-off between branches would break these bounds.
    let delta = 1e-3;
    for k in -45_000..45_000 {
        let t = k as f64 * delta;
        let (a, b) = (rectified_moments(t, 1.0), rectified_moments(t + delta, 1.0));
        let taylor = (b.mean - a.mean - a.dmean_dmu * delta).abs();
        assert!(
            taylor <= 0.2 * delta * delta + 1e-15 * (1.0 + t.abs()),
            "Erelu jumps near t = {t}: {taylor:e}"
        );
        assert!(
            (b.dmean_dmu - a.dmean_dmu).abs() <= 0.4 * delta + 1e-15,
            "Phi jumps near t = {t}"
        );
        assert!(
            (b.var - a.var).abs() <= delta + 1e-15,
            "Vrelu jumps near t = {t}"
        );
    }
}

#[test]
fn extremes_never_give_nan_or_negative_variance() {
    for &mu in &[-1e300, -1e10, -1.0, -1e-300, 0.0, 1e-300, 1.0, 1e10, 1e300] {
        for &s in &[0.0, 1e-300, 1e-24, 1e-6, 1.0, 1e12, 1e300] {
            let m = rectified_moments(mu, s);
            for v in [
                m.mean,
                m.var,
                m.dmean_dmu,
                m.dmean_ds,
                m.dvar_dmu,
                m.dvar_ds,
            ] {
                assert!(v.is_finite(), "non-finite moment at ({mu:e}, {s:e}): {m:?}");
            }
            assert!(m.var >= 0.0 && m.mean >= 0.0);
            assert!((0.0..=1.0).contains(&m.dmean_dmu));
        }
    }
}

#[test]
fn values_batch_equals_the_moments_batch_bit_for_bit() {
    use nnddp::rectified::{MomentColumns, rectified_moments_batch, rectified_values_batch};
    // Every range: the core, the series tails, saturation and s = 0.
    let mu: Vec<f64> = (0..400).map(|i| (i as f64 - 200.0) * 0.37).collect();
    let s: Vec<f64> = (0..400)
        .map(|i| [0.0, 1e-6, 0.3, 4.0, 50.0][i % 5])
        .collect();
    let mut all = MomentColumns::default();
    rectified_moments_batch(&mu, &s, &mut all);
    let (mut mean, mut var) = (Vec::new(), Vec::new());
    rectified_values_batch(&mu, &s, &mut mean, &mut var);
    assert_eq!(mean, all.mean);
    assert_eq!(var, all.var);
}
