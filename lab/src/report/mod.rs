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
//! `-` (`a-b` is the paired comparison `a − b`, by trial number). `endpoints:` blocks hold
//! the family of the pre-stated endpoints of the studies from seeds 3000 on
//! ([`endpoint_family`]); `family-sensitivity:` and `endpoints-sensitivity:` the same tests
//! on the trials at the optimum in both arms, a sensitivity analysis that decides nothing. [`render_blocks`] recomputes
//! every table; a document whose tables are what its archive gives is unchanged by it.

use std::path::Path;

use crate::archive::ArmArchive;
use crate::stats::MeanCi;
use nnddp::{Error, Result};

mod arms;
mod endpoints;
mod family;

pub use arms::{ArmFigures, arm_figures, arms_table};
pub use endpoints::{EndpointTest, TestKind, endpoint_family, endpoint_table};
pub use family::{Endpoint, FamilyTest, Pairing, Verdict, family, family_table};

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

pub(crate) fn p_value(p: f64) -> String {
    if p < 0.001 {
        "< 0.001".into()
    } else {
        format!("{p:.3}")
    }
}

pub(crate) fn ci(m: &MeanCi) -> String {
    format!(
        "{} ({}, {})",
        significant(m.mean, 3),
        significant(m.lower, 3),
        significant(m.upper, 3)
    )
}

pub(crate) fn joined(values: impl Iterator<Item = String>) -> String {
    values.collect::<Vec<_>>().join(" / ")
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

/// The archived arms `a-b` of a block's pairs.
fn pairs_of(names: &str, root: &Path) -> Result<Vec<(ArmArchive, ArmArchive)>> {
    let read = |name: &str| ArmArchive::read(root.join(format!("{name}.csv")));
    names
        .split_whitespace()
        .map(|p| {
            let (a, b) = p
                .split_once('-')
                .ok_or_else(|| Error::invalid("report", format!("`{p}` is not a pair `a-b`")))?;
            Ok((read(a)?, read(b)?))
        })
        .collect()
}

fn render_block(header: &str, root: &Path, spec: &ReportSpec) -> Result<String> {
    let (kind, names) = header
        .split_once(':')
        .ok_or_else(|| Error::invalid("report", format!("block `{header}`: no `kind:`")))?;
    let (kind, pairing) = match kind.trim().strip_suffix("-sensitivity") {
        Some(kind) => (kind, Pairing::ExcludingStuck),
        None => (kind.trim(), Pairing::All),
    };
    match (kind, pairing) {
        ("arms", Pairing::All) => {
            let arms = names
                .split_whitespace()
                .map(|name| arm_figures(&ArmArchive::read(root.join(format!("{name}.csv")))?, spec))
                .collect::<Result<Vec<_>>>()?;
            Ok(arms_table(&arms, spec))
        }
        ("family", _) => {
            let figures = pairs_of(names, root)?
                .iter()
                .map(|(a, b)| Ok((arm_figures(a, spec)?, arm_figures(b, spec)?)))
                .collect::<Result<Vec<_>>>()?;
            let refs: Vec<(&ArmFigures, &ArmFigures)> =
                figures.iter().map(|(a, b)| (a, b)).collect();
            Ok(family_table(&family(&refs, spec, pairing)?, spec, pairing))
        }
        ("endpoints", _) => {
            let arms = pairs_of(names, root)?;
            let refs: Vec<(&ArmArchive, &ArmArchive)> = arms.iter().map(|(a, b)| (a, b)).collect();
            Ok(endpoint_table(&endpoint_family(&refs, pairing)?, pairing))
        }
        _ => Err(Error::invalid(
            "report",
            format!("unknown block kind `{header}`"),
        )),
    }
}
