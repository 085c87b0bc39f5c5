//! The moments of one clipped Gaussian output and their derivatives (the parent module's
//! formulas).

use super::normal_at;
use crate::rectified::normal_upper_tail;

/// `z = clamp(y, l, h)` for `y ~ N(m, s)`: its moments and their partial derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ClipMoments {
    /// `E[z]`.
    pub mean: f64,
    /// `var[z]`, at least `P² s`.
    pub var: f64,
    /// `P`, the mass inside `(l, h)`; also `∂E[z]/∂m`.
    pub inside: f64,
    /// `∂E[z]/∂s`.
    pub dmean_ds: f64,
    /// `∂var[z]/∂m`.
    pub dvar_dm: f64,
    /// `∂var[z]/∂s`.
    pub dvar_ds: f64,
    /// `∂P/∂m`.
    pub dinside_dm: f64,
    /// `∂P/∂s`.
    pub dinside_ds: f64,
}

impl ClipMoments {
    /// An unbounded output: `z = y`.
    pub fn unbounded(m: f64, s: f64) -> Self {
        ClipMoments {
            mean: m,
            var: s,
            inside: 1.0,
            dmean_ds: 0.0,
            dvar_dm: 0.0,
            dvar_ds: 1.0,
            dinside_dm: 0.0,
            dinside_ds: 0.0,
        }
    }

    /// A deterministic output `y = m` (`s = 0`): `z = clamp(m, l, h)`; the derivatives are
    /// the one-sided limits as `s → 0` away from the bounds.
    fn point(m: f64, l: f64, h: f64) -> Self {
        let inside = if l < m && m < h { 1.0 } else { 0.0 };
        ClipMoments {
            mean: m.clamp(l, h),
            var: 0.0,
            inside,
            dmean_ds: 0.0,
            dvar_dm: 0.0,
            dvar_ds: inside,
            dinside_dm: 0.0,
            dinside_ds: 0.0,
        }
    }
}

/// `x · f` with `x · 0 = 0` for an infinite `x` (a bound at infinity has no mass).
fn times(x: f64, f: f64) -> f64 {
    if f == 0.0 { 0.0 } else { x * f }
}

/// The moments of `clamp(y, l, h)`, `y ~ N(m, s)`, `s ≥ 0`, `l < h`.
pub(crate) fn clip_moments(m: f64, s: f64, l: f64, h: f64) -> ClipMoments {
    if s == 0.0 {
        return ClipMoments::point(m, l, h);
    }
    let sigma = s.sqrt();
    let (alpha, beta) = ((l - m) / sigma, (h - m) / sigma);
    let (below, pdf_a) = normal_at(alpha);
    let above = if beta.is_infinite() {
        0.0
    } else {
        normal_upper_tail(beta)
    };
    let pdf_b = normal_at(beta).1;
    // The mass inside, without cancellation when it is small.
    let inside = if beta < 0.0 {
        normal_upper_tail(-beta) - below
    } else if alpha > 0.0 {
        normal_upper_tail(alpha) - above
    } else {
        1.0 - below - above
    }
    .max(0.0);
    let c = m.clamp(l, h);
    let (lc, hc, mc) = (l - c, h - c, m - c);
    let dpdf = pdf_a - pdf_b;
    let shifted = times(lc, below) + times(hc, above) + mc * inside + sigma * dpdf;
    let second = times(lc * lc, below)
        + times(hc * hc, above)
        + (mc * mc + s) * inside
        + 2.0 * mc * sigma * dpdf
        + s * (times(alpha, pdf_a) - times(beta, pdf_b));
    let mean = c + shifted;
    let var = (second - shifted * shifted).max(inside * inside * s);
    ClipMoments {
        mean,
        var,
        inside,
        dmean_ds: dpdf / (2.0 * sigma),
        dvar_dm: 2.0 * sigma * dpdf + 2.0 * inside * (m - mean),
        dvar_ds: inside + (times(l - mean, pdf_a) - times(h - mean, pdf_b)) / sigma,
        dinside_dm: dpdf / sigma,
        dinside_ds: (times(alpha, pdf_a) - times(beta, pdf_b)) / (2.0 * s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `E[f(y)]` for `y ~ N(m, s)` by Simpson's rule over `±12σ`, split at `l` and `h` so
    /// that `f` is smooth on every piece.
    fn quadrature(m: f64, s: f64, (l, h): (f64, f64), f: impl Fn(f64) -> f64) -> f64 {
        let sigma = s.sqrt();
        let (a, b) = (m - 12.0 * sigma, m + 12.0 * sigma);
        let mut cuts = vec![a];
        cuts.extend([l, h].into_iter().filter(|c| *c > a && *c < b));
        cuts.push(b);
        let pdf = |y: f64| {
            (-0.5 * ((y - m) / sigma).powi(2)).exp() / (sigma * (2.0 * std::f64::consts::PI).sqrt())
        };
        let n = 20_000;
        cuts.windows(2)
            .map(|w| {
                let dx = (w[1] - w[0]) / n as f64;
                let g = |k: usize| {
                    let y = (w[0] + k as f64 * dx).clamp(w[0], w[1]);
                    // The midpoint of the piece decides which side of a cut it is on.
                    let side = 0.5 * (w[0] + w[1]);
                    let y_in = if k == 0 || k == n {
                        side + (y - side) * (1.0 - 1e-12)
                    } else {
                        y
                    };
                    f(y_in) * pdf(y)
                };
                (0..=n)
                    .map(|k| {
                        let w = if k == 0 || k == n {
                            1.0
                        } else if k % 2 == 1 {
                            4.0
                        } else {
                            2.0
                        };
                        w * g(k)
                    })
                    .sum::<f64>()
                    * dx
                    / 3.0
            })
            .sum()
    }

    const CASES: [(f64, f64, f64, f64); 7] = [
        (0.3, 0.04, 0.0, f64::INFINITY),
        (-0.2, 0.09, 0.0, f64::INFINITY),
        (0.1, 1.0, -0.5, 0.7),
        (2.0, 0.25, f64::NEG_INFINITY, 1.0),
        (-3.0, 0.5, 0.0, f64::INFINITY),
        (0.5, 1e-6, 0.0, 1.0),
        (5.0, 4.0, 0.0, 10.0),
    ];

    #[test]
    fn moments_match_quadrature() {
        for (m, s, l, h) in CASES {
            let c = clip_moments(m, s, l, h);
            let mean = quadrature(m, s, (l, h), |y| y.clamp(l, h));
            let second = quadrature(m, s, (l, h), |y| (y.clamp(l, h) - mean).powi(2));
            let inside = quadrature(m, s, (l, h), |y| if l < y && y < h { 1.0 } else { 0.0 });
            let scale = s.sqrt();
            assert!(
                (c.mean - mean).abs() < 1e-7 * scale,
                "mean {m} {s} {l} {h}: {} {mean}",
                c.mean
            );
            assert!(
                (c.var - second).abs() < 1e-6 * s,
                "var {m} {s} {l} {h}: {} {second}",
                c.var
            );
            assert!((c.inside - inside).abs() < 1e-6, "inside {m} {s} {l} {h}");
        }
    }

    #[test]
    fn derivatives_match_central_differences() {
        for (m, s, l, h) in CASES {
            let c = clip_moments(m, s, l, h);
            let (dm, ds) = (1e-6 * s.sqrt(), 1e-6 * s);
            let (mp, mm) = (clip_moments(m + dm, s, l, h), clip_moments(m - dm, s, l, h));
            let (sp, sm) = (clip_moments(m, s + ds, l, h), clip_moments(m, s - ds, l, h));
            let d = |a: f64, b: f64, step: f64| (a - b) / (2.0 * step);
            let close = |analytic: f64, numeric: f64, what: &str| {
                let tol = 1e-5 * (1.0 + numeric.abs().max(analytic.abs()));
                assert!(
                    (analytic - numeric).abs() < tol,
                    "{what} at {m} {s} {l} {h}: {analytic} vs {numeric}"
                );
            };
            close(c.inside, d(mp.mean, mm.mean, dm), "dE/dm");
            close(c.dmean_ds * s, d(sp.mean, sm.mean, ds) * s, "dE/ds");
            close(c.dvar_dm, d(mp.var, mm.var, dm), "dvar/dm");
            close(c.dvar_ds, d(sp.var, sm.var, ds), "dvar/ds");
            close(
                c.dinside_dm * s.sqrt(),
                d(mp.inside, mm.inside, dm) * s.sqrt(),
                "dP/dm",
            );
            close(c.dinside_ds * s, d(sp.inside, sm.inside, ds) * s, "dP/ds");
        }
    }

    #[test]
    fn an_unbounded_output_and_a_point_pass_through() {
        let c = clip_moments(0.4, 0.0, 0.0, 1.0);
        assert_eq!((c.mean, c.var, c.inside), (0.4, 0.0, 1.0));
        let c = clip_moments(-0.4, 0.0, 0.0, 1.0);
        assert_eq!((c.mean, c.var, c.inside), (0.0, 0.0, 0.0));
        let c = clip_moments(0.4, 0.3, f64::NEG_INFINITY, f64::INFINITY);
        assert!((c.mean - 0.4).abs() < 1e-15 && (c.var - 0.3).abs() < 1e-15);
    }
}
