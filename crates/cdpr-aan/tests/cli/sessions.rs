//! Patients across sessions through the command line: sessions recorded and resumed, the
//! therapist's limits enforced, progress, export, deletion, kills and a reader beside a
//! writer (issue 25).

use super::{cdpr, scratch};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A short rehabilitation session: sim2's controller, an able subject of `ability`.
pub(super) fn scenario(dir: &Path, name: &str, ability: f64, law: &str, extra: &str) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(
        &path,
        format!(
            "name = \"{name}\"\ncycles = 2\n[trajectory]\nkind = \"gait\"\nperiod = 3.0\n\
             [controller]\nlaw = \"{law}\"\nrho = 0.1\naccel_filter_time = 0.0\n{extra}\n\
             [subject]\nkind = \"able\"\nability = {ability}\n"
        ),
    )
    .unwrap();
    path
}

pub(super) fn run(db: &Path, args: &[&str]) -> Output {
    let mut all: Vec<&str> = args.to_vec();
    all.extend(["--db", db.to_str().unwrap()]);
    cdpr(&all)
}

pub(super) fn ok(db: &Path, args: &[&str]) -> String {
    let out = run(db, args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

pub(super) fn refused(db: &Path, args: &[&str], says: &str) {
    let out = run(db, args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} was accepted");
    assert!(err.contains(says), "{args:?}: {err}");
    assert_eq!(
        err.trim().lines().count(),
        1,
        "{args:?}: not one line: {err}"
    );
}

/// A column of a CSV file by its header name.
pub(super) fn column(csv: &str, name: &str) -> Vec<f64> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let i = header.iter().position(|h| *h == name).unwrap();
    lines
        .map(|l| l.split(',').nth(i).unwrap().parse().unwrap_or(f64::NAN))
        .collect()
}

pub(super) fn simulate(
    db: &Path,
    scenario: &Path,
    patient: &str,
    date: &str,
    out: &Path,
    resume: bool,
) {
    let mut args = vec![
        "simulate",
        scenario.to_str().unwrap(),
        "--summary-only",
        "--patient",
        patient,
        "--date",
        date,
        "--out",
        out.to_str().unwrap(),
    ];
    if resume {
        args.push("--resume");
    }
    ok(db, &args);
}

/// The "done when": six sessions of a patient whose ability rises from 0.3 to 0.9,
/// each resuming the last, give a progress.csv whose assistance falls, and its figure.
#[test]
fn six_resumed_sessions_of_a_recovering_patient_show_assistance_falling() {
    let dir = scratch("six-sessions");
    let db = dir.join("store").join("sessions.sqlite");
    ok(&db, &["patients", "add", "P01", "--note", "simulated"]);
    let dates = [
        "2026-01-05",
        "2026-01-12",
        "2026-01-19",
        "2026-01-26",
        "2026-02-02",
        "2026-02-09",
    ];
    for (k, date) in dates.iter().enumerate() {
        let ability = 0.3 + 0.12 * k as f64;
        let s = scenario(&dir, &format!("week{k}"), ability, "aan", "");
        simulate(&db, &s, "P01", date, &dir.join(format!("run{k}")), k > 0);
        if k > 0 {
            // resumed: this session started from the last one's final weights, bit for bit
            let before =
                std::fs::read_to_string(dir.join(format!("run{}/weights.csv", k - 1))).unwrap();
            let start =
                std::fs::read_to_string(dir.join(format!("run{k}/initial_weights.csv"))).unwrap();
            assert_eq!(
                before,
                start,
                "session {k} did not resume from session {}",
                k - 1
            );
        }
    }
    let out = dir.join("progress");
    ok(&db, &["progress", "P01", "--out", out.to_str().unwrap()]);
    let csv = std::fs::read_to_string(out.join("progress.csv")).unwrap();
    assert_eq!(csv.lines().count(), 7, "{csv}");
    let a = column(&csv, "assistance_n_s");
    assert!(a[5] < 0.5 * a[0], "assistance did not fall: {a:?}");
    assert!(a.windows(2).filter(|w| w[1] < w[0]).count() >= 4, "{a:?}");
    for name in [
        "rms_position_error_m",
        "nn_share",
        "dead_zone_fraction",
        "trips",
    ] {
        assert!(
            column(&csv, name).iter().all(|v| v.is_finite()),
            "{name}: {csv}"
        );
    }
    for f in [
        "progress.md",
        "progress_assistance.png",
        "progress_rms_error.png",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let md = std::fs::read_to_string(out.join("progress.md")).unwrap();
    assert!(md.contains("trend per week"), "{md}");
    // the view opens the progress folder: its table and its figures (before, a folder
    // without a time series or a sweep table was refused)
    let page = dir.join("progress.html");
    let o = super::cdpr(&[
        "view",
        out.to_str().unwrap(),
        "--html",
        page.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(&page).unwrap();
    let data = embedded_data(&html);
    let table = &data["index"]["table"];
    assert_eq!(table["file"], "progress.csv");
    assert_eq!(table["rows"].as_array().unwrap().len(), 6);
    let figures: Vec<&str> = table["figures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["name"].as_str().unwrap())
        .collect();
    for f in ["progress_assistance.png", "progress_rms_error.png"] {
        assert!(figures.contains(&f), "{f} not in {figures:?}");
    }
}

/// The data a `view --html` page embeds (gzip in base64, `window.CDPR_DATA_GZ`).
fn embedded_data(html: &str) -> serde_json::Value {
    use std::io::Read;
    let b64 = html
        .split("window.CDPR_DATA_GZ = \"")
        .nth(1)
        .and_then(|r| r.split('"').next())
        .expect("embedded data");
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        _ => 63,
    };
    let mut gz = Vec::new();
    for chunk in b64.trim_end_matches('=').as_bytes().chunks(4) {
        let v: Vec<u32> = chunk.iter().map(|&c| u32::from(value(c))).collect();
        let n = v.iter().fold(0u32, |a, &x| (a << 6) | x) << (6 * (4 - v.len()));
        gz.extend_from_slice(&n.to_be_bytes()[1..v.len()]);
    }
    let mut text = String::new();
    flate2::read::GzDecoder::new(&gz[..])
        .read_to_string(&mut text)
        .unwrap();
    serde_json::from_str(&text).unwrap()
}

#[test]
fn resume_is_refused_for_another_law_robot_or_weights_beyond_w_max() {
    let dir = scratch("resume");
    let db = dir.join("s.sqlite");
    ok(&db, &["patients", "add", "P02"]);
    let aan = scenario(&dir, "aan", 0.5, "aan", "");
    simulate(&db, &aan, "P02", "2026-01-05", &dir.join("r1"), false);
    let pd = scenario(&dir, "pd", 0.5, "pd", "");
    let out = dir.join("r2");
    let o = out.to_str().unwrap();
    refused(
        &db,
        &[
            "simulate",
            pd.to_str().unwrap(),
            "--summary-only",
            "--patient",
            "P02",
            "--resume",
            "--out",
            o,
        ],
        "ran the aan law",
    );
    let six = super::example("sim1-six-cable.toml");
    refused(
        &db,
        &[
            "simulate",
            &six,
            "--summary-only",
            "--patient",
            "P02",
            "--resume",
            "--out",
            o,
        ],
        "ran another robot",
    );
    let tight = scenario(&dir, "tight", 0.5, "aan", "w_max = 1e-6");
    refused(
        &db,
        &[
            "simulate",
            tight.to_str().unwrap(),
            "--summary-only",
            "--patient",
            "P02",
            "--resume",
            "--out",
            o,
        ],
        "beyond the bound W_max",
    );
    refused(
        &db,
        &[
            "simulate",
            aan.to_str().unwrap(),
            "--patient",
            "P99",
            "--out",
            o,
        ],
        "no patient `P99`",
    );
    refused(
        &db,
        &[
            "simulate",
            aan.to_str().unwrap(),
            "--patient",
            "P02",
            "--date",
            "2026-02-30",
            "--out",
            o,
        ],
        "is invalid",
    );
    assert!(!out.exists(), "a refused session wrote its folder");
    // nothing but the first session was recorded
    let show = ok(&db, &["patients", "show", "P02"]);
    assert!(show.contains("1 sessions"), "{show}");
}

/// The therapist's limits reach the run: the gait period and dead-zone width set the
/// scenario's keys, and no cycle's assistance beyond weight support exceeds the cap.
#[test]
fn limits_are_applied_and_the_assistance_cap_is_never_exceeded() {
    let dir = scratch("limits");
    let db = dir.join("s.sqlite");
    ok(&db, &["patients", "add", "P03"]);
    let weak = scenario(&dir, "weak", 0.3, "aan", "");
    // uncapped, the weak patient gets more than the cap: the test below can fail
    let cap = 0.5;
    ok(&db, &["patients", "add", "F01"]);
    simulate(&db, &weak, "F01", "2026-01-05", &dir.join("free"), false);
    let free: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("free/summary.json")).unwrap()).unwrap();
    let over = free["cycles"].as_array().unwrap().iter().any(|c| {
        c["assistance_integral"].as_f64().unwrap() > cap * c["samples"].as_f64().unwrap() * 1e-3
    });
    assert!(
        over,
        "the uncapped session stays under the cap already: {free}"
    );
    refused(
        &db,
        &[
            "patients",
            "limits",
            "P03",
            "--gait-period",
            "1",
            "--by",
            "PT",
        ],
        "must be 2 to 10 s",
    );
    refused(
        &db,
        &["patients", "limits", "P03", "--gait-period", "4"],
        "--by is missing",
    );
    ok(
        &db,
        &[
            "patients",
            "limits",
            "P03",
            "--gait-period",
            "4",
            "--dead-zone-width",
            "0.08",
            "--assistance-cap",
            "0.5",
            "--by",
            "PT AB",
        ],
    );
    let shown = ok(&db, &["patients", "limits", "P03"]);
    assert!(
        shown.contains("by PT AB") && shown.contains("assistance cap 0.5 N"),
        "{shown}"
    );
    simulate(&db, &weak, "P03", "2026-01-06", &dir.join("capped"), false);
    let toml = std::fs::read_to_string(dir.join("capped/scenario.toml")).unwrap();
    let s: toml::Table = toml.parse().unwrap();
    assert_eq!(s["trajectory"]["period"].as_float(), Some(4.0));
    assert!(
        (s["controller"]["gamma"].as_float().unwrap() - 120.0 * (0.05f64 / 0.08).powi(3)).abs()
            < 1e-9
    );
    assert_eq!(s["limits"]["assistance_cap"].as_float(), Some(0.5));
    let capped: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("capped/summary.json")).unwrap()).unwrap();
    for c in capped["cycles"].as_array().unwrap() {
        let samples = c["samples"].as_f64().unwrap();
        assert_eq!(samples, 4000.0, "the gait period limit did not apply");
        let a = c["assistance_integral"].as_f64().unwrap();
        assert!(
            a <= cap * samples * 1e-3 * (1.0 + 1e-9),
            "cycle over the cap: {a} N s"
        );
    }
    // the session remembers what it ran under
    let out = dir.join("export");
    ok(
        &db,
        &["patients", "export", "P03", "--out", out.to_str().unwrap()],
    );
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("sessions.json")).unwrap()).unwrap();
    assert_eq!(j["sessions"][0]["limits"]["assistance_cap_n"], 0.5);
    assert_eq!(j["limits"][0]["set_by"], "PT AB");
}

#[test]
fn export_and_delete_leave_no_row_of_the_patient() {
    let dir = scratch("delete");
    let db = dir.join("s.sqlite");
    refused(&db, &["patients", "add", "Jane Doe"], "never a name");
    for p in ["KEEP7", "GONE9"] {
        ok(&db, &["patients", "add", p]);
    }
    let s = scenario(&dir, "s", 0.6, "aan", "");
    for (k, d) in ["2026-01-05", "2026-01-07"].iter().enumerate() {
        simulate(&db, &s, "GONE9", d, &dir.join(format!("g{k}")), k > 0);
    }
    simulate(&db, &s, "KEEP7", "2026-01-05", &dir.join("k0"), false);
    let out = dir.join("export");
    ok(
        &db,
        &[
            "patients",
            "export",
            "GONE9",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    let csv = std::fs::read_to_string(out.join("sessions.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    let cycles = std::fs::read_to_string(out.join("cycles.csv")).unwrap();
    assert_eq!(cycles.lines().count(), 5, "{cycles}");
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("sessions.json")).unwrap()).unwrap();
    assert_eq!(j["sessions"].as_array().unwrap().len(), 2);
    assert!(
        j["sessions"][1]["scenario_toml"]
            .as_str()
            .unwrap()
            .contains("initial_weights")
    );
    assert_eq!(j["sessions"][1]["summary"]["complete"], true);
    refused(&db, &["patients", "delete", "GONE9"], "add --yes");
    let said = ok(&db, &["patients", "delete", "GONE9", "--yes"]);
    assert!(said.contains("2 sessions, 4 cycles"), "{said}");
    refused(&db, &["patients", "show", "GONE9"], "no patient `GONE9`");
    let store = cdpr_store::Store::open(&db).unwrap();
    assert_eq!(store.rows_of("GONE9").unwrap(), 0);
    store.integrity_check().unwrap();
    drop(store);
    for f in [db.clone(), db.with_extension("sqlite-wal")] {
        let bytes = std::fs::read(&f).unwrap_or_default();
        assert!(
            !bytes.windows(5).any(|w| w == b"GONE9"),
            "{} still holds the patient",
            f.display()
        );
    }
    // the run folders on disk are the user's: left alone
    assert!(dir.join("g0/summary.json").is_file());
    let list = ok(&db, &["patients", "list"]);
    assert!(list.contains("KEEP7") && !list.contains("GONE9"), "{list}");
}

/// `simulate --patient` killed (SIGKILL) at points through its run, its store write
/// included, leaves a whole store, and `progress` works after every kill.
#[test]
fn a_killed_session_leaves_the_store_whole_and_progress_works() {
    let dir = scratch("kill-session");
    let db = dir.join("s.sqlite");
    ok(&db, &["patients", "add", "P05"]);
    let s = scenario(&dir, "s", 0.6, "aan", "");
    simulate(&db, &s, "P05", "2026-01-05", &dir.join("first"), false);
    let args = |out: &Path| -> Vec<String> {
        [
            "simulate",
            s.to_str().unwrap(),
            "--summary-only",
            "--cycles",
            "1",
            "--patient",
            "P05",
            "--resume",
            "--out",
            out.to_str().unwrap(),
            "--db",
            db.to_str().unwrap(),
        ]
        .map(String::from)
        .to_vec()
    };
    // one whole run to learn how long a session takes here, then kills spread across it
    let t0 = std::time::Instant::now();
    assert!(
        Command::new(env!("CARGO_BIN_EXE_cdpr-aan"))
            .args(args(&dir.join("timed")))
            .status()
            .unwrap()
            .success()
    );
    let took = t0.elapsed().as_micros() as u64;
    let mut recorded = 2;
    for k in 0..12u64 {
        let mut child = Command::new(env!("CARGO_BIN_EXE_cdpr-aan"))
            .args(args(&dir.join(format!("k{k}"))))
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        // from early to just past the end, the store write near the end included
        std::thread::sleep(std::time::Duration::from_micros(took * (40 + 6 * k) / 100));
        let _ = child.kill();
        let _ = child.wait();
        let store = cdpr_store::Store::open(&db).unwrap();
        store.integrity_check().unwrap();
        let sessions = store.sessions("P05").unwrap();
        assert!(sessions.len() >= recorded);
        recorded = sessions.len();
        for x in &sessions {
            assert_eq!(x.cycle_count as usize, store.cycles(x.id).unwrap().len());
            assert!(x.cycle_count >= 1, "a session without its cycles");
        }
        drop(store);
        ok(
            &db,
            &[
                "progress",
                "P05",
                "--out",
                dir.join("progress").to_str().unwrap(),
            ],
        );
    }
}

/// A session recording while `progress` reads the same store: every read succeeds.
#[test]
fn progress_reads_while_a_session_records() {
    let dir = scratch("two-processes");
    let db = dir.join("s.sqlite");
    ok(&db, &["patients", "add", "P06"]);
    let s = scenario(&dir, "s", 0.6, "aan", "");
    simulate(&db, &s, "P06", "2026-01-05", &dir.join("r0"), false);
    let writer = {
        let (db, s, dir) = (db.clone(), s.clone(), dir.clone());
        std::thread::spawn(move || {
            for k in 1..4 {
                let date = format!("2026-01-{:02}", 5 + 2 * k);
                simulate(&db, &s, "P06", &date, &dir.join(format!("r{k}")), true);
            }
        })
    };
    let mut reads = 0;
    while !writer.is_finished() || reads == 0 {
        ok(
            &db,
            &[
                "progress",
                "P06",
                "--out",
                dir.join("progress").to_str().unwrap(),
            ],
        );
        reads += 1;
    }
    writer.join().unwrap();
    let csv = std::fs::read_to_string(dir.join("progress/progress.csv")).unwrap();
    assert!(csv.lines().count() >= 2);
    ok(
        &db,
        &[
            "progress",
            "P06",
            "--out",
            dir.join("progress").to_str().unwrap(),
        ],
    );
    let csv = std::fs::read_to_string(dir.join("progress/progress.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5, "{csv}");
}

#[test]
fn study_recovery_runs_both_laws_from_one_store() {
    let dir = scratch("recovery");
    let out = dir.join("rec");
    let o = cdpr(&[
        "study",
        "recovery",
        "--sessions",
        "4",
        "--cycles",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "report.md",
        "recovery.csv",
        "aan/progress.csv",
        "pd/progress.csv",
        "progress_assistance_by_law.png",
        "sessions.sqlite",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let csv = std::fs::read_to_string(out.join("recovery.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5);
    let ability = column(&csv, "ability");
    assert!(ability[0] < ability[3], "{ability:?}");
    let store = cdpr_store::Store::open(&out.join("sessions.sqlite")).unwrap();
    for p in ["recovery-aan", "recovery-pd"] {
        let s = store.sessions(p).unwrap();
        assert_eq!(s.len(), 4);
        // every visit after the first resumed from the one before
        assert!(s[1].data.scenario_toml.contains("initial_weights.csv"));
    }
}
