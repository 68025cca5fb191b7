//! The store's promises: a migration from an older schema keeps every row, a newer one is
//! refused, a kill -9 at any moment of a write leaves a whole file with whole sessions, a
//! reader and a writer work at once, a deleted patient leaves no row and no byte.
#![allow(clippy::unwrap_used, missing_docs)]

use cdpr_store::{
    CycleRecord, Date, LimitName, Limits, MIGRATIONS, NewSession, SCHEMA_VERSION, Store,
};
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cdpr-store-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A session of `cycles` cycles whose texts are big enough to span several pages, so a
/// kill can land in the middle of writing them.
fn session(patient: &str, date: &str, cycles: u32) -> NewSession {
    NewSession {
        patient: patient.into(),
        date: date.into(),
        recorded_at: "2026-01-05T10:00:00Z".into(),
        source: "simulate".into(),
        scenario_name: "sim2".into(),
        scenario_toml: format!("# {patient}\n{}", "x = 1\n".repeat(3000)),
        robot_toml: "anchors = []\n".into(),
        law: "aan".into(),
        cables: 4,
        neurons: 9,
        complete: true,
        trips: 0,
        trip: None,
        cycles_to_converge: Some(1),
        final_weights: "w_x,w_y,w_phi\n0.0,0.0,0.0\n".into(),
        weights_norm: 0.0,
        folder: Some(format!("/results/{patient}")),
        summary_json: format!("{{\"patient\": \"{patient}\"}}"),
        limits_json: None,
        cycles: (1..=cycles)
            .map(|c| CycleRecord {
                cycle: c,
                samples: 3000,
                duration_s: 3.0,
                effort_n_s: 10.0,
                weight_support_n_s: 8.0,
                assistance_n_s: 2.0 / c as f64,
                nn_effort_n_s: 1.0,
                rms_position_error_m: 0.01,
                max_position_error_m: 0.02,
                dead_zone_s: Some(2.9),
                metrics_json: format!("{{\"cycle\": {c}, \"pad\": \"{}\"}}", "p".repeat(2000)),
            })
            .collect(),
    }
}

/// Every session has all its cycles: a torn write would leave fewer.
fn assert_sessions_whole(store: &Store, patient: &str, cycles: u32) -> usize {
    let sessions = store.sessions(patient).unwrap();
    for s in &sessions {
        assert_eq!(s.cycle_count, cycles, "session {} is torn", s.id);
    }
    sessions.len()
}

#[test]
fn a_store_of_schema_version_1_is_migrated_keeping_its_rows() {
    let dir = scratch("migrate");
    let path = dir.join("old.sqlite");
    {
        // a store as the first release wrote it
        let c = rusqlite::Connection::open(&path).unwrap();
        c.execute_batch(MIGRATIONS[0]).unwrap();
        c.execute_batch(
            "PRAGMA user_version = 1;
             INSERT INTO patients VALUES ('P01', 'old', '2025-01-01T00:00:00Z');
             INSERT INTO sessions (patient, date, recorded_at, source, scenario_name,
                 scenario_toml, robot_toml, law, cables, neurons, complete, trips, trip,
                 cycles_to_converge, final_weights, weights_norm, folder, summary_json)
             VALUES ('P01', '2025-01-02', '2025-01-02T00:00:00Z', 'serve', 'sim2', 's', 'r',
                 'aan', 4, 9, 1, 0, NULL, 1, 'w', 0.5, NULL, '{}');
             INSERT INTO cycles VALUES (1, 1, 3000, 3.0, 10, 8, 2, 1, 0.01, 0.02, '{}');",
        )
        .unwrap();
    }
    let mut store = Store::open(&path).unwrap();
    assert_eq!(store.schema_version().unwrap(), SCHEMA_VERSION);
    const { assert!(SCHEMA_VERSION >= 2) };
    let s = store.sessions("P01").unwrap();
    assert_eq!(s.len(), 1);
    assert_eq!(s[0].data.weights_norm, 0.5);
    assert_eq!(s[0].data.limits_json, None);
    // version 3: numbered among the patient's sessions, and the file says it is ours
    assert_eq!(s[0].number, 1);
    let c = rusqlite::Connection::open(&path).unwrap();
    let app: i32 = c
        .query_row("PRAGMA application_id", [], |r| r.get(0))
        .unwrap();
    assert_eq!(app, cdpr_store::APPLICATION_ID);
    drop(c);
    let c = store.cycles(s[0].id).unwrap();
    assert_eq!((c.len(), c[0].dead_zone_s), (1, None));
    // what version 2 added works on the migrated file
    let l = Limits {
        gait_period_s: Some(4.0),
        ..Default::default()
    };
    store.set_limits("P01", &l, &[], "PT AB").unwrap();
    assert_eq!(store.limits("P01").unwrap().unwrap().limits, l);
    store.integrity_check().unwrap();
}

#[test]
fn a_newer_schema_is_refused_with_a_sentence() {
    let dir = scratch("newer");
    let path = dir.join("new.sqlite");
    drop(Store::open(&path).unwrap());
    let c = rusqlite::Connection::open(&path).unwrap();
    c.execute_batch(&format!("PRAGMA user_version = {};", SCHEMA_VERSION + 1))
        .unwrap();
    drop(c);
    let e = Store::open(&path).unwrap_err().to_string();
    assert!(e.contains("newer than this cdpr-aan"), "{e}");
    // not a store at all
    std::fs::write(
        dir.join("junk.sqlite"),
        b"not a database, just text ".repeat(100),
    )
    .unwrap();
    let e = Store::open(&dir.join("junk.sqlite"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("cannot open the session store"), "{e}");
}

#[test]
fn the_file_is_private_to_its_owner() {
    use std::os::unix::fs::PermissionsExt;
    let dir = scratch("mode");
    let path = dir.join("sub").join("s.sqlite");
    let mut store = Store::open(&path).unwrap();
    store.add_patient("P01", "").unwrap();
    store
        .record_session(&session("P01", "2026-01-05", 2))
        .unwrap();
    for p in [path.clone(), path.with_extension("sqlite-wal")] {
        let mode = std::fs::metadata(&p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600, "{}", p.display());
    }
    let mode = std::fs::metadata(dir.join("sub"))
        .unwrap()
        .permissions()
        .mode()
        & 0o777;
    assert_eq!(mode, 0o700);
}

fn file_contains(path: &Path, needle: &[u8]) -> bool {
    std::fs::read(path).is_ok_and(|b| b.windows(needle.len()).any(|w| w == needle))
}

#[test]
fn deleting_a_patient_leaves_no_row_and_no_byte_of_theirs() {
    let dir = scratch("delete");
    let path = dir.join("s.sqlite");
    let mut store = Store::open(&path).unwrap();
    for p in ["KEEP01", "GONE42"] {
        store.add_patient(p, "").unwrap();
        for d in ["2026-01-05", "2026-01-07"] {
            store.record_session(&session(p, d, 3)).unwrap();
        }
    }
    store
        .set_limits("GONE42", &Limits::default(), &[], "PT AB")
        .unwrap();
    assert!(
        file_contains(&path, b"GONE42")
            || file_contains(&path.with_extension("sqlite-wal"), b"GONE42")
    );
    let d = store.delete_patient("GONE42").unwrap();
    assert_eq!(
        (d.sessions, d.cycles, d.limits, d.reclaimed),
        (2, 6, 1, true)
    );
    assert_eq!(store.rows_of("GONE42").unwrap(), 0);
    assert!(matches!(
        store.patient("GONE42"),
        Err(cdpr_store::StoreError::NoPatient(_))
    ));
    assert_eq!(assert_sessions_whole(&store, "KEEP01", 3), 2);
    drop(store);
    // the ID, the note, the scenario text: none of it in the file or its log
    for f in [path.clone(), path.with_extension("sqlite-wal")] {
        assert!(
            !file_contains(&f, b"GONE42"),
            "{} still holds the patient",
            f.display()
        );
    }
    assert!(file_contains(&path, b"KEEP01"));
}

/// Not a test on its own: the writer that the kill test runs in a child process. It adds
/// sessions as fast as it can until it is killed.
#[test]
#[ignore = "run by a_kill_at_any_moment_leaves_the_store_whole"]
fn writer_child() {
    let Some(path) = std::env::var_os("CDPR_STORE_WRITER") else {
        return;
    };
    let mut store = Store::open(Path::new(&path)).unwrap();
    let mut k = 0u64;
    loop {
        store
            .record_session(&session("P01", "2026-01-05", 4))
            .unwrap();
        k += 1;
        if k.is_multiple_of(7) {
            store
                .set_limits(
                    "P01",
                    &Limits {
                        gait_period_s: Some(3.0 + (k % 5) as f64),
                        ..Default::default()
                    },
                    &[],
                    "t",
                )
                .unwrap();
        }
    }
}

fn writer(path: &Path) -> Child {
    Command::new(std::env::current_exe().unwrap())
        .args(["writer_child", "--exact", "--ignored", "--nocapture"])
        .env("CDPR_STORE_WRITER", path)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap()
}

#[test]
fn a_kill_at_any_moment_leaves_the_store_whole() {
    let dir = scratch("kill");
    let path = dir.join("s.sqlite");
    let mut store = Store::open(&path).unwrap();
    store.add_patient("P01", "").unwrap();
    drop(store);
    // kill -9 after 0 to 60 ms of writing, twenty times (SplitMix-like steps, fixed seed)
    let mut x: u64 = 0x2545_F491_4F6C_DD1D;
    let mut before = 0;
    for round in 0..20 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let mut child = writer(&path);
        std::thread::sleep(Duration::from_micros(20_000 + x % 60_000));
        child.kill().unwrap();
        child.wait().unwrap();
        let store = Store::open(&path).unwrap();
        store.integrity_check().unwrap();
        let n = assert_sessions_whole(&store, "P01", 4);
        assert!(
            n >= before,
            "round {round}: sessions went from {before} to {n}"
        );
        before = n;
    }
    assert!(
        before > 0,
        "the writer never committed: the kills proved nothing"
    );
}

#[test]
fn a_reader_and_a_writer_at_once() {
    let dir = scratch("concurrent");
    let path = dir.join("s.sqlite");
    let mut store = Store::open(&path).unwrap();
    store.add_patient("P01", "").unwrap();
    drop(store);
    let mut child = writer(&path);
    let reader = Store::open(&path).unwrap();
    let start = Instant::now();
    let (mut reads, mut last) = (0, 0);
    while reads < 200 && start.elapsed() < Duration::from_secs(60) {
        // every read sees whole sessions, and never fewer than before
        let n = assert_sessions_whole(&reader, "P01", 4);
        assert!(n >= last);
        last = n;
        reads += 1;
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(last > 0, "the reader never saw the writer's sessions");
    Store::open(&path).unwrap().integrity_check().unwrap();
}

#[test]
fn bad_input_is_refused_with_a_sentence() {
    let dir = scratch("bad");
    let mut store = Store::open(&dir.join("s.sqlite")).unwrap();
    let e = store.add_patient("Jane Doe", "").unwrap_err().to_string();
    assert!(e.contains("never a name"), "{e}");
    store.add_patient("P01", "").unwrap();
    assert!(
        store
            .add_patient("P01", "")
            .unwrap_err()
            .to_string()
            .contains("exists already")
    );
    let e = store
        .record_session(&session("P02", "2026-01-05", 1))
        .unwrap_err()
        .to_string();
    assert!(e.contains("no patient `P02`"), "{e}");
    let e = store
        .record_session(&session("P01", "2026-02-30", 1))
        .unwrap_err()
        .to_string();
    assert!(e.contains("date `2026-02-30` is invalid"), "{e}");
    let bad = Limits {
        assistance_cap_n: Some(f64::NAN),
        ..Default::default()
    };
    assert!(store.set_limits("P01", &bad, &[], "PT").is_err());
    assert!(
        store
            .set_limits("P01", &Limits::default(), &[], " ")
            .is_err()
    );
    assert!(
        Store::open(&dir)
            .unwrap_err()
            .to_string()
            .contains("is a folder")
    );
}

/// Issue 33: a store is a file of ours. URIs, `:memory:`, a FIFO, a device, a text file and
/// another program's SQLite file are refused with a sentence, and nothing is written to
/// them (the foreign file's bytes are unchanged).
#[test]
fn only_a_file_of_ours_is_opened_and_nothing_is_written_to_another() {
    let dir = scratch("ours");
    for (path, says) in [
        (":memory:", "in-memory database"),
        ("file:x.sqlite?mode=memory", "SQLite URI"),
        ("FILE:/tmp/x.sqlite", "SQLite URI"),
        ("/dev/null", "a device"),
        ("", "the path is empty"),
    ] {
        let e = Store::open(Path::new(path)).unwrap_err().to_string();
        assert!(e.contains(says), "{path}: {e}");
    }
    let fifo = dir.join("fifo");
    nix::unistd::mkfifo(&fifo, nix::sys::stat::Mode::S_IRWXU).unwrap();
    let e = Store::open(&fifo).unwrap_err().to_string();
    assert!(e.contains("FIFO"), "{e}");
    let e = Store::open_existing(&fifo).unwrap_err().to_string();
    assert!(e.contains("FIFO"), "{e}");
    // a browser's history, say
    let history = dir.join("places.sqlite");
    {
        let c = rusqlite::Connection::open(&history).unwrap();
        c.execute_batch(
            "CREATE TABLE moz_places (id INTEGER PRIMARY KEY, url TEXT);
             INSERT INTO moz_places (url) VALUES ('https://example.org');",
        )
        .unwrap();
    }
    let before = std::fs::read(&history).unwrap();
    let e = Store::open(&history).unwrap_err().to_string();
    assert!(
        e.contains("a SQLite file of another program") && e.contains("moz_places"),
        "{e}"
    );
    assert_eq!(
        std::fs::read(&history).unwrap(),
        before,
        "the file was written"
    );
    assert!(!dir.join("places.sqlite-wal").exists());
    // another program's file with an application_id, even with tables named like ours
    let other = dir.join("other.sqlite");
    {
        let c = rusqlite::Connection::open(&other).unwrap();
        c.execute_batch("PRAGMA application_id = 42; CREATE TABLE patients (id TEXT);")
            .unwrap();
    }
    let e = Store::open(&other).unwrap_err().to_string();
    assert!(e.contains("application_id 0x2a"), "{e}");
    let junk = dir.join("junk.sqlite");
    std::fs::write(&junk, b"not a database ".repeat(20)).unwrap();
    let e = Store::open(&junk).unwrap_err().to_string();
    assert!(e.contains("is not a SQLite file"), "{e}");
    // an empty file and an empty SQLite file become stores
    std::fs::write(dir.join("empty.sqlite"), b"").unwrap();
    Store::open(&dir.join("empty.sqlite")).unwrap();
    drop(rusqlite::Connection::open(dir.join("blank.sqlite")).unwrap());
    Store::open(&dir.join("blank.sqlite")).unwrap();
}

/// Issue 33: limits set one at a time are all in force afterwards; one is removed alone.
#[test]
fn limits_set_one_at_a_time_keep_the_others() {
    let dir = scratch("limits-merge");
    let mut store = Store::open(&dir.join("s.sqlite")).unwrap();
    store.add_patient("P01", "").unwrap();
    let cap = Limits {
        assistance_cap_n: Some(0.5),
        ..Default::default()
    };
    let width = Limits {
        dead_zone_width_m: Some(0.08),
        ..Default::default()
    };
    store.set_limits("P01", &cap, &[], "PT").unwrap();
    let now = store.set_limits("P01", &width, &[], "PT").unwrap();
    let both = Limits {
        assistance_cap_n: Some(0.5),
        dead_zone_width_m: Some(0.08),
        gait_period_s: None,
    };
    assert_eq!(now, both);
    assert_eq!(store.limits("P01").unwrap().unwrap().limits, both);
    let now = store
        .set_limits("P01", &Limits::default(), &[LimitName::AssistanceCap], "PT")
        .unwrap();
    assert_eq!(now, width);
    assert_eq!(store.limits_history("P01").unwrap().len(), 3);
}

/// Issue 33: sessions are numbered per patient; `--resume`'s session is the latest
/// completed, untripped one dated on or before the new one's date; dates before 2000 or
/// more than a day ahead are refused.
#[test]
fn numbers_resumes_and_dates() {
    let dir = scratch("numbers");
    let mut store = Store::open(&dir.join("s.sqlite")).unwrap();
    for p in ["P01", "P02"] {
        store.add_patient(p, "").unwrap();
    }
    assert_eq!(
        store
            .record_session(&session("P01", "2026-01-05", 1))
            .unwrap()
            .1,
        1
    );
    assert_eq!(
        store
            .record_session(&session("P01", "2026-01-07", 1))
            .unwrap()
            .1,
        2
    );
    // the other patient's first session is their session 1, not 3
    assert_eq!(
        store
            .record_session(&session("P02", "2026-01-07", 1))
            .unwrap()
            .1,
        1
    );
    let mut tripped = session("P01", "2026-01-09", 1);
    tripped.trips = 1;
    tripped.trip = Some("tripped at 1.2 s: cable 2 lost".into());
    store.record_session(&tripped).unwrap();
    let numbers: Vec<u32> = store
        .sessions("P01")
        .unwrap()
        .iter()
        .map(|s| s.number)
        .collect();
    assert_eq!(numbers, [1, 2, 3]);
    let date = |d: &str| Date::parse(d).unwrap();
    let from = |d: &str| {
        store
            .resume_from("P01", date(d))
            .unwrap()
            .map(|s| s.data.date)
    };
    // the tripped session is skipped; a backdated session resumes from an earlier one
    assert_eq!(from("2026-01-10").as_deref(), Some("2026-01-07"));
    assert_eq!(from("2026-01-06").as_deref(), Some("2026-01-05"));
    assert_eq!(from("2026-01-04"), None);
    let e = store
        .record_session(&session("P01", "1999-12-31", 1))
        .unwrap_err()
        .to_string();
    assert!(e.contains("before 2000-01-01"), "{e}");
    let today = Date::parse("2026-03-02").unwrap();
    let e = date("2062-03-02")
        .check_session(today)
        .unwrap_err()
        .to_string();
    assert!(e.contains("in the future"), "{e}");
    date("2026-03-03").check_session(today).unwrap();
}

/// Issue 33: a delete while another connection reads does not claim the space reclaimed
/// (the reader keeps the log from being emptied and the ID stays in the file); once the
/// reader is gone, deleting again reclaims it.
#[test]
fn a_delete_beside_a_reader_says_the_space_is_not_reclaimed() {
    let dir = scratch("delete-reader");
    let path = dir.join("s.sqlite");
    let mut store = Store::open(&path).unwrap();
    for p in ["KEEP01", "GONE42"] {
        store.add_patient(p, "").unwrap();
        store.record_session(&session(p, "2026-01-05", 2)).unwrap();
    }
    let reader = rusqlite::Connection::open(&path).unwrap();
    reader.execute_batch("BEGIN").unwrap();
    let n: i64 = reader
        .query_row("SELECT COUNT(*) FROM sessions", [], |r| r.get(0))
        .unwrap();
    assert_eq!(n, 2);
    let d = store.delete_patient("GONE42").unwrap();
    assert_eq!((d.sessions, d.reclaimed), (1, false));
    assert_eq!(store.rows_of("GONE42").unwrap(), 0);
    reader.execute_batch("COMMIT").unwrap();
    drop(reader);
    let d = store.delete_patient("GONE42").unwrap();
    assert_eq!((d.sessions, d.reclaimed), (0, true));
    drop(store);
    for f in [path.clone(), path.with_extension("sqlite-wal")] {
        assert!(!file_contains(&f, b"GONE42"), "{}", f.display());
    }
    let mut store = Store::open(&path).unwrap();
    assert!(matches!(
        store.delete_patient("GONE42"),
        Err(cdpr_store::StoreError::NoPatient(_))
    ));
}

/// Issue 33: a store moved or replaced while open is noticed.
#[test]
fn a_store_moved_while_open_is_noticed() {
    let dir = scratch("moved");
    let path = dir.join("s.sqlite");
    let store = Store::open(&path).unwrap();
    assert!(store.still_at_path());
    std::fs::rename(&path, dir.join("elsewhere.sqlite")).unwrap();
    assert!(!store.still_at_path());
    drop(Store::open(&path).unwrap());
    assert!(
        !store.still_at_path(),
        "another file at the path is not the one opened"
    );
}
