//! A patient's record a clinic can trust (issue 33): recorded sessions never replaced or
//! written into, unique default session folders, limits set one at a time and the stricter
//! of scenario and therapist, dates checked, resumes from the right session, per-patient
//! numbers, the patient's dead zone in convergence and progress, and the store's file
//! checks and privacy through the command line.

use super::sessions::{ok, refused, run, scenario, simulate};
use super::{cdpr, scratch};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Every file under `dir` with its bytes, sorted by path.
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((p.clone(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

/// A folder as `serve` leaves it: our manifest, a recorded `session.mcap`, a summary.
fn recorded_folder(dir: &Path, name: &str, mark: &str) -> PathBuf {
    let d = dir.join(name);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(
        d.join("manifest.json"),
        r#"{"tool": "cdpr-aan", "command": "serve"}"#,
    )
    .unwrap();
    std::fs::write(d.join("summary.json"), "{}").unwrap();
    std::fs::write(
        d.join(mark),
        b"recorded bytes of a patient's session\n".repeat(40),
    )
    .unwrap();
    d
}

/// `--out` onto a recorded session (a serve folder's session.mcap, a sensors.csv, a store's
/// session) is refused by every command with one sentence before any work, and the folder
/// keeps every byte; `calibrate` never writes into its input.
#[test]
fn recorded_sessions_survive_every_command_writing_onto_them() {
    let dir = scratch("records-kept");
    for mark in ["session.mcap", "sensors.csv", "session-record.json"] {
        let d = recorded_folder(&dir, &format!("rec-{mark}"), mark);
        let before = snapshot(&d);
        let mut writers = super::out_folder::writers("127.0.0.1:9");
        writers.push(vec![
            "calibrate".into(),
            d.display().to_string(),
            "--out".into(),
        ]);
        for mut args in writers {
            args.push(d.display().to_string());
            let args: Vec<&str> = args.iter().map(String::as_str).collect();
            let o = cdpr(&args);
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
            assert!(
                err.contains("holds a recorded session") && err.contains(mark),
                "{args:?}: {err}"
            );
            assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
            assert_eq!(
                snapshot(&d),
                before,
                "{args:?} touched the recorded session"
            );
        }
    }
    // calibrate into a folder inside its input
    let d = recorded_folder(&dir, "cal", "sensors.csv");
    let inside = d.join("calibrated");
    let o = cdpr(&[
        "calibrate",
        d.to_str().unwrap(),
        "--out",
        inside.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("never writes into its input"), "{err}");
    assert!(!inside.exists());
}

/// A session recorded with `simulate --patient` is marked as a store's session: a plain
/// `simulate --out` onto it is refused and the folder stays as it was.
#[test]
fn a_stored_session_folder_is_not_replaced() {
    let dir = scratch("records-stored");
    let db = dir.join("s.sqlite");
    ok(&db, &["patients", "add", "P11"]);
    let sc = scenario(&dir, "short", 0.5, "aan", "");
    let folder = dir.join("visit");
    simulate(&db, &sc, "P11", "2026-03-02", &folder, false);
    let mark: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(folder.join("session-record.json")).unwrap())
            .unwrap();
    assert_eq!(mark["patient"], "P11");
    let before = snapshot(&folder);
    let o = cdpr(&[
        "simulate",
        "sim1",
        "--summary-only",
        "--cycles",
        "1",
        "--out",
        folder.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("holds a recorded session"));
    assert_eq!(snapshot(&folder), before);
}

/// Two sessions of one patient on one date get two default folders
/// (`results/sessions/ID/DATE-k`), and the first keeps its files.
#[test]
fn default_session_folders_are_unique_per_patient_and_session() {
    let dir = scratch("records-default");
    let db = dir.join("s.sqlite");
    ok(&db, &["patients", "add", "P12"]);
    let sc = scenario(&dir, "short", 0.5, "aan", "");
    for _ in 0..2 {
        let o = Command::new(env!("CARGO_BIN_EXE_cdpr-aan"))
            .args([
                "simulate",
                sc.to_str().unwrap(),
                "--summary-only",
                "--patient",
                "P12",
                "--date",
                "2026-03-02",
                "--db",
                db.to_str().unwrap(),
            ])
            .current_dir(&dir)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let base = dir.join("results/sessions/P12");
    for k in ["2026-03-02-1", "2026-03-02-2"] {
        assert!(base.join(k).join("summary.json").is_file(), "{k}");
    }
    let show = ok(&db, &["patients", "show", "P12"]);
    assert!(
        show.contains("2026-03-02-1") && show.contains("2026-03-02-2"),
        "{show}"
    );
}

/// Limits set one at a time are all in force; `--unset` removes one; the stricter of the
/// scenario's and the therapist's cap applies, and the printed line, the folder and the
/// export say which came from where.
#[test]
fn limits_only_tighten_and_say_where_they_came_from() {
    let dir = scratch("records-limits");
    let db = dir.join("s.sqlite");
    ok(&db, &["patients", "add", "P13"]);
    let set = |flag: &str, v: &str| ok(&db, &["patients", "limits", "P13", flag, v, "--by", "PT"]);
    set("--assistance-cap", "0.5");
    let now = set("--dead-zone-width", "0.08");
    assert!(
        now.contains("dead-zone width 0.08 m") && now.contains("assistance cap 0.5 N"),
        "{now}"
    );
    let now = ok(
        &db,
        &[
            "patients",
            "limits",
            "P13",
            "--unset",
            "assistance-cap",
            "--by",
            "PT",
        ],
    );
    assert!(
        now.contains("dead-zone width 0.08 m") && !now.contains("assistance cap"),
        "{now}"
    );
    refused(
        &db,
        &[
            "patients", "limits", "P13", "--unset", "speed", "--by", "PT",
        ],
        "is not a limit",
    );
    // a scenario capped at 5 N, a therapist at 200 N: 5 N applies
    set("--assistance-cap", "200");
    let weak = scenario(
        &dir,
        "capped",
        0.3,
        "aan",
        "[limits]\nassistance_cap = 5.0\n",
    );
    let folder = dir.join("capped-run");
    let out = ok(
        &db,
        &[
            "simulate",
            weak.to_str().unwrap(),
            "--summary-only",
            "--patient",
            "P13",
            "--date",
            "2026-03-02",
            "--out",
            folder.to_str().unwrap(),
        ],
    );
    assert!(
        out.contains("assistance cap 5 N (scenario's; the therapist's 200 N is looser)")
            && out.contains("dead-zone width 0.08 m (therapist's)"),
        "{out}"
    );
    let scenario_run = std::fs::read_to_string(folder.join("scenario.toml")).unwrap();
    assert!(
        scenario_run.contains("assistance_cap = 5"),
        "{scenario_run}"
    );
    let mark: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(folder.join("session-record.json")).unwrap())
            .unwrap();
    let cap = &mark["limits_in_force"]["assistance_cap_n"];
    assert_eq!(
        (cap["value"].as_f64(), cap["from"].as_str()),
        (Some(5.0), Some("scenario"))
    );
    assert_eq!(cap["therapist_looser"].as_f64(), Some(200.0));
    // every cycle within the 5 N cap
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(folder.join("summary.json")).unwrap())
            .unwrap();
    for c in summary["cycles"].as_array().unwrap() {
        let a = c["assistance_integral"].as_f64().unwrap();
        let t = c["samples"].as_f64().unwrap() * 0.001;
        assert!(a <= 5.0 * t * (1.0 + 1e-9), "{a} N s over {t} s");
    }
    let export = dir.join("export");
    ok(
        &db,
        &[
            "patients",
            "export",
            "P13",
            "--out",
            export.to_str().unwrap(),
        ],
    );
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(export.join("sessions.json")).unwrap())
            .unwrap();
    assert_eq!(
        doc["sessions"][0]["limits"]["in_force"]["assistance_cap_n"]["from"],
        "scenario"
    );
}

/// Dates more than a day ahead or before 2000 are refused before any file; a backdated
/// session resumes from the session before it; a tripped session is skipped by
/// `--resume`; a first visit's `--resume` starts from zero weights and says so; sessions
/// are numbered per patient; convergence and progress use the patient's dead zone.
#[test]
fn dates_resumes_numbers_and_the_patients_dead_zone() {
    let dir = scratch("records-dates");
    let db = dir.join("s.sqlite");
    ok(&db, &["patients", "add", "P14"]);
    ok(&db, &["patients", "add", "P15"]);
    let sc = scenario(&dir, "short", 0.5, "aan", "");
    let o = dir.join("x");
    for (date, says) in [
        ("2062-03-02", "is in the future"),
        ("1999-12-31", "before 2000-01-01"),
    ] {
        refused(
            &db,
            &[
                "simulate",
                sc.to_str().unwrap(),
                "--patient",
                "P14",
                "--date",
                date,
                "--out",
                o.to_str().unwrap(),
            ],
            says,
        );
    }
    assert!(!o.exists());
    // a first visit with --resume: zero weights, said
    let out = run(
        &db,
        &[
            "simulate",
            sc.to_str().unwrap(),
            "--summary-only",
            "--patient",
            "P14",
            "--date",
            "2026-01-05",
            "--resume",
            "--out",
            dir.join("v1").to_str().unwrap(),
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("starts from zero weights")
            && stdout.contains("session 1 of patient P14")
            && stdout.contains("from zero weights"),
        "{stdout}"
    );
    simulate(&db, &sc, "P14", "2026-01-09", &dir.join("v2"), true);
    // a lost cable trips the supervisor: recorded, but never resumed from
    let broken = scenario(
        &dir,
        "broken",
        0.5,
        "aan",
        "[faults]\ncable_break = 2\ncable_break_time = 1.0\n",
    );
    let out = run(
        &db,
        &[
            "simulate",
            broken.to_str().unwrap(),
            "--summary-only",
            "--patient",
            "P14",
            "--date",
            "2026-01-12",
            "--resume",
            "--out",
            dir.join("v3").to_str().unwrap(),
        ],
    );
    let _ = out;
    let show = ok(&db, &["patients", "show", "P14"]);
    let tripped = show
        .lines()
        .any(|l| l.contains("2026-01-12") && l.contains("(tripped)"));
    let resumed = ok(
        &db,
        &[
            "simulate",
            sc.to_str().unwrap(),
            "--summary-only",
            "--patient",
            "P14",
            "--date",
            "2026-01-14",
            "--resume",
            "--out",
            dir.join("v4").to_str().unwrap(),
        ],
    );
    if tripped {
        assert!(
            resumed.contains("resumed from session 2 of 2026-01-09"),
            "{resumed}"
        );
    }
    assert!(tripped, "the broken cable did not trip: {show}");
    // a backdated session resumes from the one before its date, not a later one
    let back = ok(
        &db,
        &[
            "simulate",
            sc.to_str().unwrap(),
            "--summary-only",
            "--patient",
            "P14",
            "--date",
            "2026-01-07",
            "--resume",
            "--out",
            dir.join("v0").to_str().unwrap(),
        ],
    );
    assert!(
        back.contains("resumed from session 1 of 2026-01-05"),
        "{back}"
    );
    assert!(back.contains("session 5 of patient P14"), "{back}");
    // another patient's first session is their session 1
    let other = ok(
        &db,
        &[
            "simulate",
            sc.to_str().unwrap(),
            "--summary-only",
            "--patient",
            "P15",
            "--date",
            "2026-01-07",
            "--out",
            dir.join("w1").to_str().unwrap(),
        ],
    );
    assert!(other.contains("session 1 of patient P15"), "{other}");
    // the patient's dead zone: convergence into 0.08 m, and progress says 0.08 m
    ok(
        &db,
        &[
            "patients",
            "limits",
            "P15",
            "--dead-zone-width",
            "0.08",
            "--by",
            "PT",
        ],
    );
    simulate(&db, &sc, "P15", "2026-01-09", &dir.join("w2"), true);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("w2/summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["convergence"]["tunnel_m"].as_f64(), Some(0.08));
    let p = dir.join("progress");
    ok(&db, &["progress", "P15", "--out", p.to_str().unwrap()]);
    let md = std::fs::read_to_string(p.join("progress.md")).unwrap();
    assert!(md.contains("each session's dead-zone width"), "{md}");
    ok(&db, &["patients", "add", "P16"]);
    ok(
        &db,
        &[
            "patients",
            "limits",
            "P16",
            "--dead-zone-width",
            "0.08",
            "--by",
            "PT",
        ],
    );
    simulate(&db, &sc, "P16", "2026-01-09", &dir.join("u1"), false);
    let p = dir.join("progress16");
    ok(&db, &["progress", "P16", "--out", p.to_str().unwrap()]);
    let md = std::fs::read_to_string(p.join("progress.md")).unwrap();
    assert!(
        md.contains("within 0.08 m") && !md.contains("0.05 m"),
        "{md}"
    );
}

/// `--db` must name a file of ours: `:memory:`, an SQLite URI, a FIFO, a device and
/// another program's SQLite file are one sentence each, and the foreign file is unchanged.
#[test]
fn the_store_is_a_file_of_ours() {
    let dir = scratch("records-db");
    let fifo = dir.join("fifo");
    let made = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(made.success());
    let foreign = dir.join("places.sqlite");
    let py = Command::new("python3")
        .args([
            "-c",
            "import sqlite3,sys; c=sqlite3.connect(sys.argv[1]); c.execute('CREATE TABLE moz_places (url TEXT)'); c.commit()",
        ])
        .arg(&foreign)
        .status()
        .unwrap();
    assert!(py.success());
    let before = std::fs::read(&foreign).unwrap();
    for (db, says) in [
        (":memory:".to_string(), "in-memory database"),
        ("file:s.sqlite?mode=memory".into(), "SQLite URI"),
        (fifo.display().to_string(), "FIFO"),
        ("/dev/null".into(), "a device"),
        (
            foreign.display().to_string(),
            "SQLite file of another program",
        ),
    ] {
        refused(Path::new(&db), &["patients", "add", "P21"], says);
        refused(Path::new(&db), &["patients", "list"], says);
    }
    assert_eq!(std::fs::read(&foreign).unwrap(), before);
    assert!(!dir.join("places.sqlite-wal").exists());
}

/// Exports are private (0600 files in a 0700 folder); IDs that look like names or hold a
/// date are refused unless `--allow-id`; a delete beside a reader does not claim the space
/// reclaimed, and a second delete once the reader is gone does.
#[test]
fn privacy_exports_ids_and_deletion() {
    use std::os::unix::fs::PermissionsExt;
    let dir = scratch("records-privacy");
    let db = dir.join("s.sqlite");
    for id in ["Jane_Doe", "MariaRossi", "Doe-Jane-1975-03-02"] {
        refused(&db, &["patients", "add", id], "is invalid");
    }
    ok(&db, &["patients", "add", "SITEX", "--allow-id"]);
    ok(&db, &["patients", "add", "P22"]);
    let sc = scenario(&dir, "short", 0.5, "aan", "");
    simulate(&db, &sc, "P22", "2026-03-02", &dir.join("v"), false);
    let export = dir.join("export");
    ok(
        &db,
        &[
            "patients",
            "export",
            "P22",
            "--out",
            export.to_str().unwrap(),
        ],
    );
    let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode(&export), 0o700);
    for f in ["sessions.csv", "cycles.csv", "sessions.json"] {
        assert_eq!(mode(&export.join(f)), 0o600, "{f}");
    }
    // a reader holding a read transaction open while the patient is deleted
    let mut reader = Command::new("python3")
        .args([
            "-c",
            "import sqlite3,sys; c=sqlite3.connect(sys.argv[1], isolation_level=None); c.execute('BEGIN'); c.execute('SELECT COUNT(*) FROM sessions').fetchall(); print('reading', flush=True); sys.stdin.read()",
        ])
        .arg(&db)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(reader.stdout.take().unwrap()),
        &mut line,
    )
    .unwrap();
    assert_eq!(line.trim(), "reading");
    let out = run(&db, &["patients", "delete", "P22", "--yes"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("is not reclaimed"), "{err}");
    drop(reader.stdin.take());
    reader.wait().unwrap();
    // the reader's close emptied the log into the file (SQLite's last connection does), or
    // the second delete reclaims the space: either way the ID is gone
    let again = run(&db, &["patients", "delete", "P22", "--yes"]);
    let said = String::from_utf8_lossy(&again.stdout).to_string()
        + &String::from_utf8_lossy(&again.stderr);
    assert!(
        said.contains("space reclaimed") || said.contains("no patient `P22`"),
        "{said}"
    );
    for f in [db.clone(), dir.join("s.sqlite-wal")] {
        let bytes = std::fs::read(&f).unwrap_or_default();
        assert!(!bytes.windows(3).any(|w| w == b"P22"), "{}", f.display());
    }
}

/// The store renamed while `serve --patient` runs: serve records the session in neither
/// file, says so and exits 6 (it used to print "recorded" while neither file held it).
#[test]
fn serve_does_not_record_into_a_store_moved_during_the_session() {
    use super::serve::{Plant, loopback_scenario};
    let dir = scratch("records-serve-moved");
    let db = dir.join("sessions.sqlite");
    ok(&db, &["patients", "add", "P-07"]);
    let plant = Plant::start("sim1", &["--cycles", "1"]);
    let scenario = loopback_scenario(&dir);
    let out = dir.join("session");
    let child = Command::new(env!("CARGO_BIN_EXE_cdpr-aan"))
        .args(["serve", scenario.to_str().unwrap(), "--robot", &plant.addr])
        .args(["--cycles", "1", "--patient", "P-07", "--db"])
        .arg(&db)
        .arg("--out")
        .arg(&out)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // the session has begun once its staging folder exists (the store is open by then)
    let mut begun = false;
    for _ in 0..3000 {
        begun = std::fs::read_dir(&dir)
            .unwrap()
            .flatten()
            .any(|e| e.file_name().to_string_lossy().starts_with(".session.tmp-"));
        if begun {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    assert!(begun, "serve never began its session");
    let moved = dir.join("moved.sqlite");
    std::fs::rename(&db, &moved).unwrap();
    let o = child.wait_with_output().unwrap();
    plant.finish();
    let err = String::from_utf8_lossy(&o.stderr);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(6), "{stdout}{err}");
    assert!(
        err.contains("was moved or replaced during the session") && !stdout.contains("recorded in"),
        "{stdout}{err}"
    );
    assert!(
        out.join("summary.json").is_file(),
        "the folder is published"
    );
    let show = ok(&moved, &["patients", "show", "P-07"]);
    assert!(show.contains("0 sessions"), "{show}");
}
