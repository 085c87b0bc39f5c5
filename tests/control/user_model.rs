//! A user's own model, shared by every step of a time-stepped task, is trained on every
//! transition, calibrated and checkpointed through `OnlineCapabilities` (not an enum it cannot
//! extend), and a trial killed midway resumes from its checkpoint as if never interrupted.

use nalgebra::{DMatrix, DVector, dvector};
use nnddp::control::{Pendulum, PendulumConfig};
use nnddp::ddp::{DdpConfig, DdpPlanner};
use nnddp::rl::{
    Calibration, LearnerConfig, OnlineCapabilities, OnlineLearner, OnlineModel, Trial, TrialConfig,
};
use nnddp::task::Stepwise;
use nnddp::{Error, FitReport, FitStopReason, Gaussian, LearningModel, Prediction, ProcessModel};
use serde::{Deserialize, Serialize};

/// Ridge regression `y = Wᵀ [x; 1]` with one residual std-dev per output, reported ten
/// times too wide (bars for the calibration to tighten).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Ridge {
    dx: usize,
    dy: usize,
    samples: Vec<(Vec<f64>, Vec<f64>)>,
    w: Option<DMatrix<f64>>,
    sigma: Vec<f64>,
    scale: f64,
}

impl Ridge {
    fn new(dx: usize, dy: usize) -> Self {
        Ridge {
            dx,
            dy,
            samples: Vec::new(),
            w: None,
            sigma: vec![1.0; dy],
            scale: 1.0,
        }
    }
}

impl ProcessModel for Ridge {
    fn input_dim(&self) -> usize {
        self.dx
    }
    fn output_dim(&self) -> usize {
        self.dy
    }
    fn can_predict(&self) -> bool {
        self.w.is_some()
    }
    fn predict(&self, x: &Gaussian, with_jacobian: bool) -> nnddp::Result<Prediction> {
        let w = self
            .w
            .as_ref()
            .ok_or_else(|| Error::state("ridge", "not fitted"))?;
        let mut z = x.mean().clone().insert_row(self.dx, 1.0);
        z[self.dx] = 1.0;
        let j = w.rows(0, self.dx).transpose();
        let noise = DMatrix::from_diagonal(&DVector::from_iterator(
            self.dy,
            self.sigma.iter().map(|s| (10.0 * self.scale * s).powi(2)),
        ));
        Ok(Prediction {
            mean: w.tr_mul(&z).column(0).into_owned(),
            cov: &j * x.cov() * j.transpose() + noise,
            jacobian: with_jacobian.then_some(j),
        })
    }
}

impl LearningModel for Ridge {
    fn add_sample(&mut self, x: &DVector<f64>, y: &DVector<f64>) -> nnddp::Result<()> {
        self.samples
            .push((x.as_slice().to_vec(), y.as_slice().to_vec()));
        Ok(())
    }
    fn fit(&mut self) -> nnddp::Result<FitReport> {
        let n = self.samples.len();
        let z = DMatrix::from_fn(n, self.dx + 1, |r, c| {
            self.samples[r].0.get(c).copied().unwrap_or(1.0)
        });
        let y = DMatrix::from_fn(n, self.dy, |r, c| self.samples[r].1[c]);
        let gram = z.tr_mul(&z) + DMatrix::identity(self.dx + 1, self.dx + 1) * 1e-6;
        let w = gram
            .cholesky()
            .ok_or_else(|| Error::state("ridge", "singular"))?
            .solve(&z.tr_mul(&y));
        let resid = &y - &z * &w;
        self.sigma = (0..self.dy)
            .map(|c| (resid.column(c).norm_squared() / n as f64).sqrt().max(1e-9))
            .collect();
        self.w = Some(w);
        Ok(FitReport {
            samples: n,
            updates: 0,
            final_loss: 0.0,
            stop: FitStopReason::ClosedForm,
            seconds: 0.0,
            error_loss: None,
        })
    }
    fn num_samples(&self) -> usize {
        self.samples.len()
    }
}

impl OnlineCapabilities for Ridge {
    fn noise_scale(&self) -> Option<f64> {
        Some(self.scale)
    }
    fn set_noise_scale(&mut self, s: f64) -> nnddp::Result<bool> {
        self.scale = s;
        Ok(true)
    }
    fn save_state(&self) -> Option<nnddp::Result<Vec<u8>>> {
        Some(serde_json::to_vec(self).map_err(|e| Error::Serialization(e.to_string())))
    }
    fn load_state(&mut self, bytes: &[u8]) -> nnddp::Result<()> {
        *self = serde_json::from_slice(bytes).map_err(|e| Error::Serialization(e.to_string()))?;
        Ok(())
    }
    fn try_clone(&self) -> Option<Box<dyn OnlineCapabilities>> {
        Some(Box::new(self.clone()))
    }
}

fn task() -> Stepwise<Pendulum> {
    let config = PendulumConfig {
        steps: 25,
        ..PendulumConfig::default()
    };
    Stepwise::new(Pendulum::new(config).unwrap()).unwrap()
}

fn run(dir: &std::path::Path, episodes: usize) -> (OnlineLearner, nnddp::rl::TrialReport) {
    let mut task = task();
    let config = LearnerConfig {
        seed: 9,
        ..LearnerConfig::receding_horizon(6)
    };
    let model = OnlineModel::new(Ridge::new(4, 3));
    let mut learner = OnlineLearner::with_models(&task, vec![model], config).unwrap();
    let planner = DdpPlanner::new(DdpConfig {
        max_iterations: 3,
        ..DdpConfig::plain()
    })
    .unwrap();
    let trial = Trial::open(dir, &serde_json::json!({ "ridge": 25 })).unwrap();
    let options = TrialConfig {
        episodes,
        checkpoint_every: 2,
    };
    let report = trial
        .run(&mut learner, &mut task, &planner, options, &mut |_| {})
        .unwrap();
    (learner, report)
}

#[test]
fn a_users_shared_model_trains_calibrates_and_checkpoints() {
    let base = std::env::temp_dir().join(format!("nnddp-ridge-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let (straight, _) = run(&base.join("a"), 5);
    assert!(straight.can_checkpoint());
    // Every step of every episode trained the one model.
    assert_eq!(straight.models()[0].num_samples(), 125);
    // Calibrated on all of its steps' checks: the scale the learner set is the rule's.
    let expected =
        Calibration::default().noise_scale_of(straight.history(), &straight.processes_of(0));
    assert!(
        expected < 1.0,
        "the ridge model's bars are ten times too wide: {expected}"
    );
    assert_eq!(straight.models()[0].noise_scale(), expected);
    let logged = straight.history()[4].predictions[3]
        .as_ref()
        .unwrap()
        .noise_scale;
    let before =
        Calibration::default().noise_scale_of(&straight.history()[..4], &straight.processes_of(0));
    assert_eq!(
        logged, before,
        "episode 4 predicted with the scale set after episode 3"
    );
    // Killed after episode 3 was logged but before its checkpoint: the log holds three
    // episodes (the third copied from the straight run, which is the same run), the
    // checkpoint two.
    drop(run(&base.join("b"), 2));
    append_episode(&base.join("a"), &base.join("b"), 2);
    let (resumed, report) = run(&base.join("b"), 5);
    assert_eq!(
        (report.from_checkpoint, report.replayed, report.ran),
        (2, 1, 2),
        "{report:?}"
    );
    assert!(report.checkpoint_ignored.is_none());
    let key = |l: &OnlineLearner| -> Vec<_> {
        l.history()
            .iter()
            .map(|r| (r.states.clone(), r.actions.clone(), r.total_reward))
            .collect()
    };
    assert_eq!(key(&straight), key(&resumed));
    let probe = Gaussian::point(dvector![0.3, 0.9, 1.0, 0.5]).unwrap();
    assert_eq!(
        straight.models()[0].predict(&probe, true).unwrap(),
        resumed.models()[0].predict(&probe, true).unwrap()
    );
    let _ = std::fs::remove_dir_all(&base);
}

/// Appends episode `k` of `from`'s log to `to`'s (the same run): a trial killed after the
/// episode was logged and before it was checkpointed.
pub fn append_episode(from: &std::path::Path, to: &std::path::Path, k: usize) {
    use std::io::Write;
    let log = std::fs::read_to_string(from.join(Trial::LOG)).unwrap();
    let line = log.lines().nth(k).unwrap();
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .open(to.join(Trial::LOG))
        .unwrap();
    writeln!(f, "{line}").unwrap();
}
