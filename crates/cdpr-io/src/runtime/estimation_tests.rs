//! Sessions of a robot that sends cable lengths, on a mock clock: a pose estimate that
//! fails is neither silence nor a reason to drop the body.
#![allow(clippy::unwrap_used)]

use super::tests::config;
use super::*;
use crate::protocol::{FLAG_LENGTHS, MAX_CABLES, MeasurementPacket};
use crate::testing::{FakeLink, MockClock};
use cdpr_core::control_loop::{ControlLoop, LoopConfig};
use cdpr_core::controller::{Controller, ControllerConfig, DesiredState};
use cdpr_core::estimate::{EstimatorConfig, LengthEstimator};
use cdpr_core::math::{Pose, Vector2};
use cdpr_core::robot::CableRobot;
use cdpr_core::supervisor::{FaultReason, SupervisorConfig};

const PERIOD_NS: u64 = 1_000_000;

fn q0() -> Pose {
    Pose::new(0.23, 0.37, 0.31)
}

struct Still;
impl Reference for Still {
    fn desired(&self, _t: Real) -> DesiredState {
        DesiredState {
            pose: q0(),
            ..Default::default()
        }
    }
}

/// The paper's robot with its anchors 6 mm off in x (alternately) and 5 mm down.
fn off_drawings() -> CableRobot<4> {
    let mut r = CableRobot::paper();
    for (i, c) in r.cables.iter_mut().enumerate() {
        let dx = if i % 2 == 0 { 0.006 } else { -0.006 };
        c.anchor += Vector2::new(dx, -0.005);
    }
    r
}

/// A robot at rest at q0 that sends the lengths of `drawn` up to period `good_until`, and
/// those of the robot off its drawings after it.
fn lengths_robot(clock: &MockClock, good_until: u64) -> FakeLink {
    let drawn = CableRobot::paper().kinematics(&q0()).unwrap().lengths;
    let built = off_drawings().kinematics(&q0()).unwrap().lengths;
    FakeLink::new(clock.clone(), PERIOD_NS, 4, 50, move |k, last| {
        let l = if k < good_until { drawn } else { built };
        let mut lengths = [0.0; MAX_CABLES];
        lengths[..4].copy_from_slice(l.as_slice());
        Some(MeasurementPacket {
            sequence: k as u32,
            flags: FLAG_LENGTHS,
            robot_time_ns: k * PERIOD_NS,
            echo_stamp_ns: last.map_or(0, |c| c.controller_stamp_ns),
            cables: 4,
            lengths,
            ..Default::default()
        })
    })
}

fn lengths_session(good_until: u64) -> (Vec<PeriodRecord<4>>, Outcome<4>) {
    let clock = MockClock::default();
    let mut link = lengths_robot(&clock, good_until);
    let first = link.first().unwrap();
    let robot = CableRobot::paper();
    let mut loop_config = LoopConfig::for_robot(&robot);
    loop_config.supervisor = Some(SupervisorConfig {
        start_ramp_time: 0.0,
        ..SupervisorConfig::default()
    });
    let control = ControlLoop::new(
        robot.clone(),
        Controller::new(ControllerConfig::paper()).unwrap(),
        loop_config,
    )
    .unwrap();
    let sensing = Sensing::Lengths(LengthEstimator::new(robot, EstimatorConfig::default()));
    let mut config = config(2.0);
    config.start_pose = Some(q0());
    let mut runtime = Runtime::new(control, link, clock, sensing, config).unwrap();
    runtime.begin(first);
    let mut records = Vec::new();
    loop {
        let (r, ended) = runtime.period(&Still);
        records.push(r);
        if ended {
            break;
        }
    }
    (records, runtime.finish())
}

/// Not one length explained: Ready carries the weight at the declared start pose in every
/// period (it sent the 5 N floor before, and the body fell), the law never starts, and the
/// session ends `estimation_failed` right after the watchdog's 5 periods, not as silence.
#[test]
fn lengths_no_pose_explains_end_the_session_from_ready_holding_the_weight() {
    let (records, outcome) = lengths_session(0);
    let robot = CableRobot::paper();
    let kin = robot.kinematics(&q0()).unwrap();
    for r in &records {
        assert!(r.measurement.is_none());
        assert!(!r.report.controlled);
        let f = kin.cable_wrench(&r.tensions);
        assert!(
            (f - robot.gravity_wrench()).norm() < 1e-6,
            "t = {}: {} carries {f}",
            r.time,
            r.tensions
        );
    }
    assert_eq!(outcome.ending, Ending::EstimationFailed);
    assert!(records.len() <= 8, "{} periods", records.len());
    assert_eq!(outcome.estimation.estimated, 0);
    assert_eq!(outcome.estimation.unestimated, records.len() as u64);
    assert_eq!(outcome.link.missing, 0, "the robot sent every measurement");
    let first = outcome.control.supervisor().unwrap().first_fault();
    assert_eq!(first.map(|f| f.1), Some(FaultReason::EstimationFailed));
}

/// Estimates that fail mid-session: the hold of the last pose at once, and the session
/// ends `estimation_failed` (it ended `watchdog`, "the robot went silent", although the
/// robot sent every measurement).
#[test]
fn estimates_that_fail_mid_session_end_as_estimation_failed_not_silence() {
    let (records, outcome) = lengths_session(200);
    assert!(
        records[150].report.controlled,
        "the law ran on the estimates"
    );
    assert_eq!(outcome.ending, Ending::EstimationFailed);
    assert_eq!(outcome.link.missing, 0);
    assert!(outcome.estimation.estimated >= 200);
    assert!(outcome.estimation.unestimated > 0);
    let first = outcome.control.supervisor().unwrap().first_fault().unwrap();
    assert_eq!(first.1, FaultReason::EstimationFailed);
    assert!((first.0 - 0.2).abs() < 1.5e-3, "tripped at {}", first.0);
    // the hold after it carries the weight at the last estimated pose
    let last = records.last().unwrap();
    assert!(!last.report.controlled && last.report.hold_feasible);
}
