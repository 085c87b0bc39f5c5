//! Newcomer-facing API: defaults that are valid, re-exports, errors users can raise.

use nnddp::ddp::{CemConfig, CemPlanner, DdpConfig, DdpPlanner};
use nnddp::{Error, nalgebra, rand};

#[test]
fn the_default_planners_are_the_validated_default_configs() {
    let d = DdpPlanner::default();
    assert_eq!(
        format!("{d:?}"),
        format!("{:?}", DdpPlanner::new(DdpConfig::default()).unwrap())
    );
    let c = CemPlanner::default();
    assert_eq!(
        format!("{c:?}"),
        format!("{:?}", CemPlanner::new(CemConfig::default()).unwrap())
    );
    DdpPlanner::new(DdpConfig::paper()).unwrap();
}

#[test]
fn a_users_error_keeps_its_source_and_says_where() {
    let io = std::io::Error::other("gripper jammed");
    let e = Error::user("my robot, stage 1", io);
    assert_eq!(e.to_string(), "my robot, stage 1: gripper jammed");
    let source = std::error::Error::source(&e).expect("the source is kept");
    assert_eq!(source.to_string(), "gripper jammed");
}

#[test]
fn the_reexported_crates_are_the_ones_the_api_takes() {
    use rand::SeedableRng;
    let v: nalgebra::DVector<f64> = nalgebra::dvector![1.0, 2.0];
    let g = nnddp::Gaussian::point(v).unwrap();
    assert_eq!(g.dim(), 2);
    let _rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(1);
}
