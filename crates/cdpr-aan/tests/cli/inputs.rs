//! Inputs refused before any work (issue 22): a robot file without `[[cables]]` (it used to
//! become the paper's robot), and sweep grid points that cannot run (they used to be
//! accepted, recorded as failed, and the sweep exited 0).

use super::{cdpr, scratch};

#[test]
fn a_robot_file_without_cables_is_refused_with_its_line() {
    let dir = scratch("no-cables");
    let robot = dir.join("robot.toml");
    std::fs::write(&robot, "name = \"mine\"\nmass = 7.0\n").unwrap();
    let o = cdpr(&[
        "kinematics",
        "--robot",
        robot.to_str().unwrap(),
        "--pose",
        "0.23,0.37,0.31",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("robot.toml: line 2") && err.contains("[[cables]]"),
        "{err}"
    );
    // what `cdpr-aan robot` prints still reads back
    let printed = cdpr(&["robot"]);
    std::fs::write(&robot, &printed.stdout).unwrap();
    let o = cdpr(&[
        "kinematics",
        "--robot",
        robot.to_str().unwrap(),
        "--pose",
        "0.23,0.37,0.31",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn sweep_points_that_cannot_run_are_refused_before_the_first_run() {
    let dir = scratch("sweep-grid");
    for (param, point, field) in [
        (
            "simulation.dt=1e-9:1e-3:2",
            "point 1 of 2 (simulation.dt=1e-9)",
            "simulation.dt",
        ),
        (
            "faults.cable_break=0:5:6",
            "point 6 of 6 (faults.cable_break=5)",
            "faults.cable_break",
        ),
    ] {
        let out = dir.join("sweep");
        let o = cdpr(&[
            "sweep",
            "sim1",
            "--param",
            param,
            "--cycles",
            "1",
            "--out",
            out.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains(point) && err.contains(field), "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(!out.exists(), "nothing was run");
    }
}
