//! Per-step costs of the real-time core: control step (AAN and PD), tension distribution
//! (both methods; N = 4 and 6), the tension factor, a whole control period, kinematics. Medians are reported in docs/performance.md.
#![allow(missing_docs, clippy::unwrap_used)]

use cdpr_core::prelude::*;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn control_step(c: &mut Criterion) {
    for law in [ControlLaw::Aan, ControlLaw::Pd] {
        let mut ctl = Controller::new(ControllerConfig {
            law,
            ..ControllerConfig::paper()
        })
        .unwrap();
        let mut out = ControlOutput::default();
        let d = DesiredState {
            pose: Pose::new(0.23, 0.37, 0.31),
            velocity: Twist::new(0.1, 0.0, 0.5),
            acceleration: Twist::new(0.0, 0.2, 1.0),
        };
        let mut k = 0u64;
        c.bench_function(&format!("control_step_{}", law.name()), |b| {
            b.iter(|| {
                k += 1;
                let wobble = (k % 100) as f64 * 1e-4;
                let m = Measurement {
                    pose: Pose::new(0.2 + wobble, 0.35, 0.3),
                    velocity: Twist::new(0.1, wobble, 0.4),
                };
                ctl.step(1e-3, black_box(&m), black_box(&d), &mut out)
                    .unwrap();
                black_box(out.tau0)
            })
        });
    }
}

fn tensions(c: &mut Criterion) {
    let robot = CableRobot::paper();
    let kin = robot
        .kinematics(&Pose::new(0.230969, 0.369652, 0.314404))
        .unwrap();
    let tau0 = Wrench::new(3.0, -60.0, 0.2);
    for method in [TensionMethod::Paper, TensionMethod::Bounded] {
        c.bench_function(&format!("tension_distribution_{}", method.name()), |b| {
            b.iter(|| {
                distribute(black_box(&kin), black_box(&tau0), 5.0, 400.0, method)
                    .unwrap()
                    .tensions
            })
        });
    }
}

/// The 6-cable robot of `examples/six-cable-robot.toml`.
fn six() -> CableRobot<6> {
    CableRobot::six_cable_example()
}

/// Redundant robots: the bounded programme and the tension factor for N = 6 beside N = 4,
/// both warm-started as in the control loop, on kinematics that change by 0.1 mm a period.
fn redundant(c: &mut Criterion) {
    let tau0 = Wrench::new(3.0, -60.0, 0.2);
    let poses: Vec<Pose> = (0..100)
        .map(|k| Pose::new(0.230969 + 1e-4 * k as f64, 0.369652, 0.314404))
        .collect();
    let kin4: Vec<Kinematics<4>> = poses
        .iter()
        .map(|q| CableRobot::paper().kinematics(q).unwrap())
        .collect();
    let kin6: Vec<Kinematics<6>> = poses.iter().map(|q| six().kinematics(q).unwrap()).collect();
    let mut k = 0usize;
    let mut warm = cdpr_core::tension::WarmStart::default();
    c.bench_function("tension_distribution_bounded_n6", |b| {
        b.iter(|| {
            k = (k + 1) % 100;
            distribute_excluding(
                black_box(&kin6[k]),
                black_box(&tau0),
                5.0,
                400.0,
                TensionMethod::Bounded,
                CableSet::EMPTY,
                Some(&mut warm),
            )
            .unwrap()
            .tensions
        })
    });
    // the worst case the control thread meets at a fault: a torque-only command no
    // admissible tensions realise, cold (every iteration and damping try spent)
    let torque = Wrench::new(0.0, 0.0, 500.0);
    c.bench_function("tension_distribution_bounded_n6_infeasible", |b| {
        b.iter(|| {
            k = (k + 1) % 100;
            distribute_excluding(
                black_box(&kin6[k]),
                black_box(&torque),
                5.0,
                400.0,
                TensionMethod::Bounded,
                CableSet::EMPTY,
                None,
            )
            .is_err()
        })
    });
    let mut factor = TensionFactor::new();
    c.bench_function("tension_factor_n4", |b| {
        b.iter(|| {
            k = (k + 1) % 100;
            factor
                .compute(black_box(&kin4[k]), CableSet::EMPTY)
                .unwrap()
        })
    });
    c.bench_function("tension_factor_n6", |b| {
        b.iter(|| {
            k = (k + 1) % 100;
            factor
                .compute(black_box(&kin6[k]), CableSet::EMPTY)
                .unwrap()
        })
    });
    c.bench_function("tension_factor_n6_cold", |b| {
        b.iter(|| tension_factor(black_box(&kin6[0]), CableSet::EMPTY).unwrap())
    });
}

/// One whole control period (supervisor checks, controller, distribution, rate limit).
fn control_period(c: &mut Criterion) {
    fn bench<const N: usize>(c: &mut Criterion, name: &str, robot: CableRobot<N>) {
        let config = LoopConfig::for_robot(&robot);
        let mut control = ControlLoop::new(
            robot,
            Controller::new(ControllerConfig::paper()).unwrap(),
            config,
        )
        .unwrap();
        control.start(0.0);
        let mut out = PeriodOutput::default();
        let mut k = 0u64;
        c.bench_function(name, |b| {
            b.iter(|| {
                k += 1;
                let t = k as f64 * 1e-3;
                let wobble = (k % 100) as f64 * 1e-5;
                let m = Measurement {
                    pose: Pose::new(0.2 + wobble, 0.35, 0.3),
                    velocity: Twist::new(0.01, 0.0, 0.0),
                };
                let input = PeriodInput {
                    time: t,
                    dt: 1e-3,
                    measurement: Some(TimedMeasurement::new(m, t)),
                    measured_tensions: None,
                    applied_tensions: None,
                    estop: false,
                    desired: DesiredState {
                        pose: Pose::new(0.2, 0.36, 0.3),
                        ..Default::default()
                    },
                };
                black_box(control.step(black_box(&input), &mut out).state)
            })
        });
    }
    bench(c, "control_period_n4", CableRobot::paper());
    bench(c, "control_period_n6", six());
}

/// Pose from cable lengths (winch encoders), warm-started from the previous period's pose
/// 1 mm away, and the twist from the length rates.
fn estimate(c: &mut Criterion) {
    let robot = CableRobot::paper();
    let poses: Vec<Pose> = (0..100)
        .map(|k| Pose::new(0.2 + 1e-3 * (k % 10) as f64, 0.37, 0.3))
        .collect();
    let samples: Vec<(Tensions<4>, Tensions<4>)> = poses
        .iter()
        .map(|q| {
            let kin = robot.kinematics(q).unwrap();
            (kin.lengths, kin.jacobian * Twist::new(0.1, 0.0, 0.2))
        })
        .collect();
    let mut estimator = LengthEstimator::new(robot, EstimatorConfig::default());
    let mut k = 0usize;
    c.bench_function("estimate_pose_from_lengths_n4", |b| {
        b.iter(|| {
            k = (k + 1) % 100;
            let (l, r) = &samples[k];
            estimator
                .estimate(black_box(l), black_box(r), 1e-3)
                .unwrap()
                .pose
        })
    });
}

fn kinematics(c: &mut Criterion) {
    let robot = CableRobot::paper();
    let q = Pose::new(0.230969, 0.369652, 0.314404);
    c.bench_function("kinematics", |b| {
        b.iter(|| robot.kinematics(black_box(&q)).unwrap().jacobian)
    });
}

/// The transcendental primitives the per-step lower bound in docs/performance.md is built from.
fn primitives(c: &mut Criterion) {
    let mut x = 0.123f64;
    c.bench_function("primitive_exp", |b| {
        b.iter(|| black_box(black_box(x).exp()))
    });
    c.bench_function("primitive_tanh", |b| {
        b.iter(|| black_box(black_box(x).tanh()))
    });
    c.bench_function("primitive_sin_cos", |b| {
        b.iter(|| black_box(black_box(x).sin_cos()))
    });
    c.bench_function("primitive_sqrt", |b| {
        b.iter(|| black_box(black_box(x).sqrt()))
    });
    x += 1.0;
    black_box(x);
}

criterion_group!(
    benches,
    control_step,
    tensions,
    redundant,
    control_period,
    estimate,
    kinematics,
    primitives
);
criterion_main!(benches);
