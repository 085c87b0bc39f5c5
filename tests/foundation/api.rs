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

#[test]
fn a_worlds_error_is_a_task_error_found_by_its_type() {
    #[derive(Debug, thiserror::Error, PartialEq)]
    #[error("the arm is out of reach")]
    struct ArmFault;
    let e = Error::task("my arm", ArmFault);
    assert_eq!(e.to_string(), "my arm: the arm is out of reach");
    assert_eq!(e.task_error::<ArmFault>(), Some(&ArmFault));
    assert!(e.task_error::<std::io::Error>().is_none());
    let robot: Error = nnddp::pr2::RobotError::Timeout {
        what: "a reply".into(),
    }
    .into();
    assert!(matches!(
        robot.task_error::<nnddp::pr2::RobotError>(),
        Some(nnddp::pr2::RobotError::Timeout { .. })
    ));
    assert!(Error::invalid("x", "y").task_error::<ArmFault>().is_none());
}

#[test]
fn a_bad_parameter_is_named_by_its_full_path() {
    use nnddp::nn::{NnConfig, StopRule, TrainConfig};
    let bad_stop = StopRule::Plateau {
        rel_tol: 2.0,
        halvings: 3,
        abs_tol: 0.0,
    };
    let mut params = NnConfig::default();
    params.train.stop = bad_stop;
    let e = params.validate().unwrap_err().to_string();
    assert!(
        e.contains("`train.stop.rel_tol`") && e.contains("2 is not in (0, 1)"),
        "{e}"
    );
    let params = NnConfig {
        error_train: Some(TrainConfig {
            stop: bad_stop,
            ..TrainConfig::default()
        }),
        ..NnConfig::default()
    };
    let e = params.validate().unwrap_err().to_string();
    assert!(e.contains("`error_train.stop.rel_tol`"), "{e}");
    let mut params = NnConfig::default();
    params.train.optimizer = nnddp::nn::Optimizer::Adam {
        lr: -1.0,
        beta1: 0.9,
        beta2: 0.999,
        eps: 1e-8,
    };
    let e = params.validate().unwrap_err().to_string();
    assert!(e.contains("`train.optimizer.lr`"), "{e}");
    let e = CemConfig {
        elites: 100,
        ..CemConfig::default()
    }
    .validate()
    .unwrap_err()
    .to_string();
    assert!(e.contains("`elites`") && e.contains("is more than"), "{e}");
}

#[test]
fn the_prelude_and_rand_distr_are_enough_for_a_plan() {
    use nnddp::prelude::*;
    use nnddp::rand_distr::{Distribution, Normal};
    let mut rng = <rand::rngs::Xoshiro256PlusPlus as rand::SeedableRng>::seed_from_u64(2);
    let noise = Normal::new(0.0, 0.1).unwrap().sample(&mut rng);
    let model = LinearModel::new(
        DMatrix::from_row_slice(1, 2, &[1.0, 1.0]),
        DVector::zeros(1),
    )
    .unwrap();
    let bounds = ActionBounds::from_pairs(&[(-1.0, 1.0)]).unwrap();
    let target =
        QuadraticReward::target(DVector::from_vec(vec![0.5]), &DVector::from_vec(vec![1.0]))
            .unwrap();
    let chain = Chain::new(
        &[1, 1],
        vec![Process {
            model: &model,
            bounds: &bounds,
        }],
        vec![None, Some(&target as &dyn Reward)],
    )
    .unwrap();
    let x0 = Gaussian::point(DVector::from_vec(vec![noise])).unwrap();
    let plan = DdpPlanner::default()
        .plan(&chain, &PlanRequest::new(0, x0))
        .unwrap();
    assert!((plan.first()[0] - (0.5 - noise)).abs() < 1e-3, "{plan:?}");
}

mod prelude_leaves_result_alone {
    use nnddp::prelude::*;

    /// A program's own two-parameter `Result` next to the prelude (it broke when the
    /// prelude exported the crate's one-parameter alias).
    fn parse(text: &str) -> Result<f64, Box<dyn std::error::Error>> {
        let x: f64 = text.parse()?;
        let g = Gaussian::point(DVector::from_vec(vec![x]))?;
        Ok(g.mean()[0])
    }

    #[test]
    fn a_programs_own_result_still_means_std_result() {
        assert_eq!(parse("2.5").unwrap(), 2.5);
        assert!(parse("x").is_err());
        // The names a trial driver needs are in the prelude too.
        let _ = TrialConfig {
            episodes: 1,
            checkpoint_every: 0,
        };
        let _: Option<&StagePlan> = None;
        let _: Option<Step> = None;
    }
}
