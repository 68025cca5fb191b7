//! The per-period loop of a real robot, as in the README: one `ControlLoop::step` per period.
//! Run with `cargo run -p cdpr-core --example control_loop`.

use cdpr_core::prelude::*;

fn main() {
    let robot = CableRobot::paper();
    let Ok(controller) = Controller::new(ControllerConfig::paper()) else {
        return;
    };
    let bound = controller.command_bound();
    let config = LoopConfig::for_robot(&robot);
    let Ok(mut control) = ControlLoop::new(robot, controller, config) else {
        return;
    };
    let mut out = PeriodOutput::default();
    let dt = 1e-3;
    for k in 0..5 {
        let t = k as f64 * dt;
        if k == 2 {
            // the operator switches the controller on; before that, Ready holds the body
            control.start(t);
        }
        // on a robot: read the camera (or the winch encoders) here, with its time stamp
        let m = Measurement {
            pose: Pose::new(0.23, 0.37, 0.31),
            velocity: Twist::zeros(),
        };
        let input = PeriodInput {
            time: t,
            dt,
            measurement: Some(TimedMeasurement::new(m, t)),
            measured_tensions: None,
            applied_tensions: None,
            estop: false,
            desired: DesiredState {
                pose: m.pose,
                ..Default::default()
            },
        };
        let report = control.step(&input, &mut out);
        // on a robot: send `out.tensions` (N) to the motors here
        println!(
            "t = {t:.3} s  {:8}  tensions {:?} N",
            report.state.name(),
            out.tensions.as_slice()
        );
    }
    println!("a priori command bound (Remark 5): {bound:?}");
}
