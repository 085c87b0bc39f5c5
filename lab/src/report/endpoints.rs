//! The family of RESULTS.md's pre-stated endpoints for the studies from seeds 3000 on
//! ([`crate::endpoints`]): per comparison `a − b`, the learning speed and the late spill by
//! the exact two-sided Wilcoxon signed-rank test with the paired TOST within their margins,
//! and being at the optimum at episode 100 by the one-sided paired non-inferiority test;
//! Holm's adjustment over every test of the family.
//!
//! The rule: "`a` better" (or "`b` better") when the Holm-adjusted Wilcoxon p is below α
//! and the mean difference favours it (a higher return, less spill); "equivalent" when the
//! TOST's p is below α; "not inferior" when the Holm-adjusted one-sided p is below α;
//! otherwise inconclusive. The sensitivity analysis ([`Pairing::ExcludingStuck`]) repeats
//! the difference tests on the trials at the optimum in both arms and decides nothing.

use std::fmt::Write as _;

use super::{Pairing, Verdict, p_value, significant};
use crate::archive::ArmArchive;
use crate::endpoints::{AT_OPTIMUM, Endpoint, LATE_SPILL, LEARNING_SPEED, Measure};
use crate::stats::{holm_adjust, paired_comparison, paired_non_inferiority, paired_tost};
use nnddp::Result;

/// The tests' level.
const ALPHA: f64 = 0.05;

/// How an endpoint is tested.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TestKind {
    /// The two-sided Wilcoxon test, and the TOST for "equivalent".
    Difference,
    /// The one-sided non-inferiority test of `a` against `b`.
    NonInferiority,
}

/// The pre-stated tests: endpoint, kind, margin.
const TESTS: [(Endpoint, TestKind, f64); 3] = [
    (LEARNING_SPEED, TestKind::Difference, 0.5),
    (LATE_SPILL, TestKind::Difference, 0.5),
    (AT_OPTIMUM, TestKind::NonInferiority, 0.15),
];

/// One test of the family.
#[derive(Debug, Clone, PartialEq)]
pub struct EndpointTest {
    /// `a` of `a − b`.
    pub a: String,
    /// `b`.
    pub b: String,
    /// The endpoint's name.
    pub endpoint: &'static str,
    /// How it is tested.
    pub kind: TestKind,
    /// Pairs.
    pub n: usize,
    /// `mean(a − b)`.
    pub mean_difference: f64,
    /// The 90 % interval of the mean difference (its lower end is the one-sided 95 %
    /// bound of the non-inferiority test).
    pub ci90: (f64, f64),
    /// The Wilcoxon p, or the one-sided non-inferiority p.
    pub p: f64,
    /// `p` adjusted over the family (Holm).
    pub holm_p: f64,
    /// The TOST's p (difference tests).
    pub tost_p: Option<f64>,
    /// The margin.
    pub margin: f64,
    /// The rule's verdict.
    pub verdict: Verdict,
}

/// The endpoint's per-trial values of `a` and `b`, paired by trial number, on the trials
/// `pairing` keeps.
fn paired(
    endpoint: &Endpoint,
    a: &ArmArchive,
    b: &ArmArchive,
    pairing: Pairing,
) -> Result<(Vec<f64>, Vec<f64>)> {
    endpoint.paired_where(a, b, |ta, tb| {
        let both_at_optimum = AT_OPTIMUM.of_trial(ta)? == 1.0 && AT_OPTIMUM.of_trial(tb)? == 1.0;
        Ok(pairing == Pairing::All || both_at_optimum)
    })
}

/// The family of the comparisons `a − b` (module docs).
///
/// # Errors
/// Fewer than 2 pairs for a test, or a trial shorter than an endpoint's episodes.
pub fn endpoint_family(
    pairs: &[(&ArmArchive, &ArmArchive)],
    pairing: Pairing,
) -> Result<Vec<EndpointTest>> {
    let mut tests = Vec::new();
    for (a, b) in pairs {
        for (endpoint, kind, margin) in TESTS {
            if pairing == Pairing::ExcludingStuck && kind == TestKind::NonInferiority {
                continue;
            }
            let (va, vb) = paired(&endpoint, a, b, pairing)?;
            let tost = paired_tost(&va, &vb, margin)?;
            let (p, tost_p) = match kind {
                TestKind::Difference => (paired_comparison(&va, &vb)?.wilcoxon_p, Some(tost.p)),
                TestKind::NonInferiority => (paired_non_inferiority(&va, &vb, margin)?.p, None),
            };
            tests.push(EndpointTest {
                a: a.meta.label.clone(),
                b: b.meta.label.clone(),
                endpoint: endpoint.name,
                kind,
                n: va.len(),
                mean_difference: tost.mean_difference,
                ci90: tost.ci90,
                p,
                holm_p: f64::NAN,
                tost_p,
                margin,
                verdict: Verdict::Inconclusive,
            });
        }
    }
    let raw: Vec<f64> = tests.iter().map(|t| t.p).collect();
    for (t, holm) in tests.iter_mut().zip(holm_adjust(&raw)?) {
        t.holm_p = holm;
        t.verdict = verdict(t);
    }
    Ok(tests)
}

fn verdict(t: &EndpointTest) -> Verdict {
    let lower_is_better = TESTS
        .iter()
        .any(|(e, _, _)| e.name == t.endpoint && e.measure == Measure::Spill);
    match t.kind {
        TestKind::NonInferiority if t.holm_p < ALPHA => Verdict::NotInferior,
        TestKind::NonInferiority => Verdict::Inconclusive,
        TestKind::Difference if t.holm_p < ALPHA && t.mean_difference != 0.0 => {
            if (t.mean_difference > 0.0) != lower_is_better {
                Verdict::FirstBetter
            } else {
                Verdict::SecondBetter
            }
        }
        TestKind::Difference if t.tost_p.is_some_and(|p| p < ALPHA) => Verdict::Equivalent,
        TestKind::Difference => Verdict::Inconclusive,
    }
}

/// The Markdown table of the family; `pairing` labels a sensitivity analysis as such.
pub fn endpoint_table(tests: &[EndpointTest], pairing: Pairing) -> String {
    let mut t = String::from(
        "| comparison | endpoint | pairs | mean difference (90 % CI) | test | p | Holm p | TOST p (margin) | verdict |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for x in tests {
        let (test, tost) = match x.kind {
            TestKind::Difference => (
                "Wilcoxon".to_string(),
                format!("{} (±{})", p_value(x.tost_p.unwrap_or(f64::NAN)), x.margin),
            ),
            TestKind::NonInferiority => (format!("non-inferiority ({})", x.margin), "–".into()),
        };
        let verdict = x.verdict.text(&x.a, &x.b, pairing);
        let _ = writeln!(
            t,
            "| {} − {} | {} | {} | {} ({}, {}) | {test} | {} | {} | {tost} | {verdict} |",
            x.a,
            x.b,
            x.endpoint,
            x.n,
            significant(x.mean_difference, 3),
            significant(x.ci90.0, 3),
            significant(x.ci90.1, 3),
            p_value(x.p),
            p_value(x.holm_p),
        );
    }
    t
}
