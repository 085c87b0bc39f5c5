//! A family of paired comparisons on the late return and the late failures, Holm-adjusted,
//! with the paired TOST and the pre-stated rule's verdict.

use std::fmt::Write as _;

use super::{ArmFigures, ReportSpec, p_value, significant};
use crate::stats::{Equivalence, PairedComparison, holm_adjust, paired_comparison, paired_tost};
use nnddp::Result;

/// A comparison's endpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Endpoint {
    /// The late return (higher is better).
    Return,
    /// The late failure count (lower is better).
    Failures,
}

/// What the design's rule concludes from a test.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The first arm is better.
    FirstBetter,
    /// The second arm is better.
    SecondBetter,
    /// Equivalent within the margin.
    Equivalent,
    /// The first arm is not worse than the second by the margin (a non-inferiority test).
    NotInferior,
    /// Neither a difference nor equivalence.
    Inconclusive,
}

impl Verdict {
    /// The verdict in a table for the comparison `a − b`; a sensitivity analysis says so.
    pub fn text(self, a: &str, b: &str, pairing: Pairing) -> String {
        let verdict = match self {
            Verdict::FirstBetter => format!("{a} better"),
            Verdict::SecondBetter => format!("{b} better"),
            Verdict::Equivalent => "equivalent".into(),
            Verdict::NotInferior => format!("{a} not inferior"),
            Verdict::Inconclusive => "inconclusive".into(),
        };
        match pairing {
            Pairing::All => verdict,
            Pairing::ExcludingStuck => format!("(sensitivity) {verdict}"),
        }
    }
}

/// One test of a family.
#[derive(Debug, Clone, PartialEq)]
pub struct FamilyTest {
    /// `a` of `a − b`.
    pub a: String,
    /// `b`.
    pub b: String,
    /// The endpoint.
    pub endpoint: Endpoint,
    /// Paired t and Wilcoxon tests of `a − b` on the trials both arms ran.
    pub paired: PairedComparison,
    /// The Wilcoxon p adjusted over the family (Holm).
    pub holm_p: f64,
    /// The paired TOST within the endpoint's margin.
    pub tost: Equivalence,
    /// The rule's verdict.
    pub verdict: Verdict,
}

/// An arm's per-trial late values of `endpoint`.
fn late_values(f: &ArmFigures, endpoint: Endpoint) -> &[f64] {
    match endpoint {
        Endpoint::Return => &f.summary.last_returns,
        Endpoint::Failures => &f.summary.last_failures,
    }
}

/// Which trials a comparison pairs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pairing {
    /// Every trial number both arms ran (the pre-stated tests).
    All,
    /// Only those at the optimum in both arms (a sensitivity analysis that decides nothing).
    ExcludingStuck,
}

/// The late values of `a` and `b` on the trial numbers both ran (and, by `pairing`, where
/// neither is stuck).
fn paired_values(
    a: &ArmFigures,
    b: &ArmFigures,
    endpoint: Endpoint,
    pairing: Pairing,
) -> (Vec<f64>, Vec<f64>) {
    let vb = late_values(b, endpoint);
    let kept = |k: &usize| pairing == Pairing::All || !(a.stuck.contains(k) || b.stuck.contains(k));
    a.numbers
        .iter()
        .zip(late_values(a, endpoint))
        .filter(|(k, _)| kept(k))
        .filter_map(|(k, x)| {
            let j = b.numbers.iter().position(|m| m == k)?;
            Some((*x, vb[j]))
        })
        .unzip()
}

/// The family of paired comparisons `a − b`, each on the return and on the failures, with
/// Holm's adjustment over all of them, on the trials `pairing` keeps.
///
/// # Errors
/// Fewer than 2 common trials in a pair.
pub fn family(
    pairs: &[(&ArmFigures, &ArmFigures)],
    spec: &ReportSpec,
    pairing: Pairing,
) -> Result<Vec<FamilyTest>> {
    let mut tests = Vec::new();
    for (a, b) in pairs {
        for endpoint in [Endpoint::Return, Endpoint::Failures] {
            let (va, vb) = paired_values(a, b, endpoint, pairing);
            let margin = match endpoint {
                Endpoint::Return => spec.return_margin,
                Endpoint::Failures => spec.failure_margin,
            };
            tests.push(FamilyTest {
                a: a.summary.label.clone(),
                b: b.summary.label.clone(),
                endpoint,
                paired: paired_comparison(&va, &vb)?,
                holm_p: f64::NAN,
                tost: paired_tost(&va, &vb, margin)?,
                verdict: Verdict::Inconclusive,
            });
        }
    }
    let raw: Vec<f64> = tests.iter().map(|t| t.paired.wilcoxon_p).collect();
    for (t, p) in tests.iter_mut().zip(holm_adjust(&raw)?) {
        t.holm_p = p;
        let favours_a = match t.endpoint {
            Endpoint::Return => t.paired.mean_difference > 0.0,
            Endpoint::Failures => t.paired.mean_difference < 0.0,
        };
        t.verdict = if p < spec.alpha && t.paired.mean_difference != 0.0 {
            if favours_a {
                Verdict::FirstBetter
            } else {
                Verdict::SecondBetter
            }
        } else if t.tost.p < spec.alpha {
            Verdict::Equivalent
        } else {
            Verdict::Inconclusive
        };
    }
    Ok(tests)
}

/// The Markdown table of a family's tests; `pairing` labels a sensitivity analysis as such.
pub fn family_table(tests: &[FamilyTest], spec: &ReportSpec, pairing: Pairing) -> String {
    let mut t = String::from(
        "| comparison | endpoint | pairs | mean difference (90 % CI) | Wilcoxon p | Holm p | t-test p | d_z | TOST p (margin) | verdict |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for x in tests {
        let (endpoint, margin) = match x.endpoint {
            Endpoint::Return => ("return", spec.return_margin),
            Endpoint::Failures => (spec.failure_label, spec.failure_margin),
        };
        let verdict = x.verdict.text(&x.a, &x.b, pairing);
        let _ = writeln!(
            t,
            "| {} − {} | {endpoint} | {} | {} ({}, {}) | {} | {} | {} | {} | {} (±{margin}) | {verdict} |",
            x.a,
            x.b,
            x.paired.n,
            significant(x.paired.mean_difference, 3),
            significant(x.tost.ci90.0, 3),
            significant(x.tost.ci90.1, 3),
            p_value(x.paired.wilcoxon_p),
            p_value(x.holm_p),
            p_value(x.paired.t_p),
            significant(x.paired.effect_size, 2),
            p_value(x.tost.p),
        );
    }
    t
}
