//! One archived arm's late-episode figures and their table.

use std::fmt::Write as _;

use super::{ReportSpec, ci, joined, significant};
use crate::archive::ArmArchive;
use crate::study::{ArmSummary, summarise_series};
use nnddp::Result;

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
