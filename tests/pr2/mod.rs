//! The robot task: Section V end to end on the simulated robot, the TCP bridge against a
//! fake robot server (a full episode and each fault), unreachable poses; the simulated
//! robot's pouring pose and stop (`sim_pose`).

#[cfg(feature = "sim")]
mod sim_pose;

use std::io::{BufRead, BufReader, Write};
use std::net::TcpListener;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use nalgebra::DVector;
use nnddp::ddp::{DdpConfig, DdpPlanner};
use nnddp::pr2::{PourPose, Pr2, Pr2Task, RemotePr2, RobotError, SafetyBounds};

/// The robot's fault behind a failed call, if that is what it is.
fn fault<T>(result: nnddp::Result<T>) -> Option<RobotError> {
    result
        .err()
        .and_then(|e| e.task_error::<RobotError>().cloned())
}

#[cfg(feature = "sim")]
use nnddp::pr2::{SimPr2, SimPr2Config};
use nnddp::rl::{EpisodeLog, LearnerConfig, ModelKind, OnlineLearner};
use nnddp::task::DecomposedTask;
use nnddp::{Error, LearningModel};
use serde_json::{Value, json};

#[cfg(feature = "sim")]
fn sim() -> SimPr2 {
    let mut config = SimPr2Config::default();
    config.scene.material.particles = 40;
    SimPr2::new(config).unwrap()
}

#[cfg(feature = "sim")]
#[test]
fn section_five_task_runs_on_the_simulated_robot_with_the_online_loop() {
    let mut task = Pr2Task::new(sim(), SafetyBounds::default(), 100.0).unwrap();
    assert_eq!(task.state_dims(), vec![2, 4, 8, 2]);
    let planner = DdpPlanner::new(DdpConfig::default()).unwrap();
    let mut learner =
        OnlineLearner::new(&task, &ModelKind::lwr(), LearnerConfig::default()).unwrap();
    for e in 0..5 {
        let r = learner.run_episode(&mut task, &planner).unwrap();
        assert_eq!(r.random, e < 3);
        assert!(r.total_reward.is_finite());
        assert!(r.states[3].iter().all(|v| (0.0..=1.0).contains(v)));
        let reached = &r.states[1];
        assert!(
            (reached[0] - r.actions[0][0]).abs() < 0.01
                && (reached[1] - r.actions[0][1]).abs() < 0.01
        );
    }
    assert!(
        task.robot().robot_seconds() > 5.0 * 30.0,
        "overheads and motion add up"
    );
}

#[cfg(feature = "sim")]
#[test]
fn unreachable_poses_are_rejected_with_the_reason() {
    let mut robot = sim();
    robot.wait_for_operator(1).unwrap();
    // The lip at the rim's height over the receiver: the tilted cup would hit the rim.
    match robot.move_to(PourPose {
        height: 0.0,
        distance: 0.0,
    }) {
        Err(e) => match e.task_error::<RobotError>() {
            Some(RobotError::Unreachable { reason }) => assert!(reason.contains("rim"), "{reason}"),
            _ => panic!("{e:?}"),
        },
        other => panic!("{:?}", other.map(|_| ())),
    }
    let mut config = SimPr2Config::default();
    config.scene.material.particles = 20;
    config.reach = [0.2, 0.3];
    let mut robot = SimPr2::new(config).unwrap();
    robot.wait_for_operator(1).unwrap();
    match robot.move_to(PourPose {
        height: 0.10,
        distance: 0.06,
    }) {
        Err(e) => match e.task_error::<RobotError>() {
            Some(RobotError::Unreachable { reason }) => {
                assert!(reason.contains("reach"), "{reason}")
            }
            _ => panic!("{e:?}"),
        },
        other => panic!("{:?}", other.map(|_| ())),
    }
    // The task refuses actions outside the safety bounds before the robot moves.
    let mut task = Pr2Task::new(sim(), SafetyBounds::default(), 100.0).unwrap();
    task.reset(0).unwrap();
    assert!(matches!(
        task.execute(&DVector::from_vec(vec![0.05, 0.5])),
        Err(Error::InvalidParameter { .. })
    ));
}

/// How the fake robot misbehaves.
#[derive(Clone, Copy)]
enum Fault {
    None,
    /// Reads this op and never answers.
    Silent(&'static str),
    /// Answers this op with a line that is not JSON.
    Garbage(&'static str),
    /// Claims another protocol version.
    Version(u64),
    /// Closes the connection when this op arrives.
    Drop(&'static str),
    /// Answers `read_amounts` with an impossible amount.
    OutOfRange,
    /// Answers this op one byte every 50 ms.
    Drip(&'static str),
    /// Answers this op with 1 MiB and no newline.
    Flood(&'static str),
    /// Answers this op after 600 ms (past the client's timeout), then serves on.
    Late(&'static str),
    /// Answers this op with another request's id.
    WrongId(&'static str),
    /// Sends a camera row with a string in it.
    JunkCameras,
    /// Reports a reached pose far from the request.
    FarPose,
}

/// The token the fake robot accepts.
const TOKEN: &str = "s3cret";

/// A fake robot on an ephemeral port; returns its address and the ops it received.
fn fake_robot(fault: Fault, connections: usize) -> (String, Arc<Mutex<Vec<String>>>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    let seen = Arc::new(Mutex::new(Vec::new()));
    let log = seen.clone();
    std::thread::spawn(move || {
        for stream in listener.incoming().take(connections) {
            let stream = stream.unwrap();
            let mut writer = stream.try_clone().unwrap();
            for line in BufReader::new(stream).lines() {
                let Ok(line) = line else { break };
                let req: Value = serde_json::from_str(&line).unwrap();
                let op = req["op"].as_str().unwrap().to_string();
                let id = req["id"].clone();
                log.lock().unwrap().push(op.clone());
                let mut reply = match (fault, op.as_str()) {
                    (Fault::Silent(o), _) if o == op => {
                        std::thread::sleep(Duration::from_millis(600));
                        continue;
                    }
                    (Fault::Garbage(o), _) if o == op => {
                        let _ = writeln!(writer, "this is not json");
                        continue;
                    }
                    (Fault::Drop(o), _) if o == op => break,
                    (_, "hello") if req["token"] != TOKEN => {
                        json!({"ok": false, "error": "unauthorized", "reason": "bad token"})
                    }
                    (Fault::Version(v), "hello") => json!({"ok": true, "version": v}),
                    (_, "hello") => json!({"ok": true, "version": 2}),
                    (_, "observe_receiver") => json!({"ok": true, "receiver": [0.03, 0.01]}),
                    (Fault::FarPose, "move_to") => {
                        json!({"ok": true, "reached": {"height": 1.9, "distance": -0.9}})
                    }
                    (_, "move_to") => {
                        json!({"ok": true, "reached": {"height": req["height"], "distance": req["distance"]}})
                    }
                    (Fault::JunkCameras, "shake") => {
                        json!({"ok": true, "cameras": [[0.0, -0.01, 1e-4, "x"], [0.0, 0.0, 1e-4, 0.1]]})
                    }
                    (_, "shake") => {
                        let a = req["amplitude"].as_f64().unwrap();
                        json!({"ok": true, "cameras": [[0.0, -0.01, 1e-4, 10.0 * a], [0.0, 0.0, 1e-4, 10.0 * a]]})
                    }
                    (Fault::OutOfRange, "read_amounts") => {
                        json!({"ok": true, "poured": 1.7, "spilled": 0.0})
                    }
                    (_, "read_amounts") => json!({"ok": true, "poured": 0.09, "spilled": 0.0}),
                    _ => json!({"ok": true}),
                };
                reply["id"] = match fault {
                    Fault::WrongId(o) if o == op => json!(999),
                    _ => id,
                };
                let text = reply.to_string();
                let sent = match fault {
                    Fault::Drip(o) if o == op => text.bytes().chain(*b"\n").try_for_each(|b| {
                        std::thread::sleep(Duration::from_millis(50));
                        writer.write_all(&[b])
                    }),
                    Fault::Flood(o) if o == op => writer.write_all(&vec![b'x'; 1 << 20]),
                    Fault::Late(o) if o == op => {
                        std::thread::sleep(Duration::from_millis(600));
                        writeln!(writer, "{text}")
                    }
                    _ => writeln!(writer, "{text}"),
                };
                if sent.is_err() {
                    break;
                }
            }
        }
    });
    (addr, seen)
}

fn connect_with(addr: &str, token: &str) -> nnddp::Result<RemotePr2> {
    RemotePr2::connect(
        addr,
        SafetyBounds::default(),
        token,
        Duration::from_secs(2),
        Duration::from_millis(300),
    )
}

fn connect(addr: &str) -> nnddp::Result<RemotePr2> {
    connect_with(addr, TOKEN)
}

fn episode(task: &mut Pr2Task<RemotePr2>) -> nnddp::Result<Vec<DVector<f64>>> {
    let mut states = vec![task.reset(3)?];
    for a in [vec![0.10, 0.06], vec![0.005], vec![]] {
        states.push(task.execute(&DVector::from_vec(a))?);
    }
    Ok(states)
}

#[test]
fn remote_robot_runs_a_full_episode() {
    let (addr, seen) = fake_robot(Fault::None, 1);
    let mut task = Pr2Task::new(connect(&addr).unwrap(), SafetyBounds::default(), 100.0).unwrap();
    let s = episode(&mut task).unwrap();
    assert_eq!(s[0].as_slice(), &[0.03, 0.01]);
    assert_eq!(s[1].as_slice(), &[0.10, 0.06, 0.03, 0.01]);
    assert_eq!(s[2].len(), 8);
    assert_eq!(s[3].as_slice(), &[0.09, 0.0]);
    let r3 = task.reward(3).unwrap().value(&s[3]).unwrap();
    assert!((r3 - (1.0 - 5.0 * (0.1 - 0.09))).abs() < 1e-12);
    let ops = seen.lock().unwrap().clone();
    assert_eq!(
        ops,
        [
            "hello",
            "wait_for_operator",
            "observe_receiver",
            "move_to",
            "shake",
            "read_amounts",
            "return_home"
        ]
    );
}

#[test]
fn remote_faults_give_typed_errors() {
    let (addr, _) = fake_robot(Fault::Version(1), 1);
    assert!(
        matches!(fault(connect(&addr)), Some(RobotError::Protocol { .. })),
        "wrong version"
    );
    let (addr, _) = fake_robot(Fault::Garbage("hello"), 1);
    assert!(
        matches!(fault(connect(&addr)), Some(RobotError::Protocol { .. })),
        "garbage line"
    );
    let (addr, _) = fake_robot(Fault::Silent("shake"), 1);
    let mut task = Pr2Task::new(connect(&addr).unwrap(), SafetyBounds::default(), 100.0).unwrap();
    assert!(
        matches!(fault(episode(&mut task)), Some(RobotError::Timeout { .. })),
        "no reply"
    );
    let (addr, _) = fake_robot(Fault::Drop("move_to"), 1);
    let mut task = Pr2Task::new(connect(&addr).unwrap(), SafetyBounds::default(), 100.0).unwrap();
    assert!(
        matches!(
            fault(episode(&mut task)),
            Some(RobotError::Disconnected { .. })
        ),
        "disconnect mid-episode"
    );
    let (addr, _) = fake_robot(Fault::OutOfRange, 1);
    let mut task = Pr2Task::new(connect(&addr).unwrap(), SafetyBounds::default(), 100.0).unwrap();
    assert!(
        matches!(fault(episode(&mut task)), Some(RobotError::Protocol { .. })),
        "poured 170 %"
    );
    // Out-of-range actions are refused before anything is sent.
    let (addr, seen) = fake_robot(Fault::None, 1);
    let mut robot = connect(&addr).unwrap();
    assert!(matches!(
        robot.move_to(PourPose {
            height: 0.05,
            distance: 0.5
        }),
        Err(Error::InvalidParameter { .. })
    ));
    assert!(matches!(
        robot.shake(0.2),
        Err(Error::InvalidParameter { .. })
    ));
    robot.return_home().unwrap();
    assert_eq!(seen.lock().unwrap().clone(), ["hello", "return_home"]);
}

#[test]
fn completed_episodes_survive_a_dropped_connection() {
    // The robot drops the connection in the second episode's shake.
    let listener_fault = Fault::Drop("shake");
    let (addr_ok, _) = fake_robot(Fault::None, 1);
    let dir = std::env::temp_dir().join(format!("nnddp-pr2-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = EpisodeLog::new(dir.join("episodes.jsonl"));
    let _ = std::fs::remove_file(log.path());
    let planner = DdpPlanner::new(DdpConfig::default()).unwrap();
    let mut task =
        Pr2Task::new(connect(&addr_ok).unwrap(), SafetyBounds::default(), 100.0).unwrap();
    let mut learner =
        OnlineLearner::new(&task, &ModelKind::lwr(), LearnerConfig::default()).unwrap();
    let first = learner.run_episode(&mut task, &planner).unwrap();
    log.append(&first).unwrap();
    let (addr_bad, _) = fake_robot(listener_fault, 1);
    *task.robot_mut() = connect(&addr_bad).unwrap();
    assert!(matches!(
        fault(learner.run_episode(&mut task, &planner)),
        Some(RobotError::Disconnected { .. })
    ));
    assert_eq!(log.load().unwrap(), vec![first]);
    assert_eq!(
        learner.history().len(),
        1,
        "the failed episode is not recorded"
    );
    assert!(
        learner.models().iter().all(|m| m.num_samples() == 1),
        "nor learned from"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_hostile_robot_server_cannot_hold_flood_or_fool_the_client() {
    let pose = PourPose {
        height: 0.10,
        distance: 0.06,
    };
    // No token, no robot.
    let (addr, _) = fake_robot(Fault::None, 1);
    assert!(matches!(
        fault(connect_with(&addr, "guess")),
        Some(RobotError::Protocol { .. })
    ));
    // One byte every 50 ms: the 300 ms deadline is for the whole reply.
    let (addr, _) = fake_robot(Fault::Drip("move_to"), 1);
    let mut robot = connect(&addr).unwrap();
    let start = std::time::Instant::now();
    assert!(matches!(
        fault(robot.move_to(pose)),
        Some(RobotError::Timeout { .. })
    ));
    assert!(
        start.elapsed() < Duration::from_millis(900),
        "{:?}",
        start.elapsed()
    );
    // 1 MiB without a newline: refused at the line limit, quoted briefly.
    let (addr, _) = fake_robot(Fault::Flood("move_to"), 1);
    let mut robot = connect(&addr).unwrap();
    match robot.move_to(pose) {
        Err(e) if matches!(e.task_error(), Some(RobotError::Protocol { .. })) => {
            assert!(e.to_string().len() < 400, "{e}")
        }
        other => panic!("{:?}", other.map(|_| ())),
    }
    assert!(!robot.is_alive());
    // A late reply is never taken for the next request's: the connection is dead.
    let (addr, seen) = fake_robot(Fault::Late("move_to"), 1);
    let mut robot = connect(&addr).unwrap();
    assert!(matches!(
        fault(robot.move_to(pose)),
        Some(RobotError::Timeout { .. })
    ));
    std::thread::sleep(Duration::from_millis(400));
    assert!(matches!(
        fault(robot.return_home()),
        Some(RobotError::Disconnected { .. })
    ));
    assert_eq!(
        seen.lock().unwrap().clone(),
        ["hello", "move_to"],
        "nothing sent after"
    );
    // A reply to another request, junk in a camera row, a pose the robot did not reach.
    let (addr, _) = fake_robot(Fault::WrongId("observe_receiver"), 1);
    assert!(matches!(
        fault(connect(&addr).unwrap().observe_receiver()),
        Some(RobotError::Protocol { .. })
    ));
    let (addr, _) = fake_robot(Fault::JunkCameras, 1);
    assert!(matches!(
        fault(connect(&addr).unwrap().shake(0.005)),
        Some(RobotError::Protocol { .. })
    ));
    let (addr, _) = fake_robot(Fault::FarPose, 1);
    assert!(matches!(
        fault(connect(&addr).unwrap().move_to(pose)),
        Some(RobotError::Protocol { .. })
    ));
}
