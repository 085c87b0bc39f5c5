//! The state machine on its own: phase order, stop rules, speeds, flow feedback, shaking.

use nnddp::pour::{
    FlowControl, FlowStatus, FlowStop, GripperPose, Motion, Phase, StateMachine, TaskConfig,
};

const DT: f64 = 1.0 / 240.0;

fn machine(flow: FlowControl) -> StateMachine {
    machine_with(flow, &TaskConfig::default())
}

fn machine_with(flow: FlowControl, task: &TaskConfig) -> StateMachine {
    let start = GripperPose {
        position: [-0.25, 0.0, 0.05],
        tilt: 0.0,
    };
    StateMachine::new(Motion::default(), flow, task, 100, start)
}

/// Runs until `phase` is left or `limit` steps pass, with `status` from the step count;
/// returns the visited phases and the poses.
fn run(
    m: &mut StateMachine,
    limit: usize,
    status: impl Fn(usize, &StateMachine) -> FlowStatus,
) -> (Vec<Phase>, Vec<GripperPose>) {
    let (mut phases, mut poses) = (vec![m.phase()], vec![m.pose()]);
    for i in 0..limit {
        let s = status(i, m);
        poses.push(m.advance(DT, s));
        if phases.last() != Some(&m.phase()) {
            phases.push(m.phase());
        }
        if m.phase() == Phase::Done {
            break;
        }
    }
    (phases, poses)
}

#[test]
fn phases_follow_in_order_and_the_target_stops_the_flow() {
    let mut m = machine(FlowControl::default());
    // The authors' target, a_rcv = 0.3 at 0.0055 per particle.
    assert_eq!(m.target_count(), 55);
    m.start_move([0.0, 0.02, 0.13]);
    // Material arrives once the cup has tilted past 1 rad.
    let (phases, poses) = run(&mut m, 20_000, |_, m| {
        let poured = if m.pose().tilt > 1.0 { 60 } else { 0 };
        FlowStatus {
            poured,
            ..FlowStatus::default()
        }
    });
    use Phase::*;
    assert_eq!(
        phases,
        vec![Lift, Travel, Descend, Approach, Flow, Return, Settle, Done]
    );
    assert_eq!(m.stop_reason(), Some(FlowStop::TargetReached));
    let last = poses.last().unwrap();
    assert_eq!(last.tilt, 0.0);
    assert_eq!(last.position, [0.0, 0.02, 0.13]);
    let top = poses.iter().map(|p| p.position[2]).fold(0.0, f64::max);
    assert!(
        (top - Motion::default().travel_height).abs() < 1e-12,
        "the cup travels at the travel height"
    );
    let max_tilt = poses.iter().map(|p| p.tilt).fold(0.0, f64::max);
    assert!(
        max_tilt > 1.0 && max_tilt < 1.1,
        "stopped right after the target: {max_tilt}"
    );
    // Never faster than the configured speeds.
    for w in poses.windows(2) {
        let d: f64 = (0..3)
            .map(|i| (w[1].position[i] - w[0].position[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(d <= Motion::default().speed * DT + 1e-12);
        assert!((w[1].tilt - w[0].tilt).abs() <= Motion::default().return_speed * DT + 1e-12);
    }
}

#[test]
fn spill_limit_and_timeout_stop_the_flow() {
    let mut m = machine(FlowControl::default());
    m.start_move([0.0, 0.0, 0.13]);
    run(&mut m, 20_000, |_, m| FlowStatus {
        spilled: if m.pose().tilt > 0.5 { 5 } else { 0 },
        ..FlowStatus::default()
    });
    assert_eq!(m.stop_reason(), Some(FlowStop::SpillLimit));
    let mut m = machine(FlowControl::default());
    m.start_move([0.0, 0.0, 0.13]);
    let (_, poses) = run(&mut m, 20_000, |_, _| FlowStatus::default());
    assert_eq!(m.stop_reason(), Some(FlowStop::Timeout));
    let max_tilt = poses.iter().map(|p| p.tilt).fold(0.0, f64::max);
    assert!(
        (max_tilt - 2.4).abs() < 1e-12,
        "tips to the largest angle: {max_tilt}"
    );
}

#[test]
fn tipping_holds_and_backs_off_with_the_flow() {
    let mut m = machine(FlowControl::Tipping {
        speed: 0.8,
        pour_speed: 0.8,
        slow_from: 0.0,
        back_speed: 0.8,
        vibration_amplitude: 0.0,
        vibration_frequency: 0.0,
        max_angle: 2.4,
        hold_fraction: 0.04,
    });
    m.start_move([0.0, 0.0, 0.13]);
    while m.phase() != Phase::Flow {
        m.advance(DT, FlowStatus::default());
    }
    for _ in 0..100 {
        m.advance(DT, FlowStatus::default());
    }
    let t0 = m.pose().tilt;
    m.advance(
        DT,
        FlowStatus {
            flowing: 5,
            ..FlowStatus::default()
        },
    );
    assert_eq!(m.pose().tilt, t0, "holds while the flow is moderate");
    m.advance(
        DT,
        FlowStatus {
            flowing: 8,
            ..FlowStatus::default()
        },
    );
    assert!(m.pose().tilt < t0, "tips back when the flow is strong");
    m.advance(
        DT,
        FlowStatus {
            flowing: 1,
            ..FlowStatus::default()
        },
    );
    assert!(
        (m.pose().tilt - t0).abs() < 1e-12,
        "tips on when it weakens"
    );
}

#[test]
fn shaking_moves_along_the_cup_axis_within_the_amplitude() {
    let flow = FlowControl::Shaking {
        angle: 1.2,
        amplitude: 0.01,
        frequency: 4.0,
        tilt_speed: 0.8,
    };
    let mut m = machine(flow);
    let target = [0.0, 0.0, 0.13];
    m.start_move(target);
    while m.phase() != Phase::Flow {
        m.advance(DT, FlowStatus::default());
    }
    let mut extreme: f64 = 0.0;
    for _ in 0..600 {
        let p = m.advance(DT, FlowStatus::default());
        let d = [
            p.position[0] - target[0],
            p.position[1] - target[1],
            p.position[2] - target[2],
        ];
        let along = d[0] * p.tilt.sin() + d[2] * p.tilt.cos();
        let across = d[0] * p.tilt.cos() - d[2] * p.tilt.sin();
        assert!(across.abs() < 1e-12 && d[1] == 0.0);
        assert!(along.abs() <= 0.01 + 1e-12);
        extreme = extreme.max(along.abs());
    }
    assert!(extreme > 0.009, "reaches the amplitude: {extreme}");
    assert_eq!(m.pose().tilt, 1.2);
}

/// The machine at the start of its flow phase, with the default flow control.
fn flowing_machine() -> StateMachine {
    flowing_machine_with(&TaskConfig::default())
}

fn flowing_machine_with(task: &TaskConfig) -> StateMachine {
    let mut m = machine_with(FlowControl::default(), task);
    m.start_move([0.0, 0.0, 0.10]);
    while m.phase() != Phase::Flow {
        m.advance(DT, FlowStatus::default());
    }
    m
}

#[test]
fn tipping_slows_down_near_the_flow_and_backs_off_from_predicted_misses() {
    let FlowControl::Tipping {
        speed,
        pour_speed,
        slow_from,
        back_speed,
        ..
    } = FlowControl::default()
    else {
        panic!("tipping is the default")
    };
    let mut m = flowing_machine();
    let mut last = m.pose().tilt;
    while m.pose().tilt < slow_from - 0.01 {
        m.advance(DT, FlowStatus::default());
        let step = m.pose().tilt - last;
        assert!((step - speed * DT).abs() < 1e-12, "fast approach: {step}");
        last = m.pose().tilt;
    }
    m.advance(DT, FlowStatus::default());
    last = m.pose().tilt;
    m.advance(DT, FlowStatus::default());
    assert!(
        (m.pose().tilt - last - pour_speed * DT).abs() < 1e-12,
        "slow beyond {slow_from}"
    );
    // One particle in the air that will miss the receiver: tip back at once.
    last = m.pose().tilt;
    m.advance(
        DT,
        FlowStatus {
            flowing: 1,
            missing: 1,
            ..FlowStatus::default()
        },
    );
    assert!((last - m.pose().tilt - back_speed * DT).abs() < 1e-12);
    assert_eq!(m.stop_reason(), None);
}

/// The shaking stop counts the material on the lip as on its way (shaking throws it over
/// in bursts); the tipping stop, whose flow feedback meters it, does not.
#[test]
fn the_shaking_stop_counts_what_is_on_the_lip() {
    let shaking = FlowControl::Shaking {
        angle: 1.5,
        amplitude: 0.004,
        frequency: 4.0,
        tilt_speed: 0.8,
    };
    let on_lip = FlowStatus {
        poured: 50,
        flowing: 2,
        leaving: 3,
        ..FlowStatus::default()
    };
    let mut m = flowing_machine();
    m.set_flow(shaking);
    m.advance(DT, on_lip);
    assert_eq!(m.stop_reason(), Some(FlowStop::TargetReached));
    let mut m = flowing_machine();
    m.advance(DT, on_lip);
    assert_eq!(
        m.stop_reason(),
        None,
        "tipping waits for them to leave the cup"
    );
}

#[test]
fn stops_count_particles_where_they_will_land() {
    // 50 in the receiver and 5 in the air headed into it: the target (55) is reached.
    let mut m = flowing_machine();
    m.advance(
        DT,
        FlowStatus {
            poured: 50,
            flowing: 5,
            ..FlowStatus::default()
        },
    );
    assert_eq!(m.stop_reason(), Some(FlowStop::TargetReached));
    // 50 in the receiver and 5 in the air that will miss: not the target, but the spill
    // limit (5) counts them.
    let mut m = flowing_machine();
    m.advance(
        DT,
        FlowStatus {
            poured: 50,
            flowing: 5,
            missing: 5,
            ..FlowStatus::default()
        },
    );
    assert_eq!(m.stop_reason(), Some(FlowStop::SpillLimit));
    let mut m = flowing_machine();
    m.advance(
        DT,
        FlowStatus {
            poured: 50,
            flowing: 5,
            missing: 4,
            ..FlowStatus::default()
        },
    );
    assert_eq!(m.stop_reason(), None, "51 counted in, 4 on their way out");
}

#[test]
fn the_plain_stop_counts_only_landed_spill() {
    let plain = TaskConfig {
        landing_prediction: false,
        ..TaskConfig::default()
    };
    let after = |poured, spilled, flowing, missing| {
        let mut m = flowing_machine_with(&plain);
        m.advance(
            DT,
            FlowStatus {
                poured,
                spilled,
                flowing,
                missing,
                leaving: 0,
            },
        );
        m
    };
    // 5 in the air predicted to miss: the plain stop neither stops nor counts them as
    // missing; they count as headed into the receiver (50 + 5 reaches the target of 55).
    assert_eq!(
        after(40, 0, 5, 5).stop_reason(),
        None,
        "nothing landed outside"
    );
    assert_eq!(
        after(50, 0, 5, 5).stop_reason(),
        Some(FlowStop::TargetReached)
    );
    // 5 on the ground: the spill limit.
    assert_eq!(after(20, 5, 0, 0).stop_reason(), Some(FlowStop::SpillLimit));
    // A predicted miss does not make the cup tip back: it keeps tipping.
    let last = flowing_machine_with(&plain).pose().tilt;
    let tilt = after(0, 0, 1, 1).pose().tilt;
    assert!(tilt > last, "{tilt} after {last}");
}

#[test]
fn tipping_vibrates_along_the_cup_axis() {
    let FlowControl::Tipping {
        vibration_amplitude,
        ..
    } = FlowControl::default()
    else {
        panic!("tipping is the default")
    };
    let mut m = flowing_machine();
    let centre = [0.0, 0.0, 0.10];
    let mut extreme: f64 = 0.0;
    for _ in 0..240 {
        let p = m.advance(DT, FlowStatus::default());
        let d = [p.position[0] - centre[0], p.position[2] - centre[2]];
        let along = d[0] * p.tilt.sin() + d[1] * p.tilt.cos();
        let across = d[0] * p.tilt.cos() - d[1] * p.tilt.sin();
        assert!(across.abs() < 1e-12 && p.position[1] == centre[1]);
        assert!(along.abs() <= vibration_amplitude + 1e-12);
        extreme = extreme.max(along.abs());
    }
    assert!(extreme > 0.9 * vibration_amplitude, "{extreme}");
}

#[test]
fn after_backing_off_the_tipping_returns_fast_to_where_the_flow_started() {
    let FlowControl::Tipping {
        speed, pour_speed, ..
    } = FlowControl::default()
    else {
        panic!("tipping is the default")
    };
    let mut m = flowing_machine();
    while m.pose().tilt < 1.4 {
        m.advance(DT, FlowStatus::default());
    }
    // A flow starts at 1.4 rad and is too strong: the cup tips back.
    let strong = FlowStatus {
        flowing: 20,
        ..FlowStatus::default()
    };
    let flow_tilt = m.pose().tilt;
    for _ in 0..60 {
        m.advance(DT, strong);
    }
    assert!(m.pose().tilt < flow_tilt - 0.3, "{}", m.pose().tilt);
    // Quiet again: fast up to 0.1 rad short of where the flow started, slowly beyond.
    let mut last = m.pose().tilt;
    let mut steps = Vec::new();
    while m.pose().tilt < flow_tilt {
        m.advance(DT, FlowStatus::default());
        steps.push((last, m.pose().tilt - last));
        last = m.pose().tilt;
    }
    for (at, step) in steps {
        let expected = if at < flow_tilt - 0.1 {
            speed
        } else {
            pour_speed
        };
        assert!((step - expected * DT).abs() < 1e-12, "at {at}: {step}");
    }
}
