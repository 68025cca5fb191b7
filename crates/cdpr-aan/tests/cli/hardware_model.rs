//! Actuators and sensors as they are, the robot as built, and calibration through the
//! command line (issue 26): `simulate` and `serve` against `plant` with lagging drives,
//! and `calibrate` of a session of the robot as built.

use super::serve::Plant;
use super::{cdpr, scratch};
use std::path::{Path, PathBuf};

/// `serve SCENARIO --robot ADDR --out OUT EXTRA..`: its exit code and summary.
fn serve_scenario(
    scenario: &str,
    addr: &str,
    out: &Path,
    extra: &[&str],
) -> (Option<i32>, serde_json::Value) {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_cdpr-aan"))
        .args(["serve", scenario, "--robot", addr, "--out"])
        .arg(out)
        .args(extra)
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    let summary = std::fs::read(out.join("summary.json"))
        .unwrap_or_else(|_| panic!("no summary: {}", String::from_utf8_lossy(&o.stderr)));
    (o.status.code(), serde_json::from_slice(&summary).unwrap())
}

/// The robot as built: the paper's with every anchor 4 to 9 mm off and an 8 % heavier body.
const AS_BUILT: &str = "name = \"as built\"\nmass = 6.48\n\
    [[cables]]\nanchor = [-0.8963, 1.6012]\nattachment = [0.12, 0.15]\n\
    [[cables]]\nanchor = [0.7975, 1.6055]\nattachment = [-0.12, 0.15]\n\
    [[cables]]\nanchor = [-0.9084, -0.3032]\nattachment = [0.12, -0.12]\n\
    [[cables]]\nanchor = [0.8014, -0.3048]\nattachment = [-0.12, -0.12]\n";

/// The true anchors of [`AS_BUILT`] (m).
const TRUE_ANCHORS: [[f64; 2]; 4] = [
    [-0.8963, 1.6012],
    [0.7975, 1.6055],
    [-0.9084, -0.3032],
    [0.8014, -0.3048],
];

/// sim1 with drives of time constant `tc` and a 50-period watchdog for a busy machine.
fn lagging_sim1(dir: &Path, tc: f64, extra: &str) -> PathBuf {
    let o = cdpr(&["scenario", "show", "sim1"]);
    assert!(o.status.success());
    let mut text = String::from_utf8(o.stdout).unwrap();
    text.push_str(&format!(
        "\n[supervisor]\nwatchdog_periods = 50\n[actuators]\ntime_constant = {tc}\n{extra}"
    ));
    let path = dir.join(format!("sim1-lag-{tc}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// `simulate` and `serve` against `plant` run sim1 on 5 ms and 20 ms drives without a trip.
#[test]
fn lagging_drives_run_without_false_trips_in_simulate_and_serve() {
    let dir = scratch("lag");
    for tc in [0.005, 0.02] {
        let scenario = lagging_sim1(&dir, tc, "");
        let scenario = scenario.to_str().unwrap();
        let out = dir.join(format!("sim-{tc}"));
        let o = cdpr(&[
            "simulate",
            scenario,
            "--cycles",
            "1",
            "--summary-only",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let s: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
        assert_eq!(
            s["supervisor"]["tripped_at_s"],
            serde_json::Value::Null,
            "{s}"
        );
        let plant = Plant::start(scenario, &["--cycles", "1"]);
        let session = dir.join(format!("serve-{tc}"));
        let (code, s) = serve_scenario(scenario, &plant.addr, &session, &["--cycles", "1"]);
        plant.finish();
        assert_eq!(code, Some(0), "{tc}: {s}");
        assert_eq!(s["supervisor"]["final_state"], "running", "{tc}: {s}");
    }
}

/// A cable that snaps behind a 20 ms drive is still detected by serve as lost.
#[test]
fn a_cable_break_behind_a_lagging_drive_is_detected_by_serve() {
    let dir = scratch("lag-break");
    let scenario = lagging_sim1(
        &dir,
        0.02,
        "[faults]\ncable_break = 2\ncable_break_time = 1.5\n",
    );
    let scenario = scenario.to_str().unwrap();
    let plant = Plant::start(scenario, &["--cycles", "1"]);
    let (code, s) = serve_scenario(
        scenario,
        &plant.addr,
        &dir.join("session"),
        &["--cycles", "1"],
    );
    plant.finish();
    assert_eq!(code, Some(2), "{s}");
    assert_eq!(s["supervisor"]["reason"], "cable_lost");
    let t = s["supervisor"]["tripped_at_s"].as_f64().unwrap();
    assert!((1.5..=1.51).contains(&t), "tripped at {t}");
}

fn calibration_json(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("calibration.json")).unwrap()).unwrap()
}

fn estimate(report: &serde_json::Value, name: &str) -> f64 {
    report["estimates"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["name"] == name)
        .unwrap_or_else(|| panic!("no {name}"))["estimate"]
        .as_f64()
        .unwrap()
}

/// Every anchor within 1 mm, the 5 mm offset of cable 2 within 0.5 mm, the mass within 2 %.
fn assert_recovered(report: &serde_json::Value) {
    for (i, a) in TRUE_ANCHORS.iter().enumerate() {
        let x = estimate(report, &format!("cable {} anchor x", i + 1));
        let y = estimate(report, &format!("cable {} anchor y", i + 1));
        let err = ((x - a[0]).powi(2) + (y - a[1]).powi(2)).sqrt();
        assert!(err < 1e-3, "cable {}: {err} m off\n{report:#}", i + 1);
    }
    let o = estimate(report, "cable 2 length offset");
    assert!((o - 0.005).abs() < 5e-4, "offset {o}");
    let m = estimate(report, "mass");
    assert!((m / 6.48 - 1.0).abs() < 0.02, "mass {m}");
}

/// The built-in `calibration` with 10 um encoders and a 5 mm offset on cable 2, `extra`
/// appended (its `[faults]`, `[supervisor]`), written to `dir/cal.toml`.
fn calibration_scenario(dir: &Path, extra: &str) -> PathBuf {
    let o = cdpr(&["scenario", "show", "calibration"]);
    let mut text = String::from_utf8(o.stdout).unwrap();
    // the first [sensors] table is the file's own (the rest of the print is comments)
    text = text.replacen(
        "[sensors]\n",
        "[sensors]\nlength_offset = [0.0, 0.005, 0.0, 0.0]\nencoder_resolution = 1e-5\n",
        1,
    );
    text.push_str(extra);
    let scenario = dir.join("cal.toml");
    std::fs::write(&scenario, text).unwrap();
    scenario
}

/// `simulate SCENARIO --summary-only` into `dir/run`, which it returns.
fn simulate_calibration(dir: &Path, scenario: &Path) -> PathBuf {
    let run = dir.join("run");
    let o = cdpr(&[
        "simulate",
        scenario.to_str().unwrap(),
        "--summary-only",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    run
}

/// `simulate calibration` of the robot as built (`[faults] true_robot`, a 5 mm encoder
/// offset on cable 2) writes sensors.csv, and `calibrate` recovers the robot from it and
/// writes the calibrated robot file, which `simulate` reads back.
#[test]
fn simulate_then_calibrate_recovers_the_robot_as_built() {
    let dir = scratch("calibrate-sim");
    std::fs::write(dir.join("built.toml"), AS_BUILT).unwrap();
    let scenario = calibration_scenario(
        &dir,
        "\n[faults]\ntrue_robot = \"built.toml\"\nnoise_position = 2e-4\n",
    );
    let run = simulate_calibration(&dir, &scenario);
    assert!(run.join("sensors.csv").is_file());
    assert!(run.join("true_robot.toml").is_file());
    let out = dir.join("calibrated");
    let o = cdpr(&[
        "calibrate",
        run.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = calibration_json(&out);
    assert_recovered(&report);
    assert_eq!(report["warnings"], serde_json::json!([]));
    let o = cdpr(&[
        "kinematics",
        "--robot",
        out.join("robot.toml").to_str().unwrap(),
        "--pose",
        "0,0.5,0",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // no session, no file: one sentence and nothing written
    let empty = dir.join("empty");
    std::fs::create_dir(&empty).unwrap();
    let o = cdpr(&[
        "calibrate",
        empty.to_str().unwrap(),
        "--out",
        dir.join("x").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("sensors.csv") && stderr.contains("session.mcap"),
        "{stderr}"
    );
    assert!(!dir.join("x").exists());
}

/// One `serve calibration` session on cable lengths alone against `plant --true-robot`
/// (the robot 4-9 mm off its drawings, 8% heavier, a 5 mm encoder offset), the plant
/// recording its sensors (`--record`: pose sensor, encoders, load cells). `serve` runs it
/// with `--max-length-residual 0.01` (the drawn geometry explains these lengths only to
/// 4.5 mm RMS, so the default 1 mm refuses the session, `estimation_failed`). `calibrate`
/// recovers the robot as built from the lengths and poses, and from the lengths alone (the
/// pose columns emptied) with the start pose known; without it, it says what it needs.
#[test]
fn serve_calibration_against_a_true_robot_then_calibrate() {
    let dir = scratch("calibrate-serve");
    let built = dir.join("built.toml");
    std::fs::write(&built, AS_BUILT).unwrap();
    let scenario = calibration_scenario(&dir, "\n[supervisor]\nwatchdog_periods = 50\n");
    let scenario = scenario.to_str().unwrap();
    let record = dir.join("sensors.csv");
    let plant = Plant::start(
        scenario,
        &[
            "--true-robot",
            built.to_str().unwrap(),
            "--record",
            record.to_str().unwrap(),
            "--sends",
            "lengths",
        ],
    );
    let (code, s) = serve_scenario(
        scenario,
        &plant.addr,
        &dir.join("session"),
        &["--max-length-residual", "0.01"],
    );
    plant.finish();
    assert_eq!(code, Some(0), "{s}");
    assert_eq!(s["sends"], "lengths", "{s}");
    assert!(record.is_file());
    let out = dir.join("calibrated");
    let drawn = dir.join("drawn.toml");
    std::fs::write(&drawn, cdpr(&["robot"]).stdout).unwrap();
    let o = cdpr(&[
        "calibrate",
        record.to_str().unwrap(),
        "--robot",
        drawn.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_recovered(&calibration_json(&out));
    // the lengths alone: the pose sensor's columns emptied
    let text = std::fs::read_to_string(&record).unwrap();
    let mut lines = text.lines();
    let mut blind = format!("{}\n", lines.next().unwrap());
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        blind.push_str(&format!("{},,,,,,,{}\n", cells[0], cells[7..].join(",")));
    }
    let blind_csv = dir.join("lengths.csv");
    std::fs::write(&blind_csv, blind).unwrap();
    let calibrate = |extra: &[&str], out: &Path| {
        let mut args = vec![
            "calibrate",
            blind_csv.to_str().unwrap(),
            "--robot",
            drawn.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        cdpr(&args)
    };
    let refused = dir.join("refused");
    let o = calibrate(&[], &refused);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--start-pose"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(!refused.exists());
    // the calibration scenario starts at its excitation's centre, phi = 0
    let lengths_only = dir.join("from-lengths");
    let o = calibrate(&["--start-pose", "-0.05,0.55,0"], &lengths_only);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = calibration_json(&lengths_only);
    assert_recovered(&report);
    assert_only_attachments_held(&report);
    // serve's own session.mcap (its lengths and load cells; this robot sends no pose)
    // gives what the plant's recording of the same session gives (issue 32: calibrate
    // could read only sensors.csv, which a lab's own robot side never writes)
    let from_mcap = dir.join("from-session");
    let o = cdpr(&[
        "calibrate",
        dir.join("session").to_str().unwrap(),
        "--start-pose",
        "-0.05,0.55,0",
        "--out",
        from_mcap.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mcap_report = calibration_json(&from_mcap);
    assert_recovered(&mcap_report);
    for e in report["estimates"].as_array().unwrap() {
        let name = e["name"].as_str().unwrap();
        let (a, b) = (
            e["estimate"].as_f64().unwrap(),
            estimate(&mcap_report, name),
        );
        let tolerance = if name == "mass" { 1e-3 * a.abs() } else { 2e-5 };
        assert!(
            (a - b).abs() <= tolerance,
            "{name}: {a} from sensors.csv, {b} from session.mcap"
        );
    }
    // the held-out periods are reported, and the estimated poses were not taken for a
    // pose sensor's
    let v = &mcap_report["validation"];
    assert!(v["held_out_samples"].as_u64().unwrap() >= 3000, "{v}");
    assert!(
        v["held_out_length_rms_after_m"].as_f64().unwrap() < 1e-4,
        "{v}"
    );
    assert!(v["held_out_pose_rms_after_m"].is_null(), "{v}");
}

/// Lengths alone do not observe the attachment points on this excitation (the poses
/// absorb them): the only warning such a calibration may give of a correct model says so,
/// and every attachment is held as drawn.
fn assert_only_attachments_held(report: &serde_json::Value) {
    let warnings = report["warnings"].as_array().unwrap();
    assert_eq!(warnings.len(), 1, "{report:#}");
    assert!(
        warnings[0]
            .as_str()
            .unwrap()
            .starts_with("the attachment points are not observable from the lengths alone"),
        "{report:#}"
    );
    for e in report["estimates"].as_array().unwrap() {
        let attachment = e["name"].as_str().unwrap().contains("attachment");
        assert_eq!(e["held_as_drawn"], attachment, "{e}");
    }
}

/// The true attachments of [`attachments_off`] (m).
const TRUE_ATTACHMENTS: [[f64; 2]; 4] = [
    [0.123, 0.148],
    [-0.118, 0.153],
    [0.117, -0.122],
    [-0.122, -0.117],
];

/// [`AS_BUILT`] with every attachment point on the body 3 to 3.6 mm off its drawings.
fn attachments_off() -> String {
    AS_BUILT
        .replacen(
            "attachment = [0.12, 0.15]",
            "attachment = [0.123, 0.148]",
            1,
        )
        .replacen(
            "attachment = [-0.12, 0.15]",
            "attachment = [-0.118, 0.153]",
            1,
        )
        .replacen(
            "attachment = [0.12, -0.12]",
            "attachment = [0.117, -0.122]",
            1,
        )
        .replacen(
            "attachment = [-0.12, -0.12]",
            "attachment = [-0.122, -0.117]",
            1,
        )
}

/// Every attachment within `tolerance` (m) of the truth.
fn assert_attachments(report: &serde_json::Value, tolerance: f64) {
    for (i, b) in TRUE_ATTACHMENTS.iter().enumerate() {
        let x = estimate(report, &format!("cable {} attachment x", i + 1));
        let y = estimate(report, &format!("cable {} attachment y", i + 1));
        let err = ((x - b[0]).powi(2) + (y - b[1]).powi(2)).sqrt();
        assert!(
            err < tolerance,
            "cable {}: attachment {err} m off\n{report:#}",
            i + 1
        );
    }
}

/// The robot's attachment points on the body 3 to 3.6 mm off their drawings. The
/// calibrator took them as drawn: with a pose sensor it left anchors 1.6 to 4.8 mm off,
/// from the lengths alone far more with a length residual of 0.002 mm, and said "Every
/// parameter is observable" both times. Now the fit with a pose sensor estimates them
/// (every anchor and attachment within 1 mm, no warning); from the lengths alone, which
/// cannot observe them, it holds them as drawn, says so, and calls the result a
/// structural misfit (the held-out poses come out worse than the drawings put them).
#[test]
fn calibration_fits_the_attachments_with_a_pose_sensor_and_warns_without_one() {
    let dir = scratch("calibrate-misfit");
    std::fs::write(dir.join("built.toml"), attachments_off()).unwrap();
    let scenario = calibration_scenario(
        &dir,
        "\n[faults]\ntrue_robot = \"built.toml\"\nnoise_position = 2e-4\n",
    );
    let run = simulate_calibration(&dir, &scenario);
    let with_pose = dir.join("with-pose");
    let o = cdpr(&[
        "calibrate",
        run.to_str().unwrap(),
        "--out",
        with_pose.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = calibration_json(&with_pose);
    assert_recovered(&report);
    assert_attachments(&report, 1e-3);
    assert_eq!(report["warnings"], serde_json::json!([]), "{report:#}");
    let lengths = dir.join("lengths");
    let o = cdpr(&[
        "calibrate",
        run.to_str().unwrap(),
        "--start-pose",
        "-0.05,0.55,0",
        "--out",
        lengths.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("warning: structural misfit"), "{stdout}");
    assert!(stdout.contains("held out ("), "{stdout}");
    assert!(
        stdout.contains("not observable from the lengths alone"),
        "{stdout}"
    );
    let md = std::fs::read_to_string(lengths.join("report.md")).unwrap();
    assert!(md.contains("structural misfit") && !md.contains("Every parameter is observable"));
}

/// A recording with a length no robot has (1e300 m), a negative tension or a pose sensor
/// 1 km away is refused with the period and the column, before any file is written (a
/// length of 1e300 m gave infinite residuals).
#[test]
fn calibrate_refuses_values_outside_physical_bounds() {
    let dir = scratch("calibrate-bounds");
    let drawn = dir.join("drawn.toml");
    std::fs::write(&drawn, cdpr(&["robot"]).stdout).unwrap();
    let header = "t,x,y,phi,vx,vy,omega,l1,l2,l3,l4,tau1,tau2,tau3,tau4\n";
    let good = "0.23,0.37,0.31,0,0,0,1.5,1.3,1.4,0.8,20,20,20,20";
    for (row, culprit) in [
        (
            "0.23,0.37,0.31,0,0,0,1.5,1.3,1e300,0.8,20,20,20,20",
            "l3 = 1e300",
        ),
        (
            "0.23,0.37,0.31,0,0,0,1.5,1.3,1.4,0.8,20,-3,20,20",
            "tau2 = -3e0",
        ),
        (
            "1000,0.37,0.31,0,0,0,1.5,1.3,1.4,0.8,20,20,20,20",
            "x = 1e3",
        ),
    ] {
        let mut text = String::from(header);
        for k in 0..300 {
            let r = if k == 150 { row } else { good };
            text.push_str(&format!("{},{r}\n", k as f64 * 1e-3));
        }
        let csv = dir.join("sensors.csv");
        std::fs::write(&csv, text).unwrap();
        let out = dir.join("out");
        let o = cdpr(&[
            "calibrate",
            csv.to_str().unwrap(),
            "--robot",
            drawn.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{stderr}");
        assert!(stderr.contains("period 151"), "{stderr}");
        assert!(stderr.contains(culprit), "{culprit}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
        assert!(!out.exists());
    }
}

/// The robot as built with swivel pulleys of 2 cm radius at its anchors, beside anchors
/// 4 to 9 mm and attachments 3 to 3.6 mm off their drawings.
fn with_pulleys(robot: &str) -> String {
    let mut out = String::new();
    let radii = [0.02, -0.02, -0.02, 0.02];
    let mut cable = 0;
    for line in robot.lines() {
        out.push_str(line);
        out.push('\n');
        if line.starts_with("attachment") {
            out.push_str(&format!("pulley_radius = {}\n", radii[cable]));
            cable += 1;
        }
    }
    out
}

/// The first day on a robot as built (issue 32): `serve calibration` with
/// `--max-length-residual 0.01` against `plant --true-robot` of a robot whose anchors are
/// 4 to 9 mm off, attachments 3 to 3.6 mm off and cables leave over 2 cm pulleys, the robot
/// sending its pose sensor's pose beside the encoders (`--sends both`); then `calibrate` of
/// the session folder, session.mcap alone: with the pulleys drawn, every anchor and
/// attachment within 1 mm and the held-out residual reported; the point-anchor model on the
/// same data calls it a misfit; from the lengths alone it names what it cannot observe.
#[test]
fn serve_calibration_of_a_robot_with_pulleys_then_calibrate_from_session_mcap() {
    let dir = scratch("calibrate-pulleys");
    let built = dir.join("built.toml");
    std::fs::write(&built, with_pulleys(&attachments_off())).unwrap();
    let drawn = dir.join("drawn.toml");
    let paper = String::from_utf8(cdpr(&["robot"]).stdout).unwrap();
    std::fs::write(&drawn, with_pulleys(&paper)).unwrap();
    let scenario = calibration_scenario(
        &dir,
        "\n[supervisor]\nwatchdog_periods = 50\n[faults]\nnoise_position = 2e-4\nnoise_angle = 2e-4\n",
    );
    let scenario = scenario.to_str().unwrap();
    let plant = Plant::start(
        scenario,
        &["--true-robot", built.to_str().unwrap(), "--sends", "both"],
    );
    let session = dir.join("session");
    let (code, s) = serve_scenario(
        scenario,
        &plant.addr,
        &session,
        &["--max-length-residual", "0.01"],
    );
    plant.finish();
    assert_eq!(code, Some(0), "{s}");
    assert_eq!(s["sends"], "pose_and_lengths", "{s}");
    assert!(!session.join("sensors.csv").exists(), "session.mcap alone");
    let calibrate = |robot: Option<&Path>, extra: &[&str], out: &Path| {
        let mut args = vec![
            "calibrate".to_string(),
            session.display().to_string(),
            "--out".into(),
            out.display().to_string(),
        ];
        if let Some(r) = robot {
            args.extend(["--robot".into(), r.display().to_string()]);
        }
        args.extend(extra.iter().map(|a| a.to_string()));
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = cdpr(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout).unwrap()
    };
    let pulleys = dir.join("with-pulleys");
    let stdout = calibrate(Some(&drawn), &[], &pulleys);
    let report = calibration_json(&pulleys);
    assert_recovered(&report);
    assert_attachments(&report, 1e-3);
    assert_eq!(report["warnings"], serde_json::json!([]), "{report:#}");
    assert!(stdout.contains("held out ("), "{stdout}");
    let v = &report["validation"];
    assert!(v["held_out_samples"].as_u64().unwrap() >= 3000, "{v}");
    assert!(
        v["held_out_pose_rms_after_m"].as_f64().unwrap() < 1e-3,
        "{v}"
    );
    // the robot.toml of the session folder: the paper's point anchors
    let points = dir.join("point-anchors");
    let stdout = calibrate(None, &[], &points);
    assert!(stdout.contains("warning: structural misfit"), "{stdout}");
    // lengths alone: the attachments are named as not observable, and held as drawn
    let lengths = dir.join("lengths-only");
    let stdout = calibrate(Some(&drawn), &["--start-pose", "-0.05,0.55,0"], &lengths);
    assert!(
        stdout.contains("not observable from the lengths alone"),
        "{stdout}"
    );
}
