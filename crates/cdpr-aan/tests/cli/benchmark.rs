//! `benchmark` and `simulate --law`: the laws beside the paper's.

use super::{cdpr, scratch};

/// `benchmark` writes the leaderboard (a row a run, a summary row a law) and its figures;
/// a law it does not know is one clear error before any file is touched.
#[test]
fn benchmark_writes_the_leaderboard_and_refuses_unknown_laws() {
    let dir = scratch("benchmark");
    let out = dir.join("bench");
    let o = cdpr(&[
        "benchmark",
        "--laws",
        "aan,path_tunnel",
        "--abilities",
        "0.1:0.9:2",
        "--subjects",
        "able,resisting",
        "--cycles",
        "1",
        "--budget",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("leaderboard.csv")).unwrap();
    // two laws: the able subject at two abilities, the resisting one once (no ability)
    assert_eq!(csv.lines().filter(|l| l.starts_with("run,")).count(), 6);
    assert_eq!(
        csv.lines()
            .filter(|l| l.starts_with("run,aan,resisting,,"))
            .count(),
        1,
        "{csv}"
    );
    let md = std::fs::read_to_string(out.join("leaderboard.md")).unwrap();
    assert!(md.contains("| aan | resisting | 1 of 1 |"), "{md}");
    // the ideal reference per ability, need-matching 1 by construction
    let ideal: Vec<&str> = csv.lines().filter(|l| l.starts_with("ideal,")).collect();
    assert_eq!(ideal.len(), 2, "{csv}");
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    assert_eq!(ideal[0].split(',').nth(col("need_matching")), Some("1.0"));
    assert!(md.contains("| ideal | 1.000 |"), "{md}");
    assert!(
        md.contains("Tuning:") && md.contains("within 0.05 m"),
        "{md}"
    );
    let summary: Vec<&str> = csv.lines().filter(|l| l.starts_with("summary,")).collect();
    assert_eq!(summary.len(), 2);
    assert!(summary[0].starts_with("summary,aan,"), "{}", summary[0]);
    for f in [
        "leaderboard.md",
        "benchmark_assistance.png",
        "benchmark_effort.png",
        "benchmark_error_assistance.png",
        "benchmark_ranking.png",
        "benchmark_pareto.png",
        "manifest.json",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let bad = dir.join("bad");
    let o = cdpr(&[
        "benchmark",
        "--laws",
        "aan,nope",
        "--out",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("`nope` is not a control law"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(!bad.exists());
    // a recorded subject needs its recording, said in one sentence before any file
    let o = cdpr(&[
        "benchmark",
        "--subjects",
        "able,recorded",
        "--out",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--recording: the subject `recorded` needs one"),
        "{err}"
    );
    assert!(!bad.exists());
    // `simulate --law` names the law it does not know, too
    let o = cdpr(&["simulate", "sim1", "--law", "nope"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("`nope` is not a control law"));
}

/// `benchmark --scenario` runs on a lab's own robot (here a six-cable robot file of the
/// examples), its gait and supervisor, and says so; a scenario that does not exist is one
/// sentence naming it, before any file.
#[test]
fn benchmark_runs_on_a_scenario_with_a_robot_of_ones_own() {
    let dir = scratch("benchmark-scenario");
    let out = dir.join("bench");
    let six = super::example("sim1-six-cable.toml");
    let o = cdpr(&[
        "benchmark",
        "--scenario",
        &six,
        "--laws",
        "aan,minimal_aan",
        "--abilities",
        "0.5:0.9:2",
        "--cycles",
        "1",
        "--budget",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(out.join("leaderboard.md")).unwrap();
    assert!(md.contains("Every law on sim1-six-cable's robot"), "{md}");
    let csv = std::fs::read_to_string(out.join("leaderboard.csv")).unwrap();
    assert_eq!(
        csv.lines().filter(|l| l.starts_with("run,")).count(),
        4,
        "{csv}"
    );
    assert!(!csv.contains("failed"), "{csv}");
    // the tuned file names the lab's robot by an absolute path: it runs from anywhere
    let tuned = out.join("tuned/minimal_aan/able-0.90.toml");
    let text = std::fs::read_to_string(&tuned).unwrap();
    let robot = std::path::absolute(super::example("six-cable-robot.toml")).unwrap();
    assert!(
        text.contains(&format!("robot = \"{}\"", robot.display())),
        "{text}"
    );
    let o = cdpr(&[
        "simulate",
        tuned.to_str().unwrap(),
        "--cycles",
        "1",
        "--summary-only",
        "--out",
        dir.join("sim").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bad = dir.join("bad");
    let o = cdpr(&[
        "benchmark",
        "--scenario",
        "no-such.toml",
        "--out",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--scenario no-such.toml"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(!bad.exists());
}

/// A path_tunnel scenario: sim2 with the law's free settings at `width`, `support` and
/// `weight_support`.
fn tunnel_start(dir: &std::path::Path, name: &str, width: f64, support: f64, ws: f64) -> String {
    let sim2 = include_str!("../../../cdpr-sim/scenarios/sim2.toml").replace(
        "rho = 0.1\n",
        &format!("rho = 0.1\nweight_support = {ws:?}\n"),
    );
    let text =
        format!("{sim2}\n[controller.path_tunnel]\nwidth = {width:?}\nsupport = {support:?}\n");
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path.display().to_string()
}

/// The summary row's need-matching of `law` in a leaderboard.csv.
fn need_matching(csv: &str, law: &str) -> f64 {
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "need_matching").unwrap();
    let line = csv
        .lines()
        .find(|l| l.starts_with(&format!("summary,{law},")))
        .unwrap();
    line.split(',').nth(col).unwrap().parse().unwrap()
}

/// The benchmark tunes by default: two benchmarks whose scenarios start path_tunnel from
/// different settings give it the same tuned need-matching (within 5 %) and settings; the
/// tuned files are complete scenarios `simulate --law` accepts; the leaderboard says how it
/// was tuned.
#[test]
fn benchmark_tunes_whatever_the_starting_values_and_simulate_accepts_the_tuned_files() {
    let dir = scratch("benchmark-tuned");
    let run = |start: &str, out: &std::path::Path| {
        let o = cdpr(&[
            "benchmark",
            "--scenario",
            start,
            "--laws",
            "path_tunnel",
            "--abilities",
            "0.5:0.5:1",
            "--cycles",
            "1",
            "--budget",
            "5",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read_to_string(out.join("leaderboard.csv")).unwrap()
    };
    let (a, b) = (dir.join("a"), dir.join("b"));
    let csv_a = run(&tunnel_start(&dir, "source.toml", 0.05, 0.0, 0.0), &a);
    let csv_b = run(&tunnel_start(&dir, "far.toml", 0.007, 18.0, 0.9), &b);
    let (na, nb) = (
        need_matching(&csv_a, "path_tunnel"),
        need_matching(&csv_b, "path_tunnel"),
    );
    assert!((na - nb).abs() <= 0.05 * na.abs(), "{na} against {nb}");
    let tuned = |d: &std::path::Path| std::fs::read_to_string(d.join("tuned/tuned.csv")).unwrap();
    assert_eq!(tuned(&a), tuned(&b));
    let md = std::fs::read_to_string(a.join("leaderboard.md")).unwrap();
    assert!(
        md.contains("Tuning: every law tuned by the same")
            && md.contains("at most 5 noise-free runs")
            && md.contains("within 0.05 m")
            && md.contains("| path_tunnel | able | 0.5 |"),
        "{md}"
    );
    for file in ["tuned/path_tunnel.toml", "tuned/path_tunnel/able-0.50.toml"] {
        let text = std::fs::read_to_string(a.join(file)).unwrap();
        assert!(text.contains("[controller.path_tunnel]"), "{text}");
        let o = cdpr(&[
            "simulate",
            a.join(file).to_str().unwrap(),
            "--law",
            "path_tunnel",
            "--cycles",
            "1",
            "--summary-only",
            "--out",
            dir.join("sim")
                .join(file.replace('/', "-"))
                .to_str()
                .unwrap(),
        ]);
        assert!(
            o.status.success(),
            "{file}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
}

/// A bad error limit or budget is one sentence naming the option, before any file.
#[test]
fn benchmark_refuses_a_bad_error_limit_or_budget() {
    let dir = scratch("benchmark-bad-tuning");
    for (option, value) in [
        ("--error-limit", "0"),
        ("--budget", "0"),
        ("--error-limit", "nan"),
    ] {
        let out = dir.join("out");
        let o = cdpr(&["benchmark", option, value, "--out", out.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(1), "{option} {value}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(option), "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(!out.exists());
    }
}

/// `--no-tune` keeps the fast untuned table: no `tuned/` folder, and the leaderboard says
/// the laws ran untuned.
#[test]
fn benchmark_no_tune_runs_the_laws_as_set() {
    let dir = scratch("benchmark-no-tune");
    let out = dir.join("bench");
    let o = cdpr(&[
        "benchmark",
        "--no-tune",
        "--laws",
        "pd",
        "--abilities",
        "0.5:0.5:1",
        "--cycles",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(out.join("leaderboard.md")).unwrap();
    assert!(md.contains("Tuning: none (`--no-tune`)"), "{md}");
    assert!(md.contains("1 runs in"), "{md}");
    assert!(!out.join("tuned").exists());
}
