//! The supervisor in isolation: each check trips on its own fault, the hold ramps within
//! its time to in-limit tensions, transitions are recorded, and a period allocates nothing.

use cdpr_core::prelude::*;
use cdpr_core::supervisor::SupervisorReport;

const DT: f64 = 1e-3;

fn pose0() -> Pose {
    Pose::new(0.0, 0.4, 0.0)
}

fn hold_tensions(robot: &CableRobot<4>, q: &Pose) -> Tensions<4> {
    let kin = robot.kinematics(q).unwrap();
    distribute(
        &kin,
        &(-robot.gravity_wrench()),
        robot.tension_min,
        robot.tension_max,
        TensionMethod::Bounded,
    )
    .unwrap()
    .tensions
}

/// A supervisor that has run `k` nominal periods at rest.
fn running(k: usize) -> (Supervisor<4>, Tensions<4>) {
    let robot = CableRobot::paper();
    let nominal = hold_tensions(&robot, &pose0());
    let mut s = Supervisor::new(SupervisorConfig::default(), robot).unwrap();
    s.start(0.0);
    let m = Measurement {
        pose: pose0(),
        velocity: Twist::zeros(),
    };
    let mut out = Tensions::<4>::zeros();
    for i in 0..k {
        let input = SupervisorInput {
            time: i as f64 * DT,
            dt: DT,
            measurement: Some(&m),
            measured_tensions: Some(&nominal),
            desired_pose: &pose0(),
        };
        let r = s.step(&input, |_, _| Ok(nominal), &mut out);
        assert_eq!(r.state, SupervisorState::Running);
    }
    (s, nominal)
}

fn one(
    s: &mut Supervisor<4>,
    m: Option<&Measurement>,
    measured: Option<&Tensions<4>>,
    command: Result<Tensions<4>, FaultReason>,
    out: &mut Tensions<4>,
) -> SupervisorReport {
    let input = SupervisorInput {
        time: 0.1,
        dt: DT,
        measurement: m,
        measured_tensions: measured,
        desired_pose: &pose0(),
    };
    s.step(&input, |_, _| command, out)
}

#[test]
fn each_check_trips_on_its_fault() {
    let at_rest = Measurement {
        pose: pose0(),
        velocity: Twist::zeros(),
    };
    let jumped = Measurement {
        pose: pose0() + Pose::new(0.05, 0.0, 0.0),
        velocity: Twist::zeros(),
    };
    let nan = Measurement {
        pose: Pose::new(f64::NAN, 0.4, 0.0),
        velocity: Twist::zeros(),
    };
    let fast = Measurement {
        pose: pose0(),
        velocity: Twist::new(2.0, 0.0, 0.0),
    };
    let outside = Measurement {
        pose: Pose::new(0.0, 1.55, 0.0),
        velocity: Twist::zeros(),
    };
    let far = Measurement {
        pose: pose0() + Pose::new(0.0, -0.5, 0.0),
        velocity: Twist::zeros(),
    };
    let mut slack = hold_tensions(&CableRobot::paper(), &pose0());
    slack[1] = 0.0;
    let mut weak = hold_tensions(&CableRobot::paper(), &pose0());
    weak[0] -= 20.0;
    let over = Tensions::<4>::new(10.0, 10.0, 10.0, 500.0);
    type Case<'a> = (
        &'a str,
        Option<&'a Measurement>,
        Option<&'a Tensions<4>>,
        Result<Tensions<4>, FaultReason>,
        FaultReason,
        usize,
    );
    let cases: Vec<Case> = vec![
        (
            "nan",
            Some(&nan),
            None,
            Ok(slack),
            FaultReason::NonFiniteMeasurement,
            10,
        ),
        (
            "jump",
            Some(&jumped),
            None,
            Ok(slack),
            FaultReason::ImplausibleJump,
            10,
        ),
        (
            "speed",
            Some(&fast),
            None,
            Ok(slack),
            FaultReason::Overspeed,
            0,
        ),
        (
            "slack cable",
            Some(&at_rest),
            Some(&slack),
            Ok(slack),
            FaultReason::MeasuredTensionOutOfRange,
            10,
        ),
        (
            "weak motor",
            Some(&at_rest),
            Some(&weak),
            Ok(slack),
            FaultReason::TensionTracking,
            10,
        ),
        (
            "workspace",
            Some(&outside),
            None,
            Ok(slack),
            FaultReason::OutsideWorkspace,
            0,
        ),
        (
            "tracking",
            Some(&far),
            None,
            Ok(slack),
            FaultReason::TrackingError,
            0,
        ),
        (
            "controller",
            Some(&at_rest),
            None,
            Err(FaultReason::ControllerError),
            FaultReason::ControllerError,
            10,
        ),
        (
            "infeasible",
            Some(&at_rest),
            None,
            Err(FaultReason::TensionInfeasible),
            FaultReason::TensionInfeasible,
            10,
        ),
        (
            "command",
            Some(&at_rest),
            None,
            Ok(over),
            FaultReason::CommandOutOfRange,
            10,
        ),
    ];
    for (name, m, measured, command, reason, warm) in cases {
        let (mut s, _) = running(warm);
        let mut out = Tensions::<4>::zeros();
        let r = one(&mut s, m, measured, command, &mut out);
        assert_eq!(r.tripped, Some(reason), "{name}");
        assert_eq!(s.state(), SupervisorState::Holding, "{name}");
        assert_eq!(s.first_fault(), Some((0.1, reason)), "{name}");
        assert!(
            out.iter().all(|&t| (5.0..=400.0).contains(&t)),
            "{name}: {out}"
        );
    }
}

#[test]
fn watchdog_trips_after_the_allowed_missing_periods_and_holds_meanwhile() {
    let (mut s, nominal) = running(10);
    let mut out = Tensions::<4>::zeros();
    for i in 0..5 {
        let r = one(&mut s, None, None, Ok(nominal), &mut out);
        assert_eq!(r.state, SupervisorState::Running, "missing {i}");
        assert!(!r.controlled);
        assert_eq!(out, nominal, "the last command is held");
    }
    assert_eq!(
        one(&mut s, None, None, Ok(nominal), &mut out).tripped,
        Some(FaultReason::Watchdog)
    );
}

#[test]
fn nominal_operation_never_trips_and_rate_limit_reports() {
    let (mut s, nominal) = running(100);
    let at_rest = Measurement {
        pose: pose0(),
        velocity: Twist::zeros(),
    };
    let mut out = Tensions::<4>::zeros();
    let jump = nominal + Tensions::<4>::repeat(200.0);
    let r = one(&mut s, Some(&at_rest), None, Ok(jump), &mut out);
    assert!(r.rate_limited && r.tripped.is_none());
    assert!((out - nominal).amax() <= 50.0 + 1e-9, "at most 50 N per ms");
}

/// On a fault the tensions ramp from their value at the trip to the hold within
/// `hold_ramp_time`, and the hold balances gravity at the last valid pose.
#[test]
fn hold_ramps_within_its_time_to_gravity_balance() {
    let (mut s, nominal) = running(10);
    let robot = CableRobot::paper();
    let at_rest = Measurement {
        pose: pose0(),
        velocity: Twist::zeros(),
    };
    let mut out = Tensions::<4>::zeros();
    let origin = Pose::new(0.0, -0.2, 0.0);
    let input = |t: f64| SupervisorInput {
        time: t,
        dt: DT,
        measurement: Some(&at_rest),
        measured_tensions: None,
        desired_pose: &origin,
    };
    let r = s.step(&input(0.1), |_, _| Ok(nominal), &mut out);
    assert_eq!(r.tripped, Some(FaultReason::TrackingError));
    for k in 1..=60 {
        s.step(
            &input(0.1 + k as f64 * DT),
            |_, _| panic!("no control while holding"),
            &mut out,
        );
    }
    let kin = robot.kinematics(&pose0()).unwrap();
    assert!(
        (kin.cable_wrench(&out) - robot.gravity_wrench()).norm() < 1e-6,
        "hold balances gravity"
    );
    let transitions: Vec<_> = s.transitions().collect();
    assert_eq!(transitions.len(), 2);
    assert_eq!(transitions[0].to, SupervisorState::Running);
    assert_eq!(transitions[1].reason, FaultReason::TrackingError);
    s.reset();
    assert_eq!(s.state(), SupervisorState::Ready);
}

#[test]
fn supervised_period_allocates_nothing() {
    let (mut s, nominal) = running(10);
    let m = Measurement {
        pose: pose0(),
        velocity: Twist::zeros(),
    };
    let mut out = Tensions::<4>::zeros();
    let (n, _) = crate::alloc_counter::count(|| {
        for i in 0..1000 {
            let input = SupervisorInput {
                time: i as f64 * DT,
                dt: DT,
                measurement: Some(&m),
                measured_tensions: Some(&nominal),
                desired_pose: &pose0(),
            };
            s.step(&input, |_, _| Ok(nominal), &mut out);
        }
    });
    assert_eq!(n, 0);
}

#[test]
fn invalid_limits_are_refused() {
    let c = SupervisorConfig {
        max_speed: 0.0,
        ..SupervisorConfig::default()
    };
    let e = Supervisor::new(c, CableRobot::paper()).unwrap_err();
    assert_eq!(e.field, "max_speed");
}
