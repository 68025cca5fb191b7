//! `--out` replaces only what this program made (issue 22): a user's file in the folder,
//! a regular file, the working folder and any folder holding it are refused before any
//! work, with one sentence, in every command that writes a folder.

use super::{cdpr, scratch};
use std::path::Path;
use std::process::Command;

/// Every command that writes a folder, with a cheap argument list ending in `--out`.
pub(super) fn writers(robot: &str) -> Vec<Vec<String>> {
    let v = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    vec![
        v(&[
            "simulate",
            "sim1",
            "--summary-only",
            "--cycles",
            "1",
            "--out",
        ]),
        v(&[
            "sweep",
            "sim1",
            "--param",
            "subject.ability=0:1:2",
            "--cycles",
            "1",
            "--out",
        ]),
        v(&[
            "robustness",
            "sim1",
            "--trials",
            "0",
            "--cycles",
            "1",
            "--out",
        ]),
        v(&["workspace", "--resolution", "10", "--out"]),
        v(&["reproduce", "--out"]),
        v(&["serve", "sim1", "--robot", robot, "--wait", "0.2", "--out"]),
    ]
}

fn run_in(cwd: &Path, args: &[String]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_cdpr-aan"))
        .args(args)
        .current_dir(cwd)
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap()
}

/// The entries of `dir`, sorted.
fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// `mkdir d; echo x > d/thesis.txt; cdpr-aan CMD --out d` keeps thesis.txt and refuses
/// with one sentence naming it, in every command; nothing is made beside it.
#[test]
fn a_folder_holding_a_users_file_is_refused_and_kept() {
    let dir = scratch("out-user-file");
    let d = dir.join("d");
    std::fs::create_dir(&d).unwrap();
    std::fs::write(d.join("thesis.txt"), "x\n").unwrap();
    for mut args in writers("127.0.0.1:9") {
        args.push("d".into());
        let o = run_in(&dir, &args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains("thesis.txt") && err.contains("did not make") && err.lines().count() == 1,
            "{args:?}: {err}"
        );
        assert_eq!(
            std::fs::read_to_string(d.join("thesis.txt")).unwrap(),
            "x\n"
        );
        assert_eq!(entries(&d), vec!["thesis.txt"], "{args:?}");
        assert_eq!(entries(&dir), vec!["d"], "{args:?}: something made beside");
    }
}

/// `--out` onto a regular file is refused before any work: the file is unchanged and not
/// hidden, and nothing is made beside it.
#[test]
fn a_regular_file_as_out_is_refused_and_unchanged() {
    let dir = scratch("out-file");
    std::fs::write(dir.join("notes"), "mine\n").unwrap();
    for mut args in writers("127.0.0.1:9") {
        args.push("notes".into());
        let o = run_in(&dir, &args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains("is an existing file"), "{args:?}: {err}");
        assert_eq!(
            std::fs::read_to_string(dir.join("notes")).unwrap(),
            "mine\n"
        );
        assert_eq!(entries(&dir), vec!["notes"], "{args:?}");
    }
}

/// `--out .`, `--out ../<cwd>` and `--out ..` are refused up front (they would replace the
/// folder one stands in); the working folder keeps what it had.
#[test]
fn the_working_folder_and_its_parents_are_refused() {
    let dir = scratch("out-cwd");
    let here = dir.join("here");
    std::fs::create_dir(&here).unwrap();
    std::fs::write(here.join("keep.txt"), "k").unwrap();
    let name = format!("../{}", "here");
    for out in [".", name.as_str(), ".."] {
        for mut args in writers("127.0.0.1:9") {
            args.push(out.into());
            let o = run_in(&here, &args);
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
            assert!(
                err.contains("the folder you are in") || err.contains("did not make"),
                "{args:?}: {err}"
            );
            assert_eq!(entries(&here), vec!["keep.txt"], "{args:?}");
        }
    }
}

/// An empty folder and a folder this program made are replaced (the rule refuses only
/// what is not ours).
#[test]
fn an_empty_folder_and_our_own_folder_are_replaced() {
    let dir = scratch("out-ours");
    let d = dir.join("d");
    std::fs::create_dir(&d).unwrap();
    let args = [
        "simulate",
        "sim1",
        "--summary-only",
        "--cycles",
        "1",
        "--out",
        d.to_str().unwrap(),
    ];
    for _ in 0..2 {
        let o = cdpr(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(d.join("manifest.json").is_file());
    }
    assert_eq!(entries(&dir), vec!["d"]);
}

/// `view --html` onto a file it did not write is refused; onto its own page it replaces it.
#[test]
fn view_html_replaces_only_its_own_page() {
    let dir = scratch("out-html");
    let run = dir.join("run");
    let o = cdpr(&[
        "simulate",
        "sim1",
        "--cycles",
        "1",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let page = dir.join("page.html");
    std::fs::write(&page, "<p>my notes</p>").unwrap();
    let o = cdpr(&[
        "view",
        run.to_str().unwrap(),
        "--html",
        page.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not written by this program"));
    assert_eq!(std::fs::read_to_string(&page).unwrap(), "<p>my notes</p>");
    std::fs::remove_file(&page).unwrap();
    for _ in 0..2 {
        let o = cdpr(&[
            "view",
            run.to_str().unwrap(),
            "--html",
            page.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
}
