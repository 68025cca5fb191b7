//! The benchmark's laws (docs/laws.md): each one's defining physical promise, no allocation
//! per step, state save/restore, and a clear error without the desired path.

use cdpr_core::controller::{ControlError, LawState, PATH_SAMPLES, StateError};
use cdpr_core::prelude::*;
use std::f64::consts::PI;

const DT: f64 = 1e-3;
/// A 1-second cycle on a circle of radius 0.1 m around (0, 0.4), phi following the angle.
const PERIOD: f64 = 1.0;

fn desired(t: f64) -> DesiredState {
    let w = 2.0 * PI / PERIOD;
    let (s, c) = (w * t).sin_cos();
    DesiredState {
        pose: Pose::new(0.1 * c, 0.4 + 0.1 * s, 0.2 * s),
        velocity: Twist::new(-0.1 * w * s, 0.1 * w * c, 0.2 * w * c),
        acceleration: Twist::new(-0.1 * w * w * c, -0.1 * w * w * s, -0.2 * w * w * s),
    }
}

fn path() -> Vec<Pose> {
    (0..PATH_SAMPLES)
        .map(|i| desired(PERIOD * i as f64 / PATH_SAMPLES as f64).pose)
        .collect()
}

fn controller(law: ControlLaw, edit: impl FnOnce(&mut ControllerConfig)) -> Controller {
    let mut config = ControllerConfig {
        law,
        ..ControllerConfig::paper()
    };
    edit(&mut config);
    let mut c = Controller::new(config).unwrap();
    c.set_path(&path()).unwrap();
    c.set_gravity_wrench(CableRobot::paper().gravity_wrench());
    c
}

fn on_path(t: f64) -> Measurement {
    let d = desired(t);
    Measurement {
        pose: d.pose,
        velocity: d.velocity,
    }
}

/// Weight support must hold the body still: at rest, the tensions the loop sends make the
/// cables' wrench equal the weight exactly, so eq. (1) gives zero acceleration.
#[test]
fn weight_support_cancels_gravity_at_rest() {
    let robot = CableRobot::paper();
    let c = Controller::new(ControllerConfig {
        law: ControlLaw::WeightSupport,
        ..ControllerConfig::paper()
    })
    .unwrap();
    let config = LoopConfig {
        supervisor: None,
        ..LoopConfig::for_robot(&robot)
    };
    let mut control = ControlLoop::new(robot.clone(), c, config).unwrap();
    let q = Pose::new(0.05, 0.4, 0.1);
    let m = Measurement {
        pose: q,
        velocity: Twist::zeros(),
    };
    let input = PeriodInput {
        time: 0.0,
        dt: DT,
        measurement: Some(TimedMeasurement::new(m, 0.0)),
        measured_tensions: None,
        applied_tensions: None,
        estop: false,
        // the desired motion does not matter to weight support
        desired: desired(0.3),
    };
    let mut out = PeriodOutput::default();
    let report = control.step(&input, &mut out);
    assert!(report.controlled, "{report:?}");
    assert_eq!(out.control.tau0, -robot.gravity_wrench());
    let kin = robot.kinematics(&q).unwrap();
    let net = kin.cable_wrench(&out.tensions) - robot.gravity_wrench();
    assert!(net.norm() < 1e-9, "net wrench {net}");
}

/// Error learning forgets at rate f: with zero error every bin's force is multiplied by
/// `f` once a cycle (and the feedback is zero), `F_{k+1} = f F_k`.
#[test]
fn error_learning_forgets_by_f_per_cycle_without_error() {
    let f: f64 = 0.8;
    let mut c = controller(ControlLaw::ErrorLearning, |c| {
        c.error_learning.forgetting = f;
        c.weight_support = Some(0.0);
    });
    let bins = c.config().error_learning.bins;
    let start = Wrench::new(1.0, -2.0, 0.5);
    c.restore(&ControllerState {
        weights: vec![Wrench::zeros(); c.config().neurons()],
        law: LawState {
            memory: vec![start; bins],
            ..LawState::default()
        },
        ..ControllerState::default()
    })
    .unwrap();
    let mut out = ControlOutput::default();
    let steps = (PERIOD / DT).round() as usize;
    for cycle in 1..=3 {
        for k in 0..steps {
            let t = ((cycle - 1) * steps + k) as f64 * DT;
            c.step(DT, &on_path(t), &desired(t), &mut out).unwrap();
        }
        // each bin was left once in this cycle (the first bin's visit is still open)
        let memory = &c.law_state().memory;
        for (b, w) in memory.iter().enumerate().skip(1).take(bins - 2) {
            let expected = start * f.powi(cycle as i32);
            assert!(
                (w - expected).norm() < 1e-12,
                "cycle {cycle}, bin {b}: {w} against {expected}"
            );
        }
    }
    // the command is the learned force alone (no weight support, no error)
    assert!((out.tau0 - out.f_hat).norm() < 1e-12);
}

/// The adaptive law's forgetting term removes assistance that is not needed: with zero
/// error every weight decays as `(1 - dt / tau_a)^n`.
#[test]
fn adaptive_estimate_decays_without_error() {
    let mut c = controller(ControlLaw::Adaptive, |c| c.adaptive.decay_time = 0.5);
    let rows = c.config().adaptive.cells.pow(2);
    let start = Wrench::new(3.0, 1.0, -0.2);
    c.restore(&ControllerState {
        weights: vec![Wrench::zeros(); c.config().neurons()],
        law: LawState {
            memory: vec![start; rows],
            ..LawState::default()
        },
        ..ControllerState::default()
    })
    .unwrap();
    let mut out = ControlOutput::default();
    let n = 700;
    for k in 0..n {
        let t = k as f64 * DT;
        c.step(DT, &on_path(t), &desired(t), &mut out).unwrap();
    }
    let expected = start * (1.0 - DT / 0.5f64).powi(n);
    for w in &c.law_state().memory {
        assert!((w - expected).norm() < 1e-12, "{w} against {expected}");
    }
    assert!(expected.norm() < 0.25 * start.norm());
}

/// The tunnel is force-free inside: within `w` of the path (anywhere along it, whatever
/// the timing) the command is the weight support alone; outside, the wall pushes back
/// along the normal by `k (d - w)` at rest; the supportive force is along the path.
#[test]
fn path_tunnel_is_force_free_inside() {
    let mut c = controller(ControlLaw::PathTunnel, |c| c.path_tunnel.support = 0.0);
    // the weight support the law holds (s G, s = 0 by default: the source's)
    let g = CableRobot::paper().gravity_wrench() * c.config().support_fraction();
    let mut out = ControlOutput::default();
    let (w, k) = (
        c.config().path_tunnel.width,
        c.config().path_tunnel.stiffness[0],
    );
    for (t_measured, t_desired) in [(0.1, 0.1), (0.12, 0.1), (0.3, 0.33)] {
        let d = desired(t_measured).pose;
        // 0.9 w radially out of the circle, phi on the path, at rest
        let radial = Vector2::new(d.x, d.y - 0.4).normalize();
        let inside = Measurement {
            pose: Pose::new(d.x + 0.9 * w * radial.x, d.y + 0.9 * w * radial.y, d.z),
            velocity: Twist::zeros(),
        };
        c.step(DT, &inside, &desired(t_desired), &mut out).unwrap();
        assert!((out.tau0 + g).norm() < 1e-12, "inside: {}", out.tau0 + g);
        let out_by = 0.01;
        let outside = Measurement {
            pose: Pose::new(
                d.x + (w + out_by) * radial.x,
                d.y + (w + out_by) * radial.y,
                d.z,
            ),
            velocity: Twist::zeros(),
        };
        c.step(DT, &outside, &desired(t_desired), &mut out).unwrap();
        let wall = out.tau0 + g;
        let expected = Wrench::new(radial.x, radial.y, 0.0) * (k * out_by);
        // the path is sampled: its chords lie inside the circle by under 2e-5 m
        assert!(
            (wall - expected).norm() < k * 2e-5,
            "wall {wall} against {expected}"
        );
    }
    // the supportive force: along the direction of travel, nothing across the path
    let mut c = controller(ControlLaw::PathTunnel, |c| {
        c.path_tunnel.support = 4.0;
        c.weight_support = Some(1.0);
    });
    let g = CableRobot::paper().gravity_wrench();
    c.step(DT, &on_path(0.0), &desired(0.0), &mut out).unwrap();
    let push = -(out.tau0 + g); // what the cables apply beyond the weight
    assert!(
        (push - Wrench::new(0.0, 4.0, 0.0)).norm() < 0.05,
        "push {push}"
    );
}

/// Every law's step runs inside the 1 kHz loop: none may touch the heap.
#[test]
fn every_law_steps_without_allocating() {
    for law in ControlLaw::ALL {
        let mut c = controller(law, |_| {});
        let mut out = ControlOutput::default();
        let mut saved = c.state();
        let (n, _) = crate::alloc_counter::count(|| {
            for k in 0..2500 {
                let t = k as f64 * DT;
                let m = Measurement {
                    pose: desired(t).pose + Pose::new(0.03 * (3.0 * t).sin(), -0.02, 0.05),
                    velocity: Twist::new(0.1, 0.0, 0.0),
                };
                c.step(DT, &m, &desired(t), &mut out).unwrap();
                c.save_state(&mut saved);
            }
        });
        assert_eq!(n, 0, "{law} step allocated {n} times");
    }
}

/// Save and restore carry what the laws learned: a restored controller continues bit for
/// bit as the original does.
#[test]
fn learned_state_saves_and_restores() {
    for law in [ControlLaw::Adaptive, ControlLaw::ErrorLearning] {
        let mut a = controller(law, |_| {});
        let mut out = ControlOutput::default();
        let offset = |t: f64| Pose::new(0.02 * (5.0 * t).sin(), -0.03, 0.0);
        let measured = |t: f64| Measurement {
            pose: desired(t).pose + offset(t),
            velocity: desired(t).velocity,
        };
        for k in 0..1500 {
            let t = k as f64 * DT;
            a.step(DT, &measured(t), &desired(t), &mut out).unwrap();
        }
        let saved = a.state();
        assert!(
            saved.law.memory.iter().any(|w| w.norm() > 1e-3),
            "{law} learned nothing"
        );
        let mut b = controller(law, |_| {});
        b.restore(&saved).unwrap();
        let mut out_b = ControlOutput::default();
        for k in 1500..2500 {
            let t = k as f64 * DT;
            a.step(DT, &measured(t), &desired(t), &mut out).unwrap();
            b.step(DT, &measured(t), &desired(t), &mut out_b).unwrap();
            assert_eq!(out, out_b, "{law} at step {k}");
        }
        // a state of another size is refused, and names it
        let mut other = controller(law, |c| {
            c.adaptive.cells = 3;
            c.error_learning.bins = 7;
        });
        assert!(matches!(
            other.restore(&saved),
            Err(StateError::LawShape { .. })
        ));
    }
}

/// A law that indexes the desired path says so when it has none, before any command.
#[test]
fn path_laws_without_a_path_refuse_to_step() {
    for law in ControlLaw::ALL.into_iter().filter(|l| l.needs_path()) {
        let mut c = Controller::new(ControllerConfig {
            law,
            ..ControllerConfig::paper()
        })
        .unwrap();
        let mut out = ControlOutput::default();
        let r = c.step(DT, &on_path(0.0), &desired(0.0), &mut out);
        assert_eq!(r, Err(ControlError::NoPath(law.name())));
        assert!(r.unwrap_err().to_string().contains(law.name()));
    }
}

/// The tunnel's defaults are its source's (Duschau-Wicke et al. 2010): a tunnel as wide as
/// the AAN's dead zone, no constant supportive force, and no support of the limb's weight
/// (the Lokomat compensates its own weight, not the patient's).
#[test]
fn path_tunnel_defaults_are_its_sources() {
    let c = ControllerConfig {
        law: ControlLaw::PathTunnel,
        ..ControllerConfig::paper()
    };
    assert_eq!(c.path_tunnel.width, 0.05);
    assert_eq!(c.path_tunnel.support, 0.0);
    assert_eq!(c.support_fraction(), 0.0);
    // weight support is a setting of the patient, any law's
    let c = ControllerConfig {
        weight_support: Some(0.4),
        ..c
    };
    assert_eq!(c.support_fraction(), 0.4);
}

/// Emken et al.'s error weighting: a bin learns `g w(e)`, so an error within the natural
/// variability `v` is (nearly) ignored and one well outside it is learned in full.
#[test]
fn error_learning_disregards_errors_within_natural_variability() {
    use cdpr_core::controller::laws::error_learning::weighted_error;
    let v = 0.005;
    for (offset, at_most, at_least) in [(0.002, 0.08, 0.07), (0.03, 1.0, 0.999)] {
        let mut c = controller(ControlLaw::ErrorLearning, |c| {
            c.error_learning.forgetting = 1.0;
            c.error_learning.variability = Vector3::new(v, v, 0.02);
        });
        let g = c.config().error_learning.gain;
        let mut out = ControlOutput::default();
        let steps = (PERIOD / DT).round() as usize;
        for k in 0..steps {
            let t = k as f64 * DT;
            let mut m = on_path(t);
            m.pose.x += offset;
            c.step(DT, &m, &desired(t), &mut out).unwrap();
        }
        let expected = g.x * weighted_error(&Vector3::new(offset, 0.0, 0.0), &Vector3::repeat(v)).x;
        let state = c.law_state();
        let bins = state.memory.len();
        for (b, w) in state.memory.iter().enumerate().skip(1).take(bins - 2) {
            assert!(
                (w.x - expected).abs() < 1e-9,
                "bin {b}: {} against {expected}",
                w.x
            );
            let share = w.x / (g.x * offset);
            assert!(
                share <= at_most && share >= at_least,
                "{offset}: share {share}"
            );
        }
    }
    // v = 0 learns every error as it is
    let e = Vector3::new(0.001, -0.2, 0.0);
    assert_eq!(weighted_error(&e, &Vector3::zeros()), e);
}

/// Banala et al.'s force field: a spring normal to the path wherever the body is (no free
/// tunnel), timing free, and a guiding force along the direction of travel.
#[test]
fn force_field_pulls_onto_the_path_and_guides_along_it() {
    let mut c = controller(ControlLaw::ForceField, |c| c.force_field.guidance = 0.0);
    let k = c.config().force_field.stiffness[0];
    let mut out = ControlOutput::default();
    for (t_measured, t_desired, off) in [(0.1, 0.1, 0.005), (0.12, 0.1, 0.02), (0.3, 0.33, 0.01)] {
        let d = desired(t_measured).pose;
        let radial = Vector2::new(d.x, d.y - 0.4).normalize();
        let m = Measurement {
            pose: Pose::new(d.x + off * radial.x, d.y + off * radial.y, d.z),
            // at rest in x and y; phi turning as desired (its damping is on e_phi_dot)
            velocity: Twist::new(0.0, 0.0, desired(t_desired).velocity.z),
        };
        c.step(DT, &m, &desired(t_desired), &mut out).unwrap();
        let expected = Wrench::new(radial.x, radial.y, 0.0) * (k * off);
        assert!(
            (out.tau0 - expected).norm() < k * 2e-5,
            "{} against {expected}",
            out.tau0
        );
    }
    let mut c = controller(ControlLaw::ForceField, |c| c.force_field.guidance = 3.0);
    c.step(DT, &on_path(0.0), &desired(0.0), &mut out).unwrap();
    assert!(
        (-out.tau0 - Wrench::new(0.0, 3.0, 0.0)).norm() < 0.05,
        "{}",
        out.tau0
    );
}

/// Pehlivan et al.'s minimal AAN: the feedback gain grows while the error is outside the
/// bound (by `exp(dt (|e| - b) / (b tau))` a period) and fades while it is inside.
#[test]
fn minimal_aan_gain_grows_outside_the_bound_and_fades_inside() {
    let mut c = controller(ControlLaw::MinimalAan, |_| {});
    let m = c.config().minimal_aan.clone();
    let mut out = ControlOutput::default();
    let n = 100;
    for k in 0..n {
        let t = k as f64 * DT;
        let mut q = on_path(t);
        q.pose.x += 2.0 * m.bound;
        c.step(DT, &q, &desired(t), &mut out).unwrap();
    }
    let grown = c.law_state().memory[0].x;
    let expected = m.initial_gain * (n as f64 * DT / m.adaptation_time).exp();
    assert!(
        (grown - expected).abs() < 1e-9 * expected,
        "{grown} against {expected}"
    );
    for k in n..2 * n {
        let t = k as f64 * DT;
        c.step(DT, &on_path(t), &desired(t), &mut out).unwrap();
    }
    let faded = c.law_state().memory[0].x;
    let expected = grown * (-(n as f64) * DT / m.adaptation_time).exp();
    assert!(
        (faded - expected).abs() < 1e-9 * expected,
        "{faded} against {expected}"
    );
    // the command is the gain times the paper's PD (no weight support by default)
    let (kp, e) = (c.config().kp, Pose::new(0.01, 0.0, 0.0));
    let mut q = on_path(0.2);
    q.pose += e;
    q.velocity = desired(0.2).velocity;
    let lambda = c.law_state().memory[0];
    c.step(DT, &q, &desired(0.2), &mut out).unwrap();
    let pd = kp.component_mul(&e) + c.config().kd.component_mul(&(e * c.config().eta));
    assert!((out.tau0 - pd.component_mul(&lambda)).norm() < 1e-12);
}
