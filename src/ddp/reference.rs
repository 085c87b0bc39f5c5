//! Reference states for the multi-criteria scheme (docs/method.md §7).
//!
//! Each stage `k = n+1 … N` has a pool of candidate states: the observed states of past
//! good episodes (the request's references) and the predicted means of the initial guesses'
//! rollouts (random draws). The actions of the initial guesses form the action pool. The
//! reference states are chosen backwards, ignoring the dynamics constraints except as a
//! penalty:
//!
//! ```text
//! r_N = argmax_{x ∈ pool_N} R_N(x)
//! r_k = argmax_{x ∈ pool_k} R_k(x) − w min_{a ∈ actions_k} ‖r_{k+1} − F_k(x, a)‖²
//! ```
//!
//! (`F_k` the model mean at the point input `[x; a]`, `w` the pull weight, paper 0.1). For
//! the observed state `x_n` only the action is chosen. The result is a path of realistic
//! states (every candidate was observed or predicted) that scores well stage by stage,
//! which the "ideal" phases pull the chain toward (`J − w Σ ‖μ_k − r_k‖²`), and the
//! chosen actions, which join the initial guesses.
//!
//! Choosing among candidates rather than ascending `R_k` freely keeps the references
//! bounded when a reward is unbounded (the pouring task's reward is linear in the amounts).

use nalgebra::{DMatrix, DVector};
use rand::RngExt;

use crate::ddp::chain::{Actions, Chain};
use crate::ddp::forward::stage_input;
use crate::error::Result;

/// The chosen reference states `r_{n+1} … r_N`, the actions that best link them, and the
/// number of model evaluations spent.
pub(crate) struct References {
    pub states: Vec<DVector<f64>>,
    pub actions: Actions,
    pub evaluations: usize,
}

/// Selects references from per-stage pools (`pools[i]` for state `n+1+i`) and an action
/// pool (each entry a full action sequence `a_n … a_{N−1}`).
pub(crate) fn select_references(
    chain: &Chain<'_>,
    n: usize,
    start: &DVector<f64>,
    pools: &[Vec<DVector<f64>>],
    action_pool: &[Actions],
    weight: f64,
) -> Result<References> {
    let steps = chain.len() - n;
    let mut states = vec![DVector::zeros(0); steps];
    let mut actions: Actions = action_pool[0].clone();
    let mut evaluations = 0;
    let reward_of = |k: usize, x: &DVector<f64>| -> Result<f64> {
        chain.reward(k).map_or(Ok(0.0), |r| r.value(x))
    };
    // r_N: the best final reward in the pool.
    let mut best = (f64::NEG_INFINITY, 0);
    for (j, x) in pools[steps - 1].iter().enumerate() {
        let v = reward_of(n + steps, x)?;
        if v > best.0 {
            best = (v, j);
        }
    }
    states[steps - 1] = pools[steps - 1][best.1].clone();
    for i in (0..steps).rev() {
        let k = n + i; // the process linking state k to the reference of state k + 1
        let target = states[i].clone();
        let candidates: Vec<&DVector<f64>> = if i == 0 {
            vec![start]
        } else {
            pools[i - 1].iter().collect()
        };
        let mut best = (f64::NEG_INFINITY, 0, 0);
        for (j, x) in candidates.iter().enumerate() {
            let own = if i == 0 { 0.0 } else { reward_of(k, x)? };
            let zero = DMatrix::zeros(x.len(), x.len());
            for (m, seq) in action_pool.iter().enumerate() {
                let input = stage_input(x, &zero, &seq[i]);
                let y = chain.processes()[k].model.predict(&input, false)?.mean;
                chain.check_mean(k, &y)?;
                evaluations += 1;
                let score = own - weight * (&target - y).norm_squared();
                if score > best.0 {
                    best = (score, j, m);
                }
                if seq[i].is_empty() {
                    break; // every sequence has the same (empty) action here
                }
            }
        }
        actions[i] = action_pool[best.2][i].clone();
        if i > 0 {
            states[i - 1] = candidates[best.1].clone();
        }
    }
    Ok(References {
        states,
        actions,
        evaluations,
    })
}

/// The predicted means of a rollout's states `n+1 … N`.
pub(crate) fn means_after_start(states: &[crate::Gaussian]) -> Vec<DVector<f64>> {
    states[1..].iter().map(|s| s.mean().clone()).collect()
}

/// `count` uniform draws from the bounding box of `pool`, widened by a quarter of its extent
/// on each side (a degenerate extent stays a point).
pub(crate) fn random_states(
    pool: &[DVector<f64>],
    count: usize,
    rng: &mut impl rand::Rng,
) -> Vec<DVector<f64>> {
    let dim = pool[0].len();
    let lo = DVector::from_fn(dim, |i, _| {
        pool.iter().map(|x| x[i]).fold(f64::INFINITY, f64::min)
    });
    let hi = DVector::from_fn(dim, |i, _| {
        pool.iter().map(|x| x[i]).fold(f64::NEG_INFINITY, f64::max)
    });
    (0..count)
        .map(|_| {
            DVector::from_fn(dim, |i, _| {
                let pad = 0.25 * (hi[i] - lo[i]);
                let (a, b) = (lo[i] - pad, hi[i] + pad);
                if b > a { rng.random_range(a..=b) } else { a }
            })
        })
        .collect()
}
