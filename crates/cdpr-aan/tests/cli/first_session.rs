//! The first session on a robot a few millimetres off its drawings (issue 32): `serve` on
//! cable lengths that the drawn geometry cannot explain never drops the body, never leaves
//! Ready, ends `estimation_failed` (exit 7) with a sentence that names the residual, the
//! limit and the way on, and reports no cycle metrics.

use super::scratch;
use super::serve::Plant;

/// The paper's robot with its anchors 6 mm off in x, alternately one way and the other,
/// and 5 mm down: what a frame built from drawings looks like.
pub(crate) const OFF_DRAWINGS: &str = "name = \"off its drawings\"\n\
    [[cables]]\nanchor = [-0.894, 1.595]\nattachment = [0.12, 0.15]\n\
    [[cables]]\nanchor = [0.794, 1.595]\nattachment = [-0.12, 0.15]\n\
    [[cables]]\nanchor = [-0.894, -0.305]\nattachment = [0.12, -0.12]\n\
    [[cables]]\nanchor = [0.794, -0.305]\nattachment = [-0.12, -0.12]\n";

/// Before this change the failed first estimate tripped the hold with no pose, which sent
/// the 5 N floor to every cable: the body fell from y = 0.37 m to -33.5 m in 3 s while the
/// session ended "completed". Now Ready carries the weight at the declared start pose, the
/// session ends within the watchdog and the hold ramp, and the emulated body (the plant's
/// own record, its pose sensor) stays within 5 mm of where it began.
#[test]
fn serve_on_lengths_off_the_drawings_holds_the_body_and_ends_estimation_failed() {
    let dir = scratch("first-session");
    let built = dir.join("built.toml");
    std::fs::write(&built, OFF_DRAWINGS).unwrap();
    // sim1 as it is: the 5-period watchdog, the 1 mm residual limit
    let scenario = "sim1";
    let truth = dir.join("truth.csv");
    let plant = Plant::start(
        scenario,
        &[
            "--true-robot",
            built.to_str().unwrap(),
            "--sends",
            "lengths",
            "--record",
            truth.to_str().unwrap(),
        ],
    );
    let out = dir.join("s");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_cdpr-aan"))
        .args(["serve", scenario, "--robot", &plant.addr, "--cycles", "1"])
        .arg("--out")
        .arg(&out)
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    plant.finish();
    let stderr = String::from_utf8_lossy(&o.stderr);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(7), "{stdout}\n{stderr}");
    // the sentence: what failed, by how much, against which limit, and the way on
    assert!(stderr.contains("no pose explained") || stdout.contains("no pose explained"));
    assert!(stderr.contains("unestimated"), "{stderr}");
    assert!(stderr.contains("residual of"), "{stderr}");
    assert!(stderr.contains("limit of 1.00 mm"), "{stderr}");
    assert!(stderr.contains("--max-length-residual"), "{stderr}");
    assert!(stderr.contains("calibrat"), "{stderr}");
    // failed estimates are not silence
    assert!(
        !stderr.contains("silent") && !stdout.contains("silent"),
        "{stdout}\n{stderr}"
    );
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["ending"], "estimation_failed", "{s:#}");
    assert_eq!(s["ending_reason"], "estimation_failed");
    assert_eq!(s["complete"], false);
    assert_eq!(
        s["cycles"],
        serde_json::json!([]),
        "no pose, no metric: {s:#}"
    );
    assert_eq!(s["estimation"]["estimated"], 0);
    assert!(s["estimation"]["unestimated"].as_u64().unwrap() >= 1);
    assert_eq!(s["link"]["missing_periods"], 0, "{s:#}");
    assert_eq!(s["supervisor"]["hold_feasible"], true, "{s:#}");
    // never left Ready for the law
    assert!(
        s["supervisor"]["transitions"]
            .as_array()
            .unwrap()
            .iter()
            .all(|t| t["to"] != "running"),
        "{s:#}"
    );
    // the body, as the plant's pose sensor saw it, stayed where it began
    let text = std::fs::read_to_string(&truth).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').take(3).map(|c| c.parse().unwrap()).collect())
        .collect();
    assert!(rows.len() > 5, "{} rows", rows.len());
    let (x0, y0) = (rows[0][1], rows[0][2]);
    let moved = rows
        .iter()
        .map(|r| ((r[1] - x0).powi(2) + (r[2] - y0).powi(2)).sqrt())
        .fold(0.0, f64::max);
    assert!(moved < 5e-3, "the body moved {moved} m");
}

/// A declared start pose where no tensions hold the body (outside the frame: a typo) would
/// leave the hold before the first pose nothing to carry the weight with; it is refused
/// with one sentence before any folder is made or the robot is contacted (it was taken).
#[test]
fn a_start_pose_the_cables_cannot_hold_is_refused_before_the_robot() {
    let dir = scratch("first-session-start");
    let out = dir.join("s");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_cdpr-aan"))
        .args(["serve", "sim1", "--robot", "127.0.0.1:9", "--wait", "0.2"])
        .args(["--start-pose", "1e3,0,0", "--out"])
        .arg(&out)
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("the start pose (1000, 0, 0)"), "{stderr}");
    assert!(!stderr.contains("no robot answered"), "{stderr}");
    assert!(!out.exists());
}
