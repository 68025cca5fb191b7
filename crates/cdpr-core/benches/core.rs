//! Per-step costs of the real-time core: control step (AAN and PD), tension distribution
//! (both methods), kinematics. Medians are reported in docs/performance.md.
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

criterion_group!(benches, control_step, tensions, kinematics, primitives);
criterion_main!(benches);
