//! The command line as a user meets it: JSON keys, units in --help, and every bad input a
//! one-line error on stderr with a non-zero exit, never a panic.
#![allow(clippy::unwrap_used, missing_docs)]

use std::process::{Command, Output};

#[path = "cli/benchmark.rs"]
mod benchmark;
#[path = "cli/clinic.rs"]
mod clinic;
#[path = "cli/first_hour.rs"]
mod first_hour;
#[path = "cli/first_session.rs"]
mod first_session;
#[path = "cli/hardware_model.rs"]
mod hardware_model;
#[path = "cli/inputs.rs"]
mod inputs;
#[path = "cli/newcomer.rs"]
mod newcomer;
#[path = "cli/out_folder.rs"]
mod out_folder;
#[path = "cli/paper_claims.rs"]
mod paper_claims;
#[path = "cli/records.rs"]
mod records;
#[path = "cli/results_folder.rs"]
mod results_folder;
#[path = "cli/robot_side.rs"]
mod robot_side;
#[path = "cli/serve.rs"]
mod serve;
#[path = "cli/sessions.rs"]
mod sessions;
#[path = "cli/six_cable.rs"]
mod six_cable;
#[path = "cli/view_server.rs"]
mod view_server;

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
    let cases: [(&[&str], &str); 10] = [
        (&["view", "/no/such/folder"], "is not a folder"),
        (&["view", "/"], "holds no time series"),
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
    let file = <cdpr_sim::robot_file::RobotFile as cdpr_sim::robot_file::RobotFileExt>::from_toml(
        &text, "printed",
    )
    .unwrap();
    assert_eq!(file.cables.len(), 4);
}

fn example(name: &str) -> String {
    format!("{}/../../examples/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("cdpr-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Inputs that used to abort on a multi-terabyte allocation, read a device forever, hang or
/// silently do nothing: each is one sentence with exit 1, and no output folder appears.
#[test]
fn resource_bounds_and_impossible_requests_are_refused_before_any_file() {
    let dir = scratch("bounds");
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let out = dir.join("out");
    let out = out.to_str().unwrap();
    let files = [
        (
            write("dt.toml", "[simulation]\ndt = 1e-9\n"),
            "control periods",
        ),
        (
            write("period.toml", "[trajectory]\nperiod = 1e7\n"),
            "control periods",
        ),
        (
            write("neurons.toml", "[controller]\nneurons = 4294967296\n"),
            "at most 1000 neurons",
        ),
        (
            write("zero.toml", "robot = \"/dev/zero\"\n"),
            "not a regular file",
        ),
        (
            write("break.toml", "[faults]\ncable_break = 5\n"),
            "the robot has 4 cables",
        ),
        // serde's [f64; 3] would keep the first three and drop the rest
        (
            write("kp.toml", "[controller]\nkp = [1, 2, 3, 4]\n"),
            "key `kp`: expected 3 numbers, found 4",
        ),
        (
            write(
                "hip.toml",
                "[trajectory]\nhip = [0, 0.94, 99, \"junk\", true]\n",
            ),
            "key `hip`",
        ),
        (
            write("eta.toml", "[controller]\neta = 1e308\n"),
            "`controller.eta` 1e308 is invalid: expected eta * dt <= 1",
        ),
        (
            write("rho.toml", "[controller]\nrho = 1000\n"),
            "rho * adaptation_gain * dt < 2",
        ),
        (write("dots.toml", "name = \"..\"\n"), "`name` \"..\""),
        (
            write("newline.toml", "name = \"a\\nb\"\n"),
            "control character",
        ),
        // 300 zeros would hide the point
        (
            write("huge.toml", "[trajectory]\nperiod = 1e300\n"),
            "in a 1e300 s cycle",
        ),
        (
            write("anchor.toml", "robot = \"far.toml\"\n"),
            "within 1000 m",
        ),
    ];
    std::fs::write(
        dir.join("far.toml"),
        cdpr(&["robot"])
            .stdout
            .iter()
            .map(|&b| b as char)
            .collect::<String>()
            .replacen("anchor = [", "anchor = [1e308, 0.0] # ", 1),
    )
    .unwrap();
    // a file that is not TOML is named, its contents never echoed
    let passwd = write("passwd.toml", "robot = \"secret.txt\"\n");
    std::fs::write(
        dir.join("secret.txt"),
        "root:x:0:0:hunter2:/root:/bin/bash\n",
    )
    .unwrap();
    let o = cdpr(&["simulate", &passwd, "--out", out]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("secret.txt: line 1") && !err.contains("hunter2"),
        "{err}"
    );
    for (file, expect) in &files {
        let o = cdpr(&["simulate", file, "--summary-only", "--out", out]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{file}: {err}");
        assert!(
            err.contains(expect) && err.lines().count() == 1,
            "{file}: {err}"
        );
    }
    let cases: [(&[&str], &str); 8] = [
        (&["workspace", "--phi-samples", "0"], "--phi-samples 0"),
        (
            &["simulate", "sim1", "--record-every", "0"],
            "--record-every 0",
        ),
        (
            &["robustness", "sim1", "--trials", "1000000000000"],
            "--trials",
        ),
        (
            &["robustness", "sim1", "--fault-time", "100", "--cycles", "1"],
            "never happen",
        ),
        (&["robustness", "sim1", "--cycles", "0"], "--cycles 0"),
        (
            &[
                "simulate",
                "sim1",
                "--seeds",
                "1:100000000",
                "--summary-only",
            ],
            "--seeds",
        ),
        (
            &["sweep", "sim2", "--param", "subject.ability=0:1:10000000"],
            "points",
        ),
        (
            &[
                "simulate",
                "sim1",
                "sim2",
                "--jobs",
                "100000",
                "--summary-only",
            ],
            "--jobs",
        ),
    ];
    for (args, expect) in cases {
        let mut args = args.to_vec();
        args.extend(["--out", out]);
        let o = cdpr(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(expect), "{args:?}: {err}");
    }
    assert!(!dir.join("out").exists(), "a refused command wrote files");
    // a CSV gait with a UTF-8 byte-order mark (a spreadsheet export) is accepted
    let mut csv = String::from("\u{feff}t,x,y,phi\n");
    for i in 0..=8 {
        let a = i as f64 / 8.0 * std::f64::consts::TAU;
        csv.push_str(&format!(
            "{},{},{},{}\n",
            i as f64 * 0.375,
            0.05 * a.sin(),
            0.37 + 0.02 * (1.0 - a.cos()),
            0.1 * a.sin()
        ));
    }
    write("walk.csv", &csv);
    let scenario = write(
        "csv.toml",
        "cycles = 1\n[trajectory]\nkind = \"csv\"\npath = \"walk.csv\"\n",
    );
    let o = cdpr(&["simulate", &scenario, "--summary-only", "--out", out]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// `--record-every K` keeps every K-th period; `--compress` writes the same text gzipped.
#[test]
fn record_every_and_compress_shape_the_time_series() {
    use std::io::Read;
    let dir = scratch("record");
    let (plain, gz) = (dir.join("plain"), dir.join("gz"));
    for (out, extra) in [(&plain, None), (&gz, Some("--compress"))] {
        let mut args = vec![
            "simulate",
            "sim1",
            "--cycles",
            "1",
            "--record-every",
            "10",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend(extra);
        let o = cdpr(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let text = std::fs::read_to_string(plain.join("timeseries.csv")).unwrap();
    // 3000 periods in a 3 s cycle at 1 kHz, every 10th written, plus the header
    assert_eq!(text.lines().count(), 301);
    let mut unzipped = String::new();
    flate2::read::GzDecoder::new(std::fs::File::open(gz.join("timeseries.csv.gz")).unwrap())
        .read_to_string(&mut unzipped)
        .unwrap();
    assert_eq!(unzipped, text);
    assert!(!gz.join("timeseries.csv").exists());
}

/// A 4 x 4 sweep of a factor on the vector Kp and log-spaced gamma, with an optimum under a
/// constraint: heat maps, the best point named (and in best.json), and a constraint no point
/// meets said so.
#[test]
fn a_two_parameter_sweep_draws_heat_maps_and_names_the_best_point() {
    let dir = scratch("sweep2");
    let out = dir.join("grid");
    let args = |constraint: &str| {
        vec![
            "sweep".to_string(),
            "sim1".into(),
            "--cycles".into(),
            "2".into(),
            "--scale".into(),
            "controller.kp=0.5:2:4".into(),
            "--param".into(),
            "controller.gamma=log:60:480:4".into(),
            "--minimize".into(),
            "effort_integral".into(),
            "--subject-to".into(),
            constraint.into(),
            "--out".into(),
            out.to_str().unwrap().into(),
        ]
    };
    let run = |a: Vec<String>| {
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        cdpr(&a)
    };
    let o = run(args("rms_position_error_m<=0.3"));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(text.contains("best point: controller.gamma = "), "{text}");
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 17, "a 4 x 4 grid");
    assert!(csv.starts_with("controller.gamma,controller.kp*,"));
    for f in ["effort_integral.png", "rms_position_error_m.svg"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let best: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("best.json")).unwrap()).unwrap();
    let chosen = best["best"]["metrics"]["effort_integral"].as_f64().unwrap();
    // it is the smallest effort among the rows that meet the constraint
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let (e, r) = (
        header.iter().position(|h| *h == "effort_integral").unwrap(),
        header
            .iter()
            .position(|h| *h == "rms_position_error_m")
            .unwrap(),
    );
    let smallest = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|f| f[r].parse::<f64>().unwrap() <= 0.3)
        .map(|f| f[e].parse::<f64>().unwrap())
        .fold(f64::INFINITY, f64::min);
    assert_eq!(chosen, smallest);
    let o = run(args("rms_position_error_m<=0.0001"));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("no point meets rms_position_error_m <= 0.0001"),
        "{text}"
    );
    let o = run(args("no_such_metric<=1"));
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("is not a metric of a cycle"));
}

/// A chattering run (the paper's gait at T = 1.5 s, hip at 0.90 m, raw e_ddot) prints one
/// warning line naming accel_filter_time, and its summary.json flags the cycles; the
/// per-axis, effort-split and rate metrics and the convergence are in it.
#[test]
fn simulate_warns_of_chatter_and_summary_has_the_new_metrics() {
    let dir = scratch("chatter");
    let file = dir.join("fast.toml");
    std::fs::write(
        &file,
        "name = \"fast\"\ncycles = 2\n[trajectory]\nkind = \"gait\"\nperiod = 1.5\nhip = [0.0, 0.90]\n\
         [controller]\naccel_filter_time = 0.0\n[subject]\nkind = \"resisting\"\n",
    )
    .unwrap();
    let out = dir.join("run");
    let o = cdpr(&[
        "simulate",
        file.to_str().unwrap(),
        "--summary-only",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stderr = String::from_utf8_lossy(&o.stderr);
    let warnings: Vec<&str> = stderr
        .lines()
        .filter(|l| l.starts_with("warning:"))
        .collect();
    assert_eq!(warnings.len(), 1, "{stderr}");
    assert!(
        warnings[0].contains("controller.accel_filter_time = 0.005"),
        "{stderr}"
    );
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert!(!s["chatter"]["cycles"].as_array().unwrap().is_empty());
    assert!(s["chatter"]["warning"].is_string());
    let c = &s["cycles"][1];
    for key in [
        "rms_e_x_m",
        "rms_e_y_m",
        "rms_e_phi_rad",
        "max_e_x_m",
        "max_e_y_m",
        "weight_support_integral",
        "assistance_integral",
        "nn_share",
        "max_tension_rate_n_per_ms",
        "p99_tension_rate_n_per_ms",
        "f_hat_flip_fraction",
    ] {
        assert!(c[key].is_f64(), "{key}: {c}");
    }
    assert_eq!(c["chatter"], true);
    assert!(s["convergence"]["asymptotic_rms_position_error_m"].is_f64());
}

/// `reproduce` labels who makes each claim, says what each verdict compared, and writes the
/// ability sweep as a CSV beside its figures.
#[test]
fn reproduce_report_says_what_each_verdict_compared() {
    let dir = scratch("reproduce");
    let out = dir.join("paper");
    let o = cdpr(&["reproduce", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        report.contains("| verdict: what was compared |"),
        "{report}"
    );
    assert!(report.contains("direction holds (ratio 9.4"), "{report}");
    assert!(report.contains("size 9.4"), "{report}");
    assert!(report.contains("scenario specification (docs/scenarios.md section 7), not the paper"));
    // the claims of the paper's text, each with a measured number or "unchecked"
    for row in [
        "Table 1's gamma = 120 is 59.5 times it",
        "crossed 86.0% against uncrossed 74.0% at phi = 0; 51.9% against 0.0%",
        "AAN spends more than PD at ability 0.1 (125.8 vs 106.5 N s)",
        "holds above ability 0.3 only",
        "falls from 43.32 at 1.162 1/s over its first 1 cycle(s)",
        "against rho Gamma = 0.1 x 12 = 1.200 1/s | holds",
        "K_p: 0.2350 / 0.2084 / 0.1713 m; K_d: 0.2327 / 0.2084 / 0.1820 m; eta: 0.2522 / 0.2084 / 0.1519 m | holds for each gain",
        "| Remark 2: an estimated Jacobian J_hat can replace the exact one | paper, Remark 2 | sim2 (3 cycles)",
        "sim2's first periods step the tensions by up to 30.9 N/ms",
        "the first cycle's largest rate is 3.11 N/ms",
    ] {
        assert!(report.contains(row), "{row}");
    }
    // Figs. 6 and 11 say what |e_p| is beside them
    assert_eq!(
        report
            .matches("|e_p| is the position error in x and y only")
            .count(),
        2
    );
    let csv = std::fs::read_to_string(out.join("ability_sweep.csv")).unwrap();
    // a header and 11 abilities for each law
    assert_eq!(csv.lines().count(), 23, "{csv}");
    assert!(csv.lines().any(|l| l.starts_with("0,pd,failed,")), "{csv}");
    for f in [
        "ability_effort.png",
        "ability_error.svg",
        "sim1/errors.png",
        "fig16_paths.png",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    // its page is under 5 MB (decimated for the screen, compressed) and holds every run
    let html = dir.join("paper.html");
    let o = cdpr(&[
        "view",
        out.to_str().unwrap(),
        "--html",
        html.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let size = std::fs::metadata(&html).unwrap().len();
    eprintln!("view --html of a reproduce folder: {size} bytes");
    assert!(size < 5_000_000, "{size} bytes");
    let data = view_server::embedded(&html);
    for sim in ["sim1", "sim2", "sim3"] {
        assert!(
            data["runs"][sim]["series"]["columns"]["t"]
                .as_array()
                .unwrap()
                .len()
                > 1000
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
