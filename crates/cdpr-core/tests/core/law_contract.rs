//! The contract every registered law keeps (`ControlLaw::ALL`, one file each in
//! `controller/laws/`): its name, what it needs, a finite deterministic command within its
//! bound, no allocation per step, a refused input that changes nothing, save and restore
//! that continue bit for bit, and outputs that say what they are.

use cdpr_core::controller::{ControlError, PATH_SAMPLES};
use cdpr_core::prelude::*;
use std::f64::consts::PI;

const DT: f64 = 1e-3;

fn desired(t: f64) -> DesiredState {
    let w = 2.0 * PI;
    let (s, c) = (w * t).sin_cos();
    DesiredState {
        pose: Pose::new(0.1 * c, 0.4 + 0.1 * s, 0.2 * s),
        velocity: Twist::new(-0.1 * w * s, 0.1 * w * c, 0.2 * w * c),
        acceleration: Twist::new(-0.1 * w * w * c, -0.1 * w * w * s, -0.2 * w * w * s),
    }
}

/// A measurement off the path by a few cm, wandering, so every term of every law acts.
fn measured(t: f64) -> Measurement {
    let d = desired(t);
    Measurement {
        pose: d.pose + Pose::new(0.06 * (3.0 * t).sin(), -0.04 + 0.02 * (7.0 * t).cos(), 0.15),
        velocity: d.velocity + Twist::new(0.05 * (2.0 * t).cos(), 0.02, -0.1),
    }
}

fn controller(law: ControlLaw) -> Controller {
    let mut c = Controller::new(ControllerConfig {
        law,
        ..ControllerConfig::paper()
    })
    .unwrap();
    let path: Vec<Pose> = (0..PATH_SAMPLES)
        .map(|i| desired(i as f64 / PATH_SAMPLES as f64).pose)
        .collect();
    c.set_path(&path).unwrap();
    c.set_gravity_wrench(CableRobot::paper().gravity_wrench());
    c
}

fn run(c: &mut Controller, from: usize, to: usize) -> Vec<ControlOutput> {
    let mut out = ControlOutput::default();
    (from..to)
        .map(|k| {
            let t = k as f64 * DT;
            c.step(DT, &measured(t), &desired(t), &mut out).unwrap();
            out
        })
        .collect()
}

/// Eight laws, each named once, found by its name, and its file name the serde name.
#[test]
fn the_registry_has_eight_laws_each_found_by_its_name() {
    let names: Vec<&str> = ControlLaw::ALL.iter().map(|l| l.name()).collect();
    assert_eq!(
        names,
        [
            "aan",
            "pd",
            "adaptive",
            "error_learning",
            "path_tunnel",
            "weight_support",
            "force_field",
            "minimal_aan"
        ]
    );
    for law in ControlLaw::ALL {
        assert_eq!(ControlLaw::from_name(law.name()), Some(law));
        assert_eq!(law.to_string(), law.name());
        let o = law.outputs();
        assert!(!o.f_hat.is_empty() && !o.weight_norm.is_empty(), "{law}");
    }
    assert_eq!(ControlLaw::default(), ControlLaw::Aan);
}

/// Every law: a finite command, the same for the same inputs, within its a priori bound
/// when it has one; its `f_hat` is zero when its outputs say so.
#[test]
fn every_law_commands_finitely_deterministically_and_within_its_bound() {
    for law in ControlLaw::ALL {
        let (mut a, mut b) = (controller(law), controller(law));
        let (ra, rb) = (run(&mut a, 0, 3000), run(&mut b, 0, 3000));
        assert_eq!(ra, rb, "{law} is not deterministic");
        let bound = a.command_bound();
        for o in &ra {
            assert!(o.tau0.iter().all(|v| v.is_finite()), "{law}: {}", o.tau0);
            if let Some(bound) = bound {
                for i in 0..3 {
                    assert!(
                        o.tau0[i].abs() <= bound[i] + 1e-9,
                        "{law}: {} > {bound}",
                        o.tau0
                    );
                }
            }
            if law.outputs().f_hat.starts_with("zero") {
                assert_eq!(o.f_hat, Wrench::zeros(), "{law}");
            }
        }
        assert!(
            ra.iter().any(|o| o.tau0.norm() > 1e-6),
            "{law} never commanded anything"
        );
    }
}

/// Every law steps without touching the heap, saving its state each period.
#[test]
fn every_law_steps_and_saves_without_allocating() {
    for law in ControlLaw::ALL {
        let mut c = controller(law);
        let mut saved = c.state();
        let mut out = ControlOutput::default();
        let (n, _) = crate::alloc_counter::count(|| {
            for k in 0..2000 {
                let t = k as f64 * DT;
                c.step(DT, &measured(t), &desired(t), &mut out).unwrap();
                c.save_state(&mut saved);
            }
        });
        assert_eq!(n, 0, "{law} allocated {n} times");
    }
}

/// A refused input (NaN measurement, bad period) leaves every law's state as it was.
#[test]
fn a_refused_step_changes_no_law_state() {
    for law in ControlLaw::ALL {
        let mut c = controller(law);
        run(&mut c, 0, 1200);
        let before = c.state();
        let mut out = ControlOutput::default();
        let mut bad = measured(1.2);
        bad.pose.x = f64::NAN;
        assert!(c.step(DT, &bad, &desired(1.2), &mut out).is_err());
        assert!(
            c.step(0.0, &measured(1.2), &desired(1.2), &mut out)
                .is_err()
        );
        assert_eq!(c.state(), before, "{law}");
        assert_eq!(out, ControlOutput::default(), "{law} wrote a refused step");
    }
}

/// Save and restore carry all a law remembers: a restored controller continues bit for bit.
#[test]
fn every_law_continues_bit_for_bit_after_restore() {
    for law in ControlLaw::ALL {
        let mut a = controller(law);
        run(&mut a, 0, 1500);
        let saved = a.state();
        let mut b = controller(law);
        b.restore(&saved).unwrap();
        assert_eq!(b.state(), saved, "{law}");
        assert_eq!(run(&mut a, 1500, 2500), run(&mut b, 1500, 2500), "{law}");
    }
}

/// What a law needs is what it asks for: without a path, the path laws refuse with their
/// name and the others step.
#[test]
fn a_law_without_what_it_needs_says_so() {
    for law in ControlLaw::ALL {
        let mut c = Controller::new(ControllerConfig {
            law,
            ..ControllerConfig::paper()
        })
        .unwrap();
        let mut out = ControlOutput::default();
        let r = c.step(DT, &measured(0.0), &desired(0.0), &mut out);
        if law.needs().path {
            assert_eq!(r, Err(ControlError::NoPath(law.name())));
        } else {
            assert_eq!(r, Ok(()), "{law}");
        }
        assert_eq!(law.is_paper(), law.needs().network, "{law}");
    }
}
