//! What a study sets: its arms, the networks' arm as an ensemble, the whole configuration
//! ([`StudyConfig`], a serialisable value) and the control tasks' planner presets.

use nnddp::ddp::{CemConfig, Criterion, DdpConfig, IlqrConfig, PlannerConfig};
use nnddp::nn::NnConfig;
use nnddp::rl::LearnerConfig;
use serde::{Deserialize, Serialize};

use crate::AppResult;

/// The arms, in the order of every table and plot.
pub const ARMS: [&str; 4] = ["nn", "lwr", "true", "random"];

/// One arm of a study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Arm {
    /// The learned networks (one network, or an ensemble: [`StudyConfig::ensemble`]).
    Nn,
    /// Locally weighted regression, the paper's baseline.
    Lwr,
    /// The same planner on the task's exact dynamics.
    True,
    /// Uniform random actions.
    Random,
}

impl Arm {
    /// Every arm, in the order of [`ARMS`].
    pub const ALL: [Arm; 4] = [Arm::Nn, Arm::Lwr, Arm::True, Arm::Random];

    /// The arm's name in folders, tables and plots.
    pub fn as_str(self) -> &'static str {
        ARMS[self as usize]
    }

    /// The arms named in `names` (of nn, lwr, true, random), in the order of [`ARMS`].
    ///
    /// # Errors
    /// A name that is not an arm's.
    pub fn parse_list(names: &[String]) -> AppResult<Vec<Arm>> {
        if let Some(bad) = names.iter().find(|n| !ARMS.contains(&n.as_str())) {
            anyhow::bail!("unknown arm {bad:?} (nn, lwr, true or random)");
        }
        Ok(Arm::ALL
            .into_iter()
            .filter(|a| names.iter().any(|n| n == a.as_str()))
            .collect())
    }
}

/// The networks' arm as an ensemble.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EnsembleArm {
    /// Its members.
    pub members: usize,
    /// The scale of each member's randomised prior (`nnddp::Prior`).
    pub prior: f64,
}

/// Everything a study sets, as one serialisable value (a configuration file of the
/// `step_study` binary). [`Default`] is for step tasks under a receding horizon,
/// [`StudyConfig::decomposed`] for decomposed tasks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct StudyConfig {
    /// The network model's settings.
    pub nn: NnConfig,
    /// The networks' arm as an ensemble (`None`: one network).
    pub ensemble: Option<EnsembleArm>,
    /// The learner of the learned arms (horizon, re-planning, random episodes).
    pub learner: LearnerConfig,
    /// The planner of every arm.
    pub planner: PlannerConfig,
    /// Episodes per seed.
    pub episodes: usize,
    /// The seeds.
    pub seeds: Vec<u64>,
    /// The episodes whose mean cost the summary reports for the learned arms.
    pub late: std::ops::Range<usize>,
    /// The arms to run.
    pub arms: Vec<Arm>,
}

impl StudyConfig {
    /// For a decomposed task: the on-line learner's defaults ([`LearnerConfig::default`])
    /// and the paper's DDP ([`DdpConfig::default`]), the rest as [`StudyConfig::default`].
    pub fn decomposed() -> Self {
        StudyConfig {
            learner: LearnerConfig::default(),
            planner: PlannerConfig::Ddp(DdpConfig::default()),
            ..StudyConfig::default()
        }
    }
}

impl Default for StudyConfig {
    /// Every arm on seeds 0-2 for 10 episodes (the last 5 reported), a network of 64 × 64,
    /// the receding-horizon learner (horizon 20), and DDP with a line search.
    fn default() -> Self {
        StudyConfig {
            nn: NnConfig::default().with_hidden(&[64, 64]),
            ensemble: None,
            learner: LearnerConfig::receding_horizon(20),
            planner: control_planner(&PlannerPreset::default()).expect("a known planner"),
            episodes: 10,
            seeds: vec![0, 1, 2],
            late: 5..10,
            arms: Arm::ALL.to_vec(),
        }
    }
}

/// The control tasks' planner presets: the planner's kind, its iterations per plan (each
/// planner's), its starting guesses and CEM's population.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerPreset {
    /// `ilqr`, `ddp`, `ddp+ilqr`, `cem` or `cem+ilqr`.
    pub kind: String,
    /// Iterations per plan (of the gradient planners; CEM runs 4).
    pub iterations: usize,
    /// Starting guesses (the warm start and random ones).
    pub guesses: usize,
    /// CEM's samples per iteration.
    pub population: usize,
    /// iLQR returns its feedback law (for `WarmStart::Feedback`).
    pub feedback_law: bool,
    /// What CEM maximises (the gradient planners use their defaults).
    pub criterion: Criterion,
    /// The correlation of CEM's noise from step to step (`CemConfig::correlation`).
    pub correlation: f64,
}

impl Default for PlannerPreset {
    /// The paper's gradient ascent with a line search, 5 iterations from 3 guesses.
    fn default() -> Self {
        PlannerPreset {
            kind: "ddp".into(),
            iterations: 5,
            guesses: 3,
            population: 24,
            feedback_law: false,
            criterion: Criterion::Sum,
            correlation: 0.0,
        }
    }
}

/// The planner of a [`PlannerPreset`]: iLQR (`ilqr`), the paper's gradient ascent with a
/// line search (`ddp`), CEM (`cem`), or either of the last two refined by iLQR
/// (`ddp+ilqr`, `cem+ilqr`).
///
/// # Errors
/// An unknown kind.
pub fn control_planner(preset: &PlannerPreset) -> AppResult<PlannerConfig> {
    let ilqr = IlqrConfig {
        max_iterations: preset.iterations,
        initial_guesses: preset.guesses,
        feedback_law: preset.feedback_law,
        ..IlqrConfig::default()
    };
    let ddp = DdpConfig {
        max_iterations: preset.iterations,
        initial_guesses: preset.guesses,
        ..DdpConfig::receding_horizon()
    };
    let cem = CemConfig {
        criterion: preset.criterion,
        correlation: preset.correlation,
        population: preset.population,
        elites: 4,
        max_iterations: 4,
        initial_guesses: preset.guesses,
        ..CemConfig::default()
    };
    let refine = Box::new(PlannerConfig::Ilqr(IlqrConfig {
        initial_guesses: 1,
        ..ilqr
    }));
    Ok(match preset.kind.as_str() {
        "ilqr" => PlannerConfig::Ilqr(ilqr),
        "ddp" => PlannerConfig::Ddp(ddp),
        "cem" => PlannerConfig::Cem(cem),
        "ddp+ilqr" => PlannerConfig::Refined {
            first: Box::new(PlannerConfig::Ddp(ddp)),
            then: refine,
        },
        "cem+ilqr" => PlannerConfig::Refined {
            first: Box::new(PlannerConfig::Cem(cem)),
            then: refine,
        },
        other => anyhow::bail!("unknown planner {other:?} (ilqr, ddp, ddp+ilqr, cem or cem+ilqr)"),
    })
}
