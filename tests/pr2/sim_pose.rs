//! The simulated robot's pouring pose and its stop: the pose is where the lip is while
//! shaking, the planned height is in effect, poses below the table are refused, and the
//! shaking stops at the target amount when the flow is gentle.

use nalgebra::DVector;
use nnddp::pour::PourTask;
use nnddp::pr2::{PourPose, Pr2, RobotError, SafetyBounds, SimPr2, SimPr2Config};
use nnddp::task::DecomposedTask;

use super::sim;

/// Regression: the pose's height and distance were those of the upright cup's lip; tilted
/// to the shaking angle (1.5 rad) the lip sat about 10 cm lower and 2 cm nearer, below the
/// receiver's rim against its wall, so nothing flew and the flow ran on over the lip after
/// the stop (a run poured about 19 particles against a target of 10).
#[test]
fn the_pose_is_where_the_lip_is_while_shaking() {
    let config = SimPr2Config::default();
    let g = config.scene.geometry;
    let rim = g.wall + g.receiver_inner[2];
    let mut robot = SimPr2::new(config).unwrap();
    let amplitude = 0.004;
    for (seed, height, distance) in [(1, 0.08, 0.05), (2, 0.14, 0.07)] {
        robot.wait_for_operator(seed).unwrap();
        let receiver = robot.observe_receiver().unwrap();
        robot.move_to(PourPose { height, distance }).unwrap();
        robot.shake(amplitude).unwrap();
        // When the flow stops the cup is still at the shaking tilt, off its pose by at most
        // the shaking amplitude along its axis.
        let lip = robot.scene().lip_position().unwrap();
        let tol = amplitude + 0.001;
        assert!(
            (lip[2] - rim - height).abs() < tol,
            "lip {:.4} above the rim, planned {height}",
            lip[2] - rim
        );
        assert!(
            (receiver[0] - lip[0] - distance).abs() < tol,
            "lip {:.4} from the centre, planned {distance}",
            receiver[0] - lip[0]
        );
        assert!(
            robot.scene().summary().unwrap().max_flowing > 0,
            "the material falls through the air"
        );
        robot.read_amounts().unwrap();
    }
}

/// At the gentlest amplitude of the safety bounds the stop binds: the poured amount ends
/// within two particles of the target of 10 (measured over six seeds: 9 to 11), counting
/// what was in the air and on the lip when the target was reached.
#[test]
fn a_gentle_shake_stops_at_the_target() {
    let mut robot = SimPr2::new(SimPr2Config::default()).unwrap();
    let amplitude = SafetyBounds::default().amplitude[0];
    for seed in 100..103 {
        robot.wait_for_operator(seed).unwrap();
        robot
            .move_to(PourPose {
                height: 0.09,
                distance: 0.05,
            })
            .unwrap();
        robot.shake(amplitude).unwrap();
        let amounts = robot.read_amounts().unwrap();
        assert!(
            (amounts.poured - 0.1).abs() <= 0.02 + 1e-9,
            "seed {seed}: poured {}",
            amounts.poured
        );
        assert!(
            amounts.spilled <= 0.01 + 1e-9,
            "seed {seed}: spilled {}",
            amounts.spilled
        );
    }
}

/// Regression: the pouring height `SimPr2::move_to` plans (`PourTask::set_pour_height`)
/// was ignored, the cup always moved at `motion.pour_height`, so the robot's height action
/// changed nothing.
#[test]
fn the_pour_height_set_for_an_episode_is_where_the_cup_pours() {
    let mut scene = SimPr2Config::robot_scene();
    scene.material.particles = 40;
    let lip_z = |height: Option<f64>| {
        let mut task = PourTask::new(scene.clone()).unwrap();
        task.reset(1).unwrap();
        task.execute(&DVector::from_element(1, 0.5)).unwrap();
        if let Some(h) = height {
            task.set_pour_height(h).unwrap();
        }
        task.execute(&DVector::from_vec(vec![-0.06, 0.0])).unwrap();
        task.execute(&DVector::zeros(0)).unwrap()[3]
    };
    let (low, high) = (lip_z(Some(0.12)), lip_z(Some(0.17)));
    assert!((high - low - 0.05).abs() < 0.005, "lip at {low} and {high}");
    assert_eq!(lip_z(None), lip_z(Some(scene.motion.pour_height)));
}

/// A pose whose cup would end below the table is refused with the reason.
#[test]
fn a_cup_below_the_table_is_unreachable() {
    let mut robot = sim();
    robot.wait_for_operator(1).unwrap();
    let err = robot
        .move_to(PourPose {
            height: -0.06,
            distance: 0.08,
        })
        .map(|_| ())
        .unwrap_err();
    match err.task_error::<RobotError>() {
        Some(RobotError::Unreachable { reason }) => assert!(reason.contains("table"), "{reason}"),
        _ => panic!("{err:?}"),
    }
    assert!(
        robot
            .move_to(PourPose {
                height: SafetyBounds::default().height[0],
                distance: 0.08,
            })
            .is_ok(),
        "the lowest height of the safety bounds is reachable"
    );
}
