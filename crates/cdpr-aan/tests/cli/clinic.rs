//! `cdpr-aan clinic` (issue 33): a store of 3 patients and 12 sessions served read only on
//! 127.0.0.1 by the view's server: the page, `/patients.json`, `/patient/ID.json`, a
//! foreign Host refused, nothing but GET, and the store's bytes unchanged.

use super::scratch;
use super::sessions::{ok, scenario, simulate};
use std::io::{BufRead, Read, Write};
use std::path::Path;
use std::process::{Child, Command, Stdio};

/// A running `clinic`, stopped when dropped.
struct Clinic {
    child: Child,
    addr: String,
}

impl Clinic {
    fn start(db: &Path) -> Self {
        let mut child = Command::new(env!("CARGO_BIN_EXE_cdpr-aan"))
            .args(["clinic", "--port", "0", "--db"])
            .arg(db)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut line = String::new();
        std::io::BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let addr = line
            .split("http://")
            .nth(1)
            .and_then(|r| r.split('/').next())
            .unwrap_or_else(|| panic!("unexpected first line {line:?}"))
            .to_string();
        Self { child, addr }
    }

    /// One request; the status code and the body.
    fn request(&self, method: &str, path: &str, host: &str) -> (u16, String) {
        let mut tcp = std::net::TcpStream::connect(&self.addr).unwrap();
        tcp.set_read_timeout(Some(std::time::Duration::from_secs(20)))
            .unwrap();
        write!(
            tcp,
            "{method} {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n"
        )
        .unwrap();
        let mut text = String::new();
        tcp.read_to_string(&mut text).unwrap();
        let code = text
            .split_whitespace()
            .nth(1)
            .and_then(|c| c.parse().ok())
            .unwrap_or(0);
        let body = text
            .split_once("\r\n\r\n")
            .map_or("", |(_, b)| b)
            .to_string();
        (code, body)
    }

    fn get(&self, path: &str) -> (u16, String) {
        let host = self.addr.clone();
        self.request("GET", path, &host)
    }
}

impl Drop for Clinic {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[test]
fn clinic_serves_three_patients_and_twelve_sessions_read_only() {
    let dir = scratch("clinic");
    let db = dir.join("s.sqlite");
    let sc = scenario(&dir, "short", 0.5, "aan", "");
    for p in ["P31", "P32", "P33"] {
        ok(&db, &["patients", "add", p]);
        for (k, d) in ["2026-01-05", "2026-01-07", "2026-01-09", "2026-01-12"]
            .iter()
            .enumerate()
        {
            simulate(&db, &sc, p, d, &dir.join(format!("{p}-{k}")), k > 0);
        }
    }
    ok(
        &db,
        &[
            "patients",
            "limits",
            "P31",
            "--assistance-cap",
            "20",
            "--by",
            "PT",
        ],
    );
    let before = std::fs::read(&db).unwrap();
    let clinic = Clinic::start(&db);
    let (code, page) = clinic.get("/");
    assert_eq!(code, 200);
    assert!(page.contains("<h1>Patients</h1>"), "{page}");
    let (code, list) = clinic.get("/patients.json");
    assert_eq!(code, 200, "{list}");
    let list: serde_json::Value = serde_json::from_str(&list).unwrap();
    let ids: Vec<&str> = list["patients"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["id"].as_str().unwrap())
        .collect();
    assert_eq!(ids, ["P31", "P32", "P33"]);
    let mut total = 0;
    for id in ids {
        let (code, one) = clinic.get(&format!("/patient/{id}.json"));
        assert_eq!(code, 200, "{one}");
        let one: serde_json::Value = serde_json::from_str(&one).unwrap();
        let sessions = one["sessions"].as_array().unwrap();
        let numbers: Vec<u64> = sessions
            .iter()
            .map(|s| s["number"].as_u64().unwrap())
            .collect();
        assert_eq!(numbers, [1, 2, 3, 4], "{id}");
        for s in sessions {
            assert!(s["assistance_n_s"].as_f64().is_some() && s["folder"].is_string());
        }
        total += sessions.len();
    }
    assert_eq!(total, 12);
    let (code, one) = clinic.get("/patient/P31.json");
    assert_eq!(code, 200);
    assert!(one.contains("assistance cap 20 N"), "{one}");
    assert_eq!(clinic.get("/patient/P99.json").0, 404);
    assert_eq!(clinic.get("/patient/..%2Fx.json").0, 404);
    // a foreign Host (DNS rebinding) is refused, and so is anything but GET
    assert_eq!(
        clinic.request("GET", "/patients.json", "evil.example:80").0,
        403
    );
    let host = clinic.addr.clone();
    assert_eq!(clinic.request("DELETE", "/patient/P31.json", &host).0, 405);
    drop(clinic);
    assert_eq!(
        std::fs::read(&db).unwrap(),
        before,
        "the clinic wrote the store"
    );
    // a bad store is one sentence before serving
    let o = Command::new(env!("CARGO_BIN_EXE_cdpr-aan"))
        .args(["clinic", "--port", "0", "--db", ":memory:"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("in-memory database"));
}
