//! The command line as a user meets it: JSON keys, units in --help, and every bad input a
//! one-line error on stderr with a non-zero exit, never a panic.
#![allow(clippy::unwrap_used, missing_docs)]

use std::process::{Command, Output};

fn cdpr(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_cdpr-aan"))
        .args(args)
        .output()
        .unwrap()
}

fn json(args: &[&str]) -> serde_json::Value {
    let out = cdpr(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn kinematics_json_has_the_documented_keys_and_spec_values() {
    let v = json(&[
        "kinematics",
        "--pose",
        "0.230969,0.369652,0.314404",
        "--json",
    ]);
    for key in [
        "pose",
        "lengths",
        "jacobian",
        "null_vector",
        "wrench_closure",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["jacobian"].as_array().unwrap().len(), 4);
    assert!((v["lengths"][0].as_f64().unwrap() - 1.593933).abs() < 1e-6);
    assert_eq!(v["wrench_closure"], true);
}

#[test]
fn tensions_json_holds_the_body() {
    for method in ["paper", "bounded"] {
        let v = json(&[
            "tensions",
            "--pose",
            "0.23,0.37,0.31",
            "--wrench",
            "0,58.86,0",
            "--method",
            method,
            "--json",
        ]);
        for key in ["tensions", "method", "residual", "saturated"] {
            assert!(v.get(key).is_some(), "missing {key}");
        }
        assert!(v["residual"].as_f64().unwrap() < 1e-9);
        assert!(
            v["tensions"]
                .as_array()
                .unwrap()
                .iter()
                .all(|t| t.as_f64().unwrap() >= 5.0)
        );
    }
}

#[test]
fn bad_input_is_one_clear_error_and_a_non_zero_exit() {
    let cases: [(&[&str], &str); 8] = [
        (&["kinematics", "--pose", "0.1,abc,0"], "abc"),
        (&["kinematics", "--pose", "0.1,0.2"], "three"),
        (
            &["kinematics", "--pose", "0,3,0"],
            "outside the wrench-closure workspace",
        ),
        (
            &[
                "tensions",
                "--pose",
                "0.23,0.37,0.31",
                "--wrench",
                "0,-5000,0",
            ],
            "cannot both hold",
        ),
        (
            &[
                "tensions", "--pose", "0,3,0", "--wrench", "0,1,0", "--method", "paper",
            ],
            "outside the wrench-closure workspace",
        ),
        (&["simulate", "no-such-scenario"], "unknown scenario"),
        (
            &["simulate", "sim1", "--cycles", "0", "--summary-only"],
            "--cycles 0",
        ),
        (
            &[
                "kinematics",
                "--pose",
                "0,0.4,0",
                "--robot",
                "/no/such/robot.toml",
            ],
            "cannot read",
        ),
    ];
    for (args, expect) in cases {
        let out = cdpr(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.starts_with("error: ") && err.contains(expect),
            "{args:?}: {err}"
        );
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    }
}

#[test]
fn help_states_units() {
    let out = cdpr(&["tensions", "--help"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("(N, N, N m)") && text.contains("(m, m, rad)"),
        "{text}"
    );
}

#[test]
fn robot_prints_a_file_that_reads_back() {
    let out = cdpr(&["robot"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let file = cdpr_sim::robot_file::RobotFile::from_toml(&text, "printed").unwrap();
    assert_eq!(file.cables.len(), 4);
}
