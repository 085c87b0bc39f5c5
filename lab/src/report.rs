//! The tables of RESULTS.md, computed from archived arms ([`crate::archive`]) under the
//! pre-stated design: per arm its late-episode figures with bootstrap intervals, and per
//! family of comparisons the paired tests with Holm-adjusted p-values, the paired TOST and
//! the verdict the design's rule gives.
//!
//! The rule (RESULTS.md, "Pre-stated design"): "A is better than B" when the
//! Holm-adjusted Wilcoxon p is below α and the mean difference favours A (a higher return,
//! fewer failures); "equivalent" when the paired TOST shows the difference inside the
//! endpoint's margin at α; otherwise inconclusive.
//!
//! A document carries its tables between markers,
//!
//! ```text
//! <!-- archive arms: s1000/dnn s1000/lwr -->
//! …the table…
//! <!-- /archive -->
//! <!-- archive family: s1000/dnn-s1000/lwr s1000/dnn_paper-s1000/lwr -->
//! …
//! <!-- /archive -->
//! ```
//!
//! naming archived arms by their path under an archive folder, without `.csv` and without
//! `-` (`a-b` is the paired comparison `a − b`, by trial number). [`render_blocks`] recomputes
//! every table; a document whose tables are what its archive gives is unchanged by it.

use std::fmt::Write as _;
use std::path::Path;

use crate::archive::ArmArchive;
use crate::stats::{
    Equivalence, MeanCi, PairedComparison, holm_adjust, paired_comparison, paired_tost,
};
use crate::study::{ArmSummary, summarise_series};
use nnddp::{Error, Result};

/// The design a report follows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReportSpec<'a> {
    /// Episodes at the end of each trial that its figures average.
    pub last: usize,
    /// The archived outcome counted as failures (lower is better).
    pub failure: &'a str,
    /// What the failures are called in tables.
    pub failure_label: &'a str,
    /// A trial is at the optimum when its late return is above this.
    pub optimum: f64,
    /// The equivalence margin of the late return.
    pub return_margin: f64,
    /// The equivalence margin of the late failure count.
    pub failure_margin: f64,
    /// The tests' level.
    pub alpha: f64,
}

/// The pouring studies' design (RESULTS.md): the last 20 episodes, spilled particles as
/// failures, the optimum within 0.05 of the best return 0, margins ±0.05 (return) and
/// ±0.5 particles, α = 0.05.
pub const POURING: ReportSpec<'static> = ReportSpec {
    last: 20,
    failure: "spilled_particles",
    failure_label: "spilled particles",
    optimum: -0.05,
    return_margin: 0.05,
    failure_margin: 0.5,
    alpha: 0.05,
};

/// One arm's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmFigures {
    /// Returns and failures with their intervals ([`summarise_series`]).
    pub summary: ArmSummary,
    /// The trials' numbers, in `summary`'s order.
    pub numbers: Vec<usize>,
    /// Trial `K` ran on seed `seed + K`.
    pub seed: u64,
    /// The numbers `K` of the trials not at the optimum.
    pub stuck: Vec<usize>,
    /// Per process, the one-step RMS error and the ±2σ coverage of the late episodes.
    pub health: Vec<(f64, f64)>,
}

/// The figures of an archived arm under `spec`.
///
/// # Errors
/// The failure outcome is not archived, or the arm has fewer than 2 trials.
pub fn arm_figures(arm: &ArmArchive, spec: &ReportSpec) -> Result<ArmFigures> {
    let failure = arm.outcome_index(spec.failure)?;
    let random: Vec<f64> = arm
        .trials
        .iter()
        .flat_map(|t| t.episodes.iter().filter(|e| e.random))
        .map(|e| e.total_reward)
        .collect();
    let summary = summarise_series(
        &arm.meta.label,
        &arm.series(|e| e.total_reward),
        &arm.series(|e| e.outcomes[failure]),
        &random,
        spec.last,
    )?;
    let numbers: Vec<usize> = arm.trials.iter().map(|t| t.number).collect();
    let stuck = numbers
        .iter()
        .zip(&summary.last_returns)
        .filter(|(_, r)| **r <= spec.optimum)
        .map(|(k, _)| *k)
        .collect();
    Ok(ArmFigures {
        summary,
        numbers,
        seed: arm.meta.seed,
        stuck,
        health: arm.health(spec.last),
    })
}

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
    /// Neither a difference nor equivalence.
    Inconclusive,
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

/// The late values of `a` and `b` on the trial numbers both ran.
fn paired_values(a: &ArmFigures, b: &ArmFigures, endpoint: Endpoint) -> (Vec<f64>, Vec<f64>) {
    let vb = late_values(b, endpoint);
    a.numbers
        .iter()
        .zip(late_values(a, endpoint))
        .filter_map(|(k, x)| {
            let j = b.numbers.iter().position(|m| m == k)?;
            Some((*x, vb[j]))
        })
        .unzip()
}

/// The family of paired comparisons `a − b`, each on the return and on the failures, with
/// Holm's adjustment over all of them.
///
/// # Errors
/// Fewer than 2 common trials in a pair.
pub fn family(pairs: &[(&ArmFigures, &ArmFigures)], spec: &ReportSpec) -> Result<Vec<FamilyTest>> {
    let mut tests = Vec::new();
    for (a, b) in pairs {
        for endpoint in [Endpoint::Return, Endpoint::Failures] {
            let (va, vb) = paired_values(a, b, endpoint);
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

/// `v` to `digits` significant digits, in plain notation (`−` for minus).
pub fn significant(v: f64, digits: usize) -> String {
    if !v.is_finite() {
        return "–".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    let magnitude = v.abs().log10().floor() as i32;
    let decimals = (digits as i32 - 1 - magnitude).max(0) as usize;
    format!("{v:.decimals$}").replace('-', "−")
}

fn p_value(p: f64) -> String {
    if p < 0.001 {
        "< 0.001".into()
    } else {
        format!("{p:.3}")
    }
}

fn ci(m: &MeanCi) -> String {
    format!(
        "{} ({}, {})",
        significant(m.mean, 3),
        significant(m.lower, 3),
        significant(m.upper, 3)
    )
}

fn joined(values: impl Iterator<Item = String>) -> String {
    values.collect::<Vec<_>>().join(" / ")
}

/// The Markdown table of arms: trials, at the optimum, late return and failures with 95 %
/// intervals, failure-free share, per process ±2σ coverage and one-step RMS error.
pub fn arms_table(arms: &[ArmFigures], spec: &ReportSpec) -> String {
    let mut t = format!(
        "| arm | trials | at the optimum | last-{l} return (95 % CI) | last-{l} {f} (95 % CI) | late episodes without {f} | ±2σ coverage per process | one-step RMS per process |\n|---|---|---|---|---|---|---|---|\n",
        l = spec.last,
        f = spec.failure_label
    );
    for a in arms {
        let s = &a.summary;
        let stuck = if a.stuck.is_empty() {
            String::new()
        } else {
            let seeds: Vec<String> = a
                .stuck
                .iter()
                .map(|k| (a.seed + *k as u64).to_string())
                .collect();
            let noun = if seeds.len() == 1 { "seed" } else { "seeds" };
            format!(" (not {noun} {})", seeds.join(", "))
        };
        let _ = writeln!(
            t,
            "| {} | {} | {}{} | {} | {} | {:.1} % | {} | {} |",
            s.label,
            s.trials,
            s.trials - a.stuck.len(),
            stuck,
            ci(&s.last_return),
            ci(&s.last_failure),
            100.0 * s.failure_free_share,
            joined(a.health.iter().map(|h| format!("{:.3}", h.1))),
            joined(a.health.iter().map(|h| significant(h.0, 2))),
        );
    }
    t
}

/// The Markdown table of a family's tests.
pub fn family_table(tests: &[FamilyTest], spec: &ReportSpec) -> String {
    let mut t = String::from(
        "| comparison | endpoint | pairs | mean difference (90 % CI) | Wilcoxon p | Holm p | t-test p | d_z | TOST p (margin) | verdict |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for x in tests {
        let (endpoint, margin) = match x.endpoint {
            Endpoint::Return => ("return", spec.return_margin),
            Endpoint::Failures => (spec.failure_label, spec.failure_margin),
        };
        let verdict = match x.verdict {
            Verdict::FirstBetter => format!("{} better", x.a),
            Verdict::SecondBetter => format!("{} better", x.b),
            Verdict::Equivalent => "equivalent".into(),
            Verdict::Inconclusive => "inconclusive".into(),
        };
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

const OPEN: &str = "<!-- archive ";
const CLOSE: &str = "<!-- /archive -->";

/// Recomputes every marked table of `document` (module docs) from the arms under `root`.
///
/// # Errors
/// An unclosed or unknown block, an arm that cannot be read, or a table that cannot be
/// computed.
pub fn render_blocks(document: &str, root: &Path, spec: &ReportSpec) -> Result<String> {
    let mut out = String::with_capacity(document.len());
    let mut rest = document;
    while let Some(start) = rest.find(OPEN) {
        let header_end = rest[start..]
            .find("-->")
            .map(|i| start + i + 3)
            .ok_or_else(|| Error::invalid("report", "a block marker is not closed by `-->`"))?;
        let header = &rest[start + OPEN.len()..header_end - 3];
        let close = rest[header_end..]
            .find(CLOSE)
            .map(|i| header_end + i)
            .ok_or_else(|| Error::invalid("report", format!("block `{header}` has no {CLOSE}")))?;
        out.push_str(&rest[..header_end]);
        out.push('\n');
        out.push_str(&render_block(header.trim(), root, spec)?);
        rest = &rest[close..];
        out.push_str(CLOSE);
        rest = &rest[CLOSE.len()..];
    }
    out.push_str(rest);
    Ok(out)
}

fn render_block(header: &str, root: &Path, spec: &ReportSpec) -> Result<String> {
    let (kind, names) = header
        .split_once(':')
        .ok_or_else(|| Error::invalid("report", format!("block `{header}`: no `kind:`")))?;
    let load = |name: &str| -> Result<ArmFigures> {
        arm_figures(&ArmArchive::read(root.join(format!("{name}.csv")))?, spec)
    };
    match kind.trim() {
        "arms" => {
            let arms = names
                .split_whitespace()
                .map(load)
                .collect::<Result<Vec<_>>>()?;
            Ok(arms_table(&arms, spec))
        }
        "family" => {
            let pairs = names
                .split_whitespace()
                .map(|p| {
                    let (a, b) = p.split_once('-').ok_or_else(|| {
                        Error::invalid("report", format!("`{p}` is not a pair `a-b`"))
                    })?;
                    Ok((load(a)?, load(b)?))
                })
                .collect::<Result<Vec<_>>>()?;
            let refs: Vec<(&ArmFigures, &ArmFigures)> = pairs.iter().map(|(a, b)| (a, b)).collect();
            Ok(family_table(&family(&refs, spec)?, spec))
        }
        other => Err(Error::invalid(
            "report",
            format!("unknown block kind `{other}`"),
        )),
    }
}
