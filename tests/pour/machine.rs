//! The state machine on its own: phase order, stop rules, speeds, flow feedback, shaking.

use nnddp::pour::{
    FlowControl, FlowStatus, FlowStop, GripperPose, Motion, Phase, StateMachine, TaskSettings,
};

const DT: f64 = 1.0 / 240.0;

fn machine(flow: FlowControl) -> StateMachine {
    let start = GripperPose {
        position: [-0.25, 0.0, 0.05],
        tilt: 0.0,
    };
    StateMachine::new(
        Motion::default(),
        flow,
        &TaskSettings::default(),
        100,
        start,
    )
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
    assert_eq!(m.target_count(), 40);
    m.start_move([0.0, 0.02, 0.13]);
    // Material arrives once the cup has tilted past 1 rad.
    let (phases, poses) = run(&mut m, 20_000, |_, m| {
        let poured = if m.pose().tilt > 1.0 { 45 } else { 0 };
        FlowStatus {
            poured,
            spilled: 0,
            flowing: 0,
        }
    });
    use Phase::*;
    assert_eq!(
        phases,
        vec![Lift, Travel, Descend, Flow, Return, Settle, Done]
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
        poured: 0,
        spilled: if m.pose().tilt > 0.5 { 5 } else { 0 },
        flowing: 0,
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
