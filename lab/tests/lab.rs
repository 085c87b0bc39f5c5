//! The lab's tests: archives and the tables of RESULTS.md recomputed from them, and the
//! studies' statistics against closed forms and published values.

mod archive;
mod endpoints;
mod power;
mod runner;
mod stats;

use nnddp::rl::{EpisodeRecord, Timings};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;

/// A seeded generator.
fn rng(seed: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(seed)
}

/// One random episode of one process with the pouring task's `poured` outcome.
fn one_record() -> EpisodeRecord {
    EpisodeRecord {
        episode: 0,
        seed: 11,
        random: true,
        states: vec![vec![0.1], vec![0.2]],
        actions: vec![vec![0.3]],
        predictions: vec![None],
        rewards: vec![None, Some(-0.5)],
        stage_rewards: vec![],
        total_reward: -0.5,
        outcome: vec![("poured".into(), 0.4)],
        plans: vec![None],
        fits: vec![],
        timings: Timings::default(),
    }
}
