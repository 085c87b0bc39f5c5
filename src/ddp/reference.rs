//! Reference states for the multi-criteria scheme (METHOD.md 7).
//!
//! The dynamics are relaxed into a penalty: over reference states `r_{n+1} … r_N` and
//! actions, with `r_n = μ_n` the observed state and `f_k` the model mean at the point input
//! `[r_k; a_k]`,
//!
//! ```text
//! Φ(r, a) = Σ_{k=n+1..N} R_k(r_k) − w Σ_{k=n..N−1} ‖r_{k+1} − f_k(r_k, a_k)‖²
//! ```
//!
//! States may leave the model's predicted path, so ascent on `Φ` sees far-away reward peaks
//! that the chain's own local optima hide. The best solution's states then pull the true
//! chain in the "ideal" phases (`J − w Σ ‖μ_k − r_k‖²`) and its actions join the initial
//! guesses.

use nalgebra::DVector;

use crate::ddp::chain::{Actions, Chain, stage_input};
use crate::error::Result;
use crate::gaussian::Gaussian;

/// A relaxed problem: the chain from stage `n` with the observed mean and the weight `w`.
pub(crate) struct Relaxed<'c, 'a> {
    pub chain: &'c Chain<'a>,
    pub n: usize,
    pub start: &'c DVector<f64>,
    pub weight: f64,
    pub evaluations: usize,
}

/// A point of the relaxed problem.
#[derive(Clone)]
pub(crate) struct RelaxedPoint {
    pub states: Vec<DVector<f64>>,
    pub actions: Actions,
}

impl Relaxed<'_, '_> {
    fn previous<'p>(&'p self, p: &'p RelaxedPoint, i: usize) -> &'p DVector<f64> {
        if i == 0 { self.start } else { &p.states[i - 1] }
    }

    /// `Φ` and, when asked, its gradient (states, actions).
    fn evaluate(
        &mut self,
        p: &RelaxedPoint,
        gradient: bool,
    ) -> Result<(f64, Option<RelaxedPoint>)> {
        self.evaluations += 1;
        let steps = p.actions.len();
        let mut value = 0.0;
        let mut g = gradient.then(|| RelaxedPoint {
            states: p.states.iter().map(|s| DVector::zeros(s.len())).collect(),
            actions: p.actions.iter().map(|a| DVector::zeros(a.len())).collect(),
        });
        for i in 0..steps {
            let k = self.n + i;
            let prev = self.previous(p, i);
            let input = stage_input(
                prev,
                &nalgebra::DMatrix::zeros(prev.len(), prev.len()),
                &p.actions[i],
            );
            let pred = self.chain.processes()[k].model.predict(&input, gradient)?;
            let e = &p.states[i] - &pred.mean;
            value -= self.weight * e.norm_squared();
            if let Some(reward) = self.chain.reward(k + 1) {
                value += reward.value(&p.states[i])?;
                if let Some(g) = g.as_mut() {
                    g.states[i] += reward.gradient(&p.states[i])?;
                }
            }
            if let (Some(g), Some(j)) = (g.as_mut(), pred.jacobian) {
                let back = j.transpose() * &e * (2.0 * self.weight);
                g.states[i] -= &e * (2.0 * self.weight);
                let dx = prev.len();
                if i > 0 {
                    g.states[i - 1] += back.rows(0, dx);
                }
                g.actions[i] += back.rows(dx, p.actions[i].len());
            }
        }
        Ok((value, g))
    }

    /// Backtracking ascent on `Φ` from `p` for `iterations` steps; returns the final point
    /// and its value.
    pub fn ascend(
        &mut self,
        mut p: RelaxedPoint,
        iterations: usize,
    ) -> Result<(f64, RelaxedPoint)> {
        let ranges: Vec<DVector<f64>> = self.chain.processes()[self.n..]
            .iter()
            .map(|q| q.bounds.range())
            .collect();
        let (mut value, mut g) = self.evaluate(&p, true)?;
        let mut t = 1.0;
        for _ in 0..iterations {
            let grad = g.take().expect("evaluated with the gradient");
            // Actions move in range-normalised coordinates: d_a = range² ∘ g_a.
            let dir_actions: Actions = grad
                .actions
                .iter()
                .zip(&ranges)
                .map(|(ga, r)| ga.component_mul(r).component_mul(r))
                .collect();
            let slope: f64 = grad.states.iter().map(|s| s.norm_squared()).sum::<f64>()
                + dir_actions
                    .iter()
                    .zip(&grad.actions)
                    .map(|(d, ga)| d.dot(ga))
                    .sum::<f64>();
            if slope <= 0.0 || !slope.is_finite() {
                break;
            }
            let mut accepted = None;
            for _ in 0..30 {
                let mut q = p.clone();
                for (s, gs) in q.states.iter_mut().zip(&grad.states) {
                    s.axpy(t, gs, 1.0);
                }
                for ((a, d), proc) in q
                    .actions
                    .iter_mut()
                    .zip(&dir_actions)
                    .zip(&self.chain.processes()[self.n..])
                {
                    a.axpy(t, d, 1.0);
                    proc.bounds.clip(a);
                }
                let (v, _) = self.evaluate(&q, false)?;
                if v > value + 1e-4 * t * slope {
                    accepted = Some((v, q));
                    break;
                }
                t *= 0.5;
            }
            let Some((v, q)) = accepted else { break };
            let gain = v - value;
            p = q;
            (value, g) = self.evaluate(&p, true)?;
            t *= 2.0;
            if gain < 1e-9 * value.abs().max(1.0) {
                break;
            }
        }
        Ok((value, p))
    }
}

/// The predicted means of a rollout's states `n+1 … N`.
pub(crate) fn means_after_start(states: &[Gaussian]) -> Vec<DVector<f64>> {
    states[1..].iter().map(|s| s.mean().clone()).collect()
}
