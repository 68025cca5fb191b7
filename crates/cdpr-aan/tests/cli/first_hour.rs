//! What a new lab meets in its first hour: a sweep's table shows the metric it minimised and
//! its heat maps grey the points that break a constraint; seeds share their warnings and
//! are summarised across; `scenario show` lists every key; grids keep their ends exactly;
//! a study folder's page shows rounded numbers.

use super::{cdpr, scratch, view_server};

/// `sweep --minimize X` shows X in its table, and its heat maps grey the cells that break
/// `--subject-to`, with a legend.
#[test]
fn sweep_shows_the_minimised_metric_and_greys_what_breaks_a_constraint() {
    let dir = scratch("sweep-minimised");
    let out = dir.join("sweep");
    let o = cdpr(&[
        "sweep",
        "sim2",
        "--param",
        "subject.ability=0.2:1:2",
        "--scale",
        "controller.kp=0.5:2:2",
        "--cycles",
        "1",
        "--minimize",
        "nn_effort_integral",
        "--subject-to",
        "rms_position_error_m<=0.05",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let header = stdout.lines().next().unwrap();
    assert!(header.contains("nn_effort_integral"), "{stdout}");
    let smallest = stdout.lines().find(|l| l.starts_with("smallest")).unwrap();
    // the ranked value is the row's first number
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let col = csv
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == "nn_effort_integral")
        .unwrap();
    let least = csv
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').nth(col)?.parse::<f64>().ok())
        .fold(f64::INFINITY, f64::min);
    let shown: f64 = smallest.split_whitespace().nth(2).unwrap().parse().unwrap();
    // to 4 significant digits
    assert!(
        (shown - least).abs() <= 5e-4 * least.abs(),
        "{smallest} vs {least}"
    );
    assert!(stdout.contains("best point: "), "{stdout}");
    let svg = std::fs::read_to_string(out.join("rms_position_error_m.svg")).unwrap();
    assert!(
        svg.contains("grey: breaks --subject-to rms_position_error_m &lt;= 0.05")
            || svg.contains("grey: breaks --subject-to rms_position_error_m <= 0.05"),
        "no legend"
    );
    assert!(
        svg.contains("#D7D7D7") || svg.contains("#d7d7d7"),
        "no grey cell"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--seeds A:B --summary-only` prints one line per distinct warning (how many seeds, which)
/// and a summary across the seeds, which it also writes.
#[test]
fn seeds_share_their_warnings_and_are_summarised_across() {
    let dir = scratch("seeds-summary");
    let scenario = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/sim1-noisy.toml"
    );
    let o = cdpr(&[
        "simulate",
        scenario,
        "--seeds",
        "1:20",
        "--summary-only",
        "--cycles",
        "2",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (stdout, stderr) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    let warnings: Vec<&str> = stderr
        .lines()
        .filter(|l| l.starts_with("warning"))
        .collect();
    assert!(warnings.len() <= 2, "{stderr}");
    let mut seen = std::collections::BTreeSet::new();
    for w in &warnings {
        assert!(w.contains(" of 20 seeds ("), "{w}");
        assert!(seen.insert(w.split("): ").nth(1).unwrap_or(w)), "{stderr}");
    }
    assert!(stdout.contains("sim1-noisy across 20 seeds"), "{stdout}");
    let file = dir.join("sim1-noisy-seeds-summary.csv");
    let csv = std::fs::read_to_string(&file).unwrap();
    assert!(csv.starts_with("metric,mean,std,min,max,seeds\n"), "{csv}");
    let rms = csv
        .lines()
        .find(|l| l.starts_with("rms_position_error_m,"))
        .unwrap();
    let v: Vec<f64> = rms.split(',').skip(1).map(|x| x.parse().unwrap()).collect();
    // mean within [min, max], a spread, 20 seeds
    assert!(
        v[2] <= v[0] && v[0] <= v[3] && v[1] > 0.0 && v[4] == 20.0,
        "{rms}"
    );
    // at most a line per seed's folder, not a line per seed in the terminal
    assert!(stdout.lines().count() < 20, "{stdout}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `scenario show` lists every key a scenario file accepts: each section's keys as the
/// file's own error for an unknown key names them.
#[test]
fn scenario_show_lists_every_key_the_file_accepts() {
    let o = cdpr(&["scenario", "show", "sim1"]);
    assert!(o.status.success());
    let shown = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(shown.contains("[actuators]"), "{shown}");
    assert!(shown.contains("true_robot"), "{shown}");
    let dir = scratch("scenario-keys");
    let sections: Vec<String> = shown
        .lines()
        .map(|l| l.trim_start_matches('#').trim())
        .filter(|l| l.starts_with('[') && l.ends_with(']') && !l.contains(' '))
        .map(|l| l.trim_matches(|c| c == '[' || c == ']').to_string())
        .collect();
    assert!(sections.len() >= 10, "{sections:?}");
    let key_listed = |section: &str, key: &str| {
        let mut inside = section.is_empty();
        shown.lines().any(|l| {
            let t = l.trim_start_matches('#').trim();
            if t.starts_with("--- every key") {
                // the listing starts again at the top level
                inside = section.is_empty();
                return false;
            }
            if t.starts_with('[') && t.ends_with(']') && !t.contains(' ') {
                inside = t == format!("[{section}]");
                return false;
            }
            inside && t.split_once('=').is_some_and(|(k, _)| k.trim() == key)
        })
    };
    for section in std::iter::once(String::new()).chain(sections) {
        let file = dir.join("probe.toml");
        let header = if section.is_empty() {
            String::new()
        } else {
            format!("[{section}]\n")
        };
        std::fs::write(&file, format!("{header}not_a_key_at_all = 1\n")).unwrap();
        let o = cdpr(&["scenario", "show", file.to_str().unwrap()]);
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        let expected = err.split_once("expected").map_or("", |(_, e)| e);
        let keys: Vec<&str> = expected.split('`').skip(1).step_by(2).collect();
        assert!(!keys.is_empty(), "[{section}]: {err}");
        for key in keys {
            // a section (of the top level, or a law's within [controller]) is listed as
            // its header
            let header = if section.is_empty() {
                format!("[{key}]")
            } else {
                format!("[{section}.{key}]")
            };
            let is_section = shown.contains(&header);
            assert!(
                is_section || key_listed(&section, key),
                "`{key}` of [{section}] missing from scenario show"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--phi-range -0.7,0.2` samples 0.2 exactly, and its titles read 0.2.
#[test]
fn workspace_phi_range_includes_its_end_exactly() {
    let dir = scratch("workspace-ends");
    let out = dir.join("ws");
    let o = cdpr(&[
        "workspace",
        "--phi-range",
        "-0.7,0.2",
        "--resolution",
        "8",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("workspace.json")).unwrap())
            .unwrap();
    let phis = json["phis_rad"].as_array().unwrap();
    assert_eq!(phis.first().unwrap().as_f64(), Some(-0.7));
    assert_eq!(phis.last().unwrap().as_f64(), Some(0.2));
    let svg = std::fs::read_to_string(out.join("closure.svg")).unwrap();
    assert!(svg.contains("phi in [-0.7, 0.2] rad"), "title");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A study folder's page (a sweep's table) shows numbers to 4 significant digits, not the
/// 17 of the CSV, unless a column needs more to keep its values apart; whole numbers and
/// text stay as written.
#[test]
fn view_of_a_study_folder_rounds_its_numbers() {
    let dir = scratch("view-rounded");
    let out = dir.join("sweep");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(
        out.join("sweep.csv"),
        "subject.ability,law,status,effort_integral,cycles_to_converge\n\
         0.5,aan,ok,176.58000000000473,3\n\
         0.50001,aan,ok,0.000012345678,12345\n\
         0.6,pd,failed: held,0.1,\n",
    )
    .unwrap();
    let html = dir.join("sweep.html");
    let o = cdpr(&[
        "view",
        out.to_str().unwrap(),
        "--html",
        html.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let data = view_server::embedded(&html);
    let rows: Vec<Vec<&str>> = data["index"]["table"]["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|c| c.as_str().unwrap())
                .collect()
        })
        .collect();
    assert_eq!(
        rows,
        [
            ["0.5", "aan", "ok", "176.6", "3"],
            ["0.50001", "aan", "ok", "0.00001235", "12345"],
            ["0.6", "pd", "failed: held", "0.1", ""],
        ]
    );
    let _ = std::fs::remove_dir_all(&dir);
}
