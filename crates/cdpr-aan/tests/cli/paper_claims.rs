//! report.md of `reproduce`: every claim of the paper has a row with a measured number and
//! a verdict, and the report's links work from a folder outside the repository.

use super::{cdpr, scratch};

/// The rows of the claims beyond Figs. 5-16: Table 1 and the network, Remarks 1, 2 (in
/// sim1), 4 and 5, sim1 cycle by cycle and Fig. 15's ratio cycle by cycle; each row's
/// measurement has numbers and its verdict says holds or not.
#[test]
fn report_has_a_row_for_every_claim_of_the_paper() {
    let dir = scratch("paper-claims");
    let out = dir.join("paper");
    let o = cdpr(&["reproduce", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    let row = |start: &str| -> Vec<String> {
        let line = report
            .lines()
            .find(|l| l.starts_with(start))
            .unwrap_or_else(|| panic!("no row `{start}` in report.md"));
        line.trim_matches('|')
            .split(" | ")
            .map(|c| c.trim().to_string())
            .collect()
    };
    for start in [
        "| Table 1 and the network's setup",
        "| Remark 1:",
        "| Remark 2 in sim1:",
        "| Remark 4:",
        "| Remark 5: the controller (9), (10) gives an a priori bounded command",
        "| sim1 cycle by cycle:",
        "| Fig. 15 cycle by cycle:",
    ] {
        let cells = row(start);
        assert_eq!(cells.len(), 4, "{start}: {cells:?}");
        assert!(
            cells[2].chars().any(|c| c.is_ascii_digit()),
            "{start}: no number measured: {}",
            cells[2]
        );
        let verdict = &cells[3];
        assert!(
            ["holds", "does not hold", "direction holds", "bounded, but"]
                .iter()
                .any(|v| verdict.starts_with(v)),
            "{start}: no verdict: {verdict}"
        );
    }
    // the numbers, measured here (a change of the runs or of the checks shows here)
    for (start, says) in [
        (
            "| Table 1 and the network's setup",
            "holds: all 9 entries of Table 1 and the network's L, p and mu equal the paper's in every run",
        ),
        ("| Table 1 and the network's setup", "L (neurons) = 9"),
        ("| Remark 1:", "44.99 N/m at the dead-zone edge e = 0.05 m"),
        ("| Remark 1:", "374.6 N/m at its peak"),
        ("| Remark 1:", "9.909 N/m at e = 0.30 m"),
        ("| Remark 1:", "varies by a factor 8.33 (> 2)"),
        (
            "| Remark 1:",
            "does not hold: between the dead zone and saturation",
        ),
        (
            "| Remark 4:",
            "rho_1 = min(lambda_min(K_p), lambda_min(M)/4, lambda_min(Gamma^-1)/4) = 0.0125",
        ),
        (
            "| Remark 4:",
            "is right (to 0.000000001) only read as 10^sqrt(...) with log10",
        ),
        (
            "| Remark 5: the controller (9), (10)",
            "(576.4, 576.4, 377.6) N, N, N m",
        ),
        (
            "| Remark 5: the controller (9), (10)",
            "Proj never acted (43.73 < 143)",
        ),
        (
            "| sim1 cycle by cycle:",
            "inside the 0.05 m tunnel from cycle 16 of 20 on",
        ),
        (
            "| Fig. 15 cycle by cycle:",
            "ratio 1.09 in cycle 1, 2.67 in cycle 2, 8.46 in cycle 3, 9.42 in cycle 4, 9.45 in cycle 5; 1.35 over the whole run",
        ),
        (
            "| Fig. 15 cycle by cycle:",
            "mean \\|tau0\\| PD 1.086 N, AAN 0.1149 N",
        ),
        (
            "| Remark 4:",
            "above 0.63 (natural log, n = 3 in alpha_2), 1.19 (log10, n = 3), 1.08 (natural log, n = 7, the size of h) and 2.07 (log10, n = 7)",
        ),
        (
            "| Remark 5: the controller (9), (10)",
            "0.0%, at best 25.6% of the box held",
        ),
        (
            "| sim1 cycle by cycle:",
            "RMS e_p cycle by cycle 0.1564 / 0.2127",
        ),
        (
            "| Remark 2 in sim1:",
            "0 cm: 0.0294 m, 1 cm: 0.0293 m, 2 cm: 0.0293 m, 3 cm: 0.0292 m, 4 cm: 0.0292 m",
        ),
    ] {
        let line = report.lines().find(|l| l.starts_with(start)).unwrap();
        assert!(line.contains(says), "`{says}` not in {line}");
    }
    assert!(out.join("remark1_stiffness.png").is_file());
    assert!(report.contains("](remark1_stiffness.png)"));
    // a folder outside the repository: the docs are named, never reached by climbing out
    assert!(report.contains("docs/scenarios.md"), "{report}");
    assert!(
        !report.contains("](../"),
        "a link climbs out of {}",
        out.display()
    );
    // a failed point's sentence is rounded (the PD law with a passive limb is held)
    let csv = std::fs::read_to_string(out.join("ability_sweep.csv")).unwrap();
    let failed = csv.lines().find(|l| l.starts_with("0,pd,failed,")).unwrap();
    assert!(
        failed.contains("the body stayed within 0.01708 m"),
        "{failed}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
