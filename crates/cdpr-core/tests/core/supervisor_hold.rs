//! The supervisor off the nominal path: the hold ramps, a lost cable, a broken load cell,
//! the watchdog and the E-stop in every state, the start ramp, the bounded transition log.

use super::supervisor::*;
use cdpr_core::prelude::*;

/// On a fault the tensions ramp linearly from their value at the trip to the hold within
/// `hold_ramp_time` (checked at every period of the ramp), and the hold balances gravity at
/// the last valid pose.
#[test]
fn hold_ramps_along_its_way_to_gravity_balance() {
    let (mut c, mut out, t0) = running(CableRobot::paper(), 10);
    let robot = CableRobot::paper();
    let at_trip = out.tensions;
    let far = pose0() + Pose::new(0.0, -0.5, 0.0);
    let r = c.step(&input(t0, Some(at(pose0())), None, far), &mut out);
    assert_eq!(r.tripped, Some(FaultReason::TrackingError));
    let kin = robot.kinematics(&pose0()).unwrap();
    let hold = distribute(
        &kin,
        &(-robot.gravity_wrench()),
        robot.tension_min,
        robot.tension_max,
        TensionMethod::Bounded,
    )
    .unwrap()
    .tensions;
    for k in 0..=60 {
        let t = t0 + k as f64 * DT;
        let r = c.step(&input(t, Some(at(pose0())), None, far), &mut out);
        assert!(!r.controlled && r.state == SupervisorState::Holding);
        let s = (k as f64 * DT / 0.05).min(1.0);
        let expected = at_trip * (1.0 - s) + hold * s;
        assert!(
            (out.tensions - expected).amax() < 1e-6,
            "period {k}: {} vs {expected}",
            out.tensions
        );
    }
    assert!((kin.cable_wrench(&out.tensions) - robot.gravity_wrench()).norm() < 1e-6);
    let transitions: Vec<_> = c.supervisor().unwrap().transitions().copied().collect();
    assert_eq!(transitions.len(), 2);
    assert_eq!(transitions[0].to, SupervisorState::Running);
    assert_eq!(transitions[1].reason, FaultReason::TrackingError);
    c.reset();
    assert_eq!(c.state(), SupervisorState::Ready);
}

/// A slack cable on the 6-cable robot: the five others can hold the body, so the loop
/// degrades (names the cable, keeps the tensions in limits, balances gravity without it).
/// On the 4-cable robot an upper cable's loss leaves no admissible hold, and the report says so.
#[test]
fn lost_cable_degrades_a_redundant_robot_and_is_reported_on_a_minimal_one() {
    let (mut c, mut out, t0) = running(six(), 10);
    let mut slack = out.tensions;
    slack[4] = 0.0;
    let r = c.step(
        &input(t0, Some(at(pose0())), Some(slack), pose0()),
        &mut out,
    );
    assert_eq!(r.tripped, Some(FaultReason::CableLost));
    assert_eq!(r.state, SupervisorState::Degraded);
    assert_eq!(r.failed_cables.numbers().collect::<Vec<_>>(), vec![5]);
    for k in 1..=60 {
        let r = c.step(
            &input(t0 + k as f64 * DT, Some(at(pose0())), None, pose0()),
            &mut out,
        );
        assert!(r.hold_feasible && r.state == SupervisorState::Degraded);
    }
    assert!(in_limits(&out.tensions));
    let robot = six();
    let kin = robot.kinematics(&pose0()).unwrap();
    let mut applied = out.tensions;
    applied[4] = 0.0;
    assert!((kin.cable_wrench(&applied) - robot.gravity_wrench()).norm() < 1e-6);
    // resume: the controller runs again on the five remaining cables
    c.resume(t0 + 0.1);
    let r = c.step(
        &input(t0 + 0.101, Some(at(pose0())), None, pose0()),
        &mut out,
    );
    assert!(r.controlled && r.state == SupervisorState::Running, "{r:?}");
    assert_eq!(r.failed_cables.numbers().collect::<Vec<_>>(), vec![5]);

    let (mut c, mut out, t0) = running(CableRobot::paper(), 10);
    let mut slack = out.tensions;
    slack[0] = 0.0;
    let r = c.step(
        &input(t0, Some(at(pose0())), Some(slack), pose0()),
        &mut out,
    );
    assert_eq!(r.tripped, Some(FaultReason::CableLost));
    assert_eq!(r.state, SupervisorState::Holding);
    assert!(
        !r.hold_feasible,
        "three cables of the paper robot cannot hold its body"
    );
    // the lost cable is sent tau_min from the trip on (it was sent its old 40 N before)
    for k in 0..=60 {
        c.step(
            &input(t0 + k as f64 * DT, Some(at(pose0())), None, pose0()),
            &mut out,
        );
        assert_eq!(out.tensions[0], 5.0, "period {k} after the loss");
    }
}

/// A NaN in one load-cell reading is a broken sensor (`non_finite_measurement`), never a
/// lost cable: `!(t >= slack)` used to be true for NaN and declared the cable failed.
#[test]
fn a_nan_tension_reading_is_not_a_lost_cable() {
    let (mut c, mut out, t0) = running(CableRobot::paper(), 10);
    let mut reading = out.tensions;
    reading[1] = f64::NAN;
    let r = c.step(
        &input(t0, Some(at(pose0())), Some(reading), pose0()),
        &mut out,
    );
    assert_eq!(r.tripped, Some(FaultReason::NonFiniteMeasurement));
    assert!(r.failed_cables.is_empty());
    assert!(r.hold_feasible);
}

/// The watchdog watches in every state: a robot silent (or sending only NaN poses) while
/// Ready or Holding trips `watchdog` once, after `watchdog_periods` (it used to run only
/// while Running, so a held robot could fall silent unnoticed).
#[test]
fn the_watchdog_runs_in_every_state() {
    // Holding, silent
    let (mut c, mut out, t0) = running(CableRobot::paper(), 10);
    c.request_hold(t0);
    let mut trips = Vec::new();
    for k in 0..20 {
        let m = (k < 3).then(|| at(pose0()));
        let r = c.step(&input(t0 + k as f64 * DT, m, None, pose0()), &mut out);
        trips.extend(r.tripped.map(|t| (k, t)));
    }
    // last arrival at k = 2; more than 5.5 periods later is k = 8
    assert_eq!(trips, vec![(8, FaultReason::Watchdog)]);
    assert_eq!(c.state(), SupervisorState::Holding);
    let last = c
        .supervisor()
        .unwrap()
        .transitions()
        .last()
        .copied()
        .unwrap();
    assert_eq!(
        (last.from, last.to, last.reason),
        (
            SupervisorState::Holding,
            SupervisorState::Holding,
            FaultReason::Watchdog
        )
    );
    // Ready, NaN poses only after the first
    let mut c = control(CableRobot::paper(), ControllerConfig::paper());
    let mut trips = Vec::new();
    for k in 0..20 {
        let m = if k == 0 {
            at(pose0())
        } else {
            at(Pose::new(f64::NAN, 0.4, 0.0))
        };
        let r = c.step(&input(k as f64 * DT, Some(m), None, pose0()), &mut out);
        trips.extend(r.tripped.map(|t| (k, t)));
    }
    assert_eq!(trips, vec![(6, FaultReason::Watchdog)]);
    assert_eq!(c.state(), SupervisorState::Holding);
}

/// The robot's E-stop holds from Ready, Running and Degraded at once, and is recorded once
/// while it stays pressed.
#[test]
fn the_estop_holds_from_every_state() {
    let estop = |t: f64| PeriodInput {
        estop: true,
        ..input::<4>(t, Some(at(pose0())), None, pose0())
    };
    let mut c = control(CableRobot::paper(), ControllerConfig::paper());
    let mut out = PeriodOutput::default();
    let r = c.step(&estop(0.0), &mut out);
    assert_eq!(
        (r.tripped, r.state),
        (Some(FaultReason::Estop), SupervisorState::Holding)
    );
    let (mut c, mut out, t0) = running(CableRobot::paper(), 10);
    for k in 0..10 {
        let r = c.step(&estop(t0 + k as f64 * DT), &mut out);
        assert_eq!(r.tripped.is_some(), k == 0, "period {k}");
        assert!(!r.controlled);
    }
    let estops = c
        .supervisor()
        .unwrap()
        .transitions()
        .filter(|t| t.reason == FaultReason::Estop)
        .count();
    assert_eq!(estops, 1);
}

/// The start ramp: a loop that held the body in Ready passes from that hold to the law's
/// command linearly over `start_ramp_time`, so the first command of the law never drops
/// the body to the lowest tensions; a loop started at once (the simulator's) has no ramp.
#[test]
fn the_law_takes_over_from_ready_along_the_start_ramp() {
    let mut c = control(CableRobot::paper(), ControllerConfig::paper());
    let mut out = PeriodOutput::default();
    c.step(&input(0.0, Some(at(pose0())), None, pose0()), &mut out);
    let hold = out.tensions;
    c.start(DT);
    let ramp = SupervisorConfig::default().start_ramp_time;
    let mut first = None;
    for k in 1..=600 {
        let t = k as f64 * DT;
        let r = c.step(&input(t, Some(at(pose0())), None, pose0()), &mut out);
        assert!(r.controlled);
        first.get_or_insert(out.tensions);
        if k == 300 {
            // the law alone would command its lowest tensions here (no error, no weights)
            assert!(
                out.tensions.min() > 5.0 + 0.3 * (hold.min() - 5.0),
                "{out:?}"
            );
        }
    }
    let first = first.unwrap();
    assert!(
        (first - hold).amax() < 0.01 * hold.amax(),
        "{first} vs {hold}"
    );
    assert!(ramp > 0.0);
    // after the ramp, the law's own command
    let (_, plain, _) = running(CableRobot::paper(), 600);
    assert!(
        (out.tensions - plain.tensions).amax() < 1e-9,
        "{} vs {}",
        out.tensions,
        plain.tensions
    );
}

/// The transition log keeps the first 16 and counts the rest.
#[test]
fn the_transition_log_counts_what_it_drops() {
    let (mut c, mut out, t0) = running(CableRobot::paper(), 10);
    for k in 0..12 {
        let t = t0 + k as f64 * 0.01;
        c.request_hold(t);
        c.step(&input(t, Some(at(pose0())), None, pose0()), &mut out);
        c.resume(t + 0.005);
    }
    let s = c.supervisor().unwrap();
    assert_eq!(s.transitions().count(), 16);
    assert_eq!(s.transitions_dropped(), 1 + 2 * 12 - 16);
}

/// Before the first measured pose the hold needs a pose it does not have: with the
/// session's declared start pose (where the body rests when the session begins), Ready
/// carries the body's weight there, a fault in Ready (a pose estimate that fails) holds the
/// same weight from the first period of its ramp on, and a reset keeps the declared pose.
/// Without it every cable got `tau_min` (5 N), which on the paper's robot lifts 17 N of the
/// 58.86 N body: an emulated body fell from y = 0.37 m to -33.5 m in 3 s.
#[test]
fn before_any_pose_the_hold_carries_the_weight_at_the_declared_start_pose() {
    let robot = CableRobot::paper();
    let weight = robot.gravity_wrench();
    let kin = robot.kinematics(&pose0()).unwrap();
    let lifts = |t: &Tensions<4>| {
        let f = kin.cable_wrench(t);
        (f - weight).norm() < 1e-6
    };
    let mut c = control(robot.clone(), ControllerConfig::paper());
    c.set_start_pose(pose0());
    let mut out = PeriodOutput::default();
    for k in 0..5 {
        let r = c.step(&input(k as f64 * DT, None, None, pose0()), &mut out);
        assert_eq!(r.state, SupervisorState::Ready);
        assert!(
            r.hold_feasible,
            "period {k}: the declared pose justifies the hold"
        );
        assert!(lifts(&out.tensions), "period {k}: {}", out.tensions);
    }
    assert_eq!(
        c.supervisor().unwrap().hold_pose(),
        None,
        "declared, not measured"
    );
    assert!(c.external_fault(5.0 * DT, FaultReason::EstimationFailed));
    for k in 5..70 {
        let r = c.step(&input(k as f64 * DT, None, None, pose0()), &mut out);
        assert_eq!(r.state, SupervisorState::Holding);
        assert!(r.hold_feasible);
        assert!(
            lifts(&out.tensions),
            "period {k} of the hold: {}",
            out.tensions
        );
    }
    c.reset();
    let r = c.step(&input(0.0, None, None, pose0()), &mut out);
    assert!(r.hold_feasible && lifts(&out.tensions), "after a reset");
    // the first measured pose takes over from the declared one
    let measured = pose0() + Pose::new(0.01, -0.01, 0.0);
    c.step(&input(DT, Some(at(measured)), None, pose0()), &mut out);
    assert_eq!(c.supervisor().unwrap().hold_pose(), Some(measured));
    // a declared pose that is not finite is ignored
    let mut c = control(robot.clone(), ControllerConfig::paper());
    c.set_start_pose(Pose::new(f64::NAN, 0.4, 0.0));
    let r = c.step(&input(0.0, None, None, pose0()), &mut out);
    assert!(!r.hold_feasible);
    assert_eq!(out.tensions, Tensions::<4>::repeat(robot.tension_min));
}
