//! The per-period control loop of a real robot, as in the README: supervisor around
//! controller and tension distribution. Run with `cargo run -p cdpr-core --example control_loop`.

use cdpr_core::prelude::*;

fn main() {
    let robot = CableRobot::paper();
    let Ok(mut controller) = Controller::new(ControllerConfig::paper()) else {
        return;
    };
    let Ok(mut supervisor) = Supervisor::new(SupervisorConfig::default(), robot.clone()) else {
        return;
    };
    supervisor.start(0.0);
    let (mut out, mut tensions) = (ControlOutput::default(), Tensions::<4>::zeros());
    let dt = 1e-3;
    for k in 0..5 {
        let t = k as f64 * dt;
        // on a robot: read the camera here
        let m = Measurement {
            pose: Pose::new(0.23, 0.37, 0.31),
            velocity: Twist::zeros(),
        };
        let d = DesiredState {
            pose: m.pose,
            ..Default::default()
        };
        let input = SupervisorInput {
            time: t,
            dt,
            measurement: Some(&m),
            measured_tensions: None,
            desired_pose: &d.pose,
        };
        let report = supervisor.step(
            &input,
            |m: &Measurement, kin| {
                controller
                    .step(dt, m, &d, &mut out)
                    .map_err(|_| FaultReason::ControllerError)?;
                distribute(
                    kin,
                    &out.tau0,
                    robot.tension_min,
                    robot.tension_max,
                    TensionMethod::Paper,
                )
                .map(|s| s.tensions)
                .map_err(|_| FaultReason::TensionInfeasible)
            },
            &mut tensions,
        );
        // on a robot: send `tensions` (N) to the motors here
        println!(
            "t = {t:.3} s  {:?}  tensions {:?} N",
            report.state,
            tensions.as_slice()
        );
    }
    println!(
        "a priori command bound (Remark 5): {:?}",
        controller.command_bound()
    );
}
