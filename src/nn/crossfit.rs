//! Fitting the mean network `F` and its cross-fitting copies, and the error network's
//! targets from them ([`NnConfig::error_folds`](crate::nn::NnConfig::error_folds)).
//!
//! With `K` folds, sample `i` belongs to fold `i mod K` (stable as samples arrive, so each
//! copy keeps warm-starting on nearly the same data); copy `k` is trained on every sample
//! outside fold `k`, and its residuals `|y_i − F_{−k}(x_i)|` on fold `k` are out of sample.
//! Those are the targets of `ΔF` (Eq. 23 stays its loss): a network fitted to a few dozen
//! samples nearly interpolates them, so its in-sample residuals say little about its error
//! at a new input. The `K + 1` trainings are independent and run on scoped threads, each
//! with its own seeded random stream, so the result does not depend on the scheduling.

use nalgebra::DMatrix;
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::nn::affine::Affine;
use crate::nn::mlp::Mlp;
use crate::nn::train::{Loss, OptimizerState, TrainConfig, TrainReport, train};

/// A copy of the mean network trained without one fold of the samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct FoldNet {
    pub(crate) net: Mlp,
    pub(crate) opt: OptimizerState,
}

/// `k` copies of `net` (none for `k < 2`).
pub(crate) fn fold_copies(net: &Mlp, k: usize) -> Vec<FoldNet> {
    if k < 2 {
        return Vec::new();
    }
    (0..k)
        .map(|_| FoldNet {
            net: net.clone(),
            opt: OptimizerState::default(),
        })
        .collect()
}

/// What [`fit_mean`] produced.
pub(crate) struct MeanFit {
    /// The affine part fitted on all samples (when one is used).
    pub(crate) affine: Option<Affine>,
    /// The training reports, the mean network's first.
    pub(crate) reports: Vec<TrainReport>,
    /// The error network's targets `|y − F(x)|`, out of sample where cross-fitted.
    pub(crate) residuals: DMatrix<f64>,
}

/// One network's training data.
struct Job<'a> {
    net: &'a mut Mlp,
    opt: &'a mut OptimizerState,
    x: DMatrix<f64>,
    targets: DMatrix<f64>,
    /// Held-out inputs, targets and their sample indices (fold copies only).
    held: Option<(DMatrix<f64>, DMatrix<f64>, Vec<usize>)>,
    seed: u64,
}

/// Targets of the networks: what the affine part (fitted on `x`, `y`) leaves, or `y`.
fn residual_targets(
    x: &DMatrix<f64>,
    y: &DMatrix<f64>,
    ridge: Option<f64>,
) -> (Option<Affine>, DMatrix<f64>) {
    match ridge {
        Some(r) => {
            let a = Affine::fit(x, y, r);
            let t = y - a.apply(x);
            (Some(a), t)
        }
        None => (None, y.clone()),
    }
}

/// Trains the mean network on all samples and each fold copy on its samples (in
/// parallel), and returns the error targets.
pub(crate) fn fit_mean(
    (net, opt): (&mut Mlp, &mut OptimizerState),
    folds: &mut [FoldNet],
    (xn, yn): (&DMatrix<f64>, &DMatrix<f64>),
    ridge: Option<f64>,
    params: &TrainConfig,
    stream: u64,
) -> Result<MeanFit> {
    let n = xn.ncols();
    let (affine, targets) = residual_targets(xn, yn, ridge);
    let k_folds = if n >= 2 { folds.len() } else { 0 };
    let mut jobs = vec![Job {
        net,
        opt,
        x: xn.clone(),
        targets: targets.clone(),
        held: None,
        seed: stream,
    }];
    for (k, fold) in folds.iter_mut().enumerate().take(k_folds) {
        let (held, kept): (Vec<usize>, Vec<usize>) = (0..n).partition(|i| i % k_folds == k);
        if held.is_empty() {
            continue;
        }
        let (xk, yk) = (xn.select_columns(&kept), yn.select_columns(&kept));
        let xh = xn.select_columns(&held);
        let yh = yn.select_columns(&held);
        let (a, tk) = residual_targets(&xk, &yk, ridge);
        let th = match &a {
            Some(a) => yh - a.apply(&xh),
            None => yh,
        };
        jobs.push(Job {
            net: &mut fold.net,
            opt: &mut fold.opt,
            x: xk,
            targets: tk,
            held: Some((xh, th, held)),
            seed: stream ^ (k as u64 + 1).wrapping_mul(0xD1B5_4A32_D192_ED03),
        });
    }
    let reports = run_parallel(&mut jobs, params)?;
    let main = &jobs[0];
    let mut residuals = (main.net.forward_unchecked(xn) - &targets).abs();
    for job in &jobs[1..] {
        let (xh, th, idx) = job.held.as_ref().expect("fold jobs hold out a fold");
        let r = (job.net.forward_unchecked(xh) - th).abs();
        for (j, &i) in idx.iter().enumerate() {
            residuals.set_column(i, &r.column(j));
        }
    }
    Ok(MeanFit {
        affine,
        reports,
        residuals,
    })
}

/// Trains every job, the first on this thread and the others on scoped threads.
fn run_parallel(jobs: &mut [Job<'_>], params: &TrainConfig) -> Result<Vec<TrainReport>> {
    let run = |job: &mut Job<'_>| {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(job.seed);
        train(
            job.net,
            job.opt,
            &job.x,
            &job.targets,
            Loss::Squared,
            params,
            &mut rng,
        )
    };
    let (first, rest) = jobs.split_first_mut().expect("the mean network's job");
    std::thread::scope(|scope| {
        let handles: Vec<_> = rest.iter_mut().map(|j| scope.spawn(|| run(j))).collect();
        let mut reports = vec![run(first)?];
        for h in handles {
            reports.push(h.join().expect("training does not panic")?);
        }
        Ok(reports)
    })
}
