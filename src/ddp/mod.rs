//! Stochastic differential dynamic programming over temporally decomposed processes
//! (the paper's Section III, METHOD.md 7).
//!
//! A task is a chain of processes `x_{n+1} = F_n(x_n, a_n)` with rewards `r_n = R_n(x_n)`
//! on the states; at stage `n`, after observing `x_n`, the planner chooses `a_n, …, a_{N−1}`
//! to maximise `J_n = Σ_{n' > n} E[R_{n'}(x_{n'})]` (Eq. 24).
//!
//! This module is being built up: so far it holds the rewards ([`reward`]); the chain, its
//! forward and backward passes, the criteria and the planners follow.

pub mod reward;

pub use reward::{ClosureReward, QuadraticReward, Reward, RewardMoments};
