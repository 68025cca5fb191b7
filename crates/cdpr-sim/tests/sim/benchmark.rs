//! The benchmark of assistance laws: its index and crossing, every law through a whole
//! supervised run, and the paper's claim in one number.

use cdpr_sim::benchmark::{
    BenchSubject, BenchmarkPlan, BenchmarkRow, Crossing, as_needed_index, crossover, run_benchmark,
    summaries,
};
use cdpr_sim::cdpr_core::controller::ControlLaw;

fn row(law: ControlLaw, ability: f64, effort: f64, assistance: f64) -> BenchmarkRow {
    BenchmarkRow {
        law,
        subject: "able".into(),
        ability,
        seed: None,
        failed: None,
        effort_n_s: effort,
        assistance_n_s: assistance,
        first_assistance_n_s: assistance,
        rms_error_m: 0.01,
        max_error_m: 0.02,
        cycles_to_converge: Some(1),
        chatter: false,
        trip: None,
    }
}

/// The index is `1 - A(0.9) / A(0.1)` and the crossing interpolates where the effort
/// difference to PD changes sign: a law that halves its assistance scores 0.5; one that
/// spends 10 N s more than PD at 0.1 and 10 N s less at 0.5 crosses at 0.3.
#[test]
fn index_and_crossing_follow_their_definitions() {
    let rows = vec![
        row(ControlLaw::Pd, 0.1, 100.0, 8.0),
        row(ControlLaw::Pd, 0.5, 50.0, 4.0),
        row(ControlLaw::Pd, 0.9, 10.0, 2.0),
        row(ControlLaw::Aan, 0.1, 110.0, 8.0),
        row(ControlLaw::Aan, 0.5, 40.0, 6.0),
        row(ControlLaw::Aan, 0.9, 5.0, 4.0),
    ];
    assert_eq!(as_needed_index(&rows, ControlLaw::Aan), Some(0.5));
    assert_eq!(as_needed_index(&rows, ControlLaw::Pd), Some(0.75));
    match crossover(&rows, ControlLaw::Aan) {
        Crossing::Below(a) => assert!((a - 0.3).abs() < 1e-12, "{a}"),
        other => panic!("{other:?}"),
    }
    assert_eq!(crossover(&rows, ControlLaw::Pd), Crossing::Reference);
    // the other way round: less than PD at 0.1, more from 0.5 on
    let mut other = rows.clone();
    other[3].effort_n_s = 90.0;
    other[4].effort_n_s = 60.0;
    other[5].effort_n_s = 20.0;
    match crossover(&other, ControlLaw::Aan) {
        Crossing::Above(a) => assert!((a - (0.1 + 0.4 * 10.0 / 20.0)).abs() < 1e-12, "{a}"),
        c => panic!("{c:?}"),
    }
    // a failed run does not count: without a run at 0.9 there is no index
    let mut failed = rows.clone();
    failed[5].failed = Some("supervisor holding".into());
    assert_eq!(as_needed_index(&failed, ControlLaw::Aan), None);
}

/// Every law runs the benchmark's whole supervised scenario, and the paper's claim holds
/// in one number: the bounded AAN law's as-needed index is above the PD law's (measured
/// with 5 cycles: 0.984 against 0.941, docs/laws.md).
#[test]
fn every_law_runs_and_aan_assists_more_as_needed_than_pd() {
    let plan = BenchmarkPlan {
        laws: ControlLaw::ALL.to_vec(),
        subjects: vec![BenchSubject::Able],
        abilities: vec![0.1, 0.9],
        seeds: Vec::new(),
        cycles: 2,
    };
    let rows = run_benchmark(&plan, &|| {}).unwrap();
    assert_eq!(rows.len(), 2 * ControlLaw::ALL.len());
    for r in &rows {
        assert_eq!(r.failed, None, "{} at {}", r.law, r.ability);
        assert!(r.effort_n_s.is_finite() && r.effort_n_s > 0.0, "{r:?}");
    }
    let s = summaries(&rows, &plan.laws);
    let index = |law| {
        s.iter()
            .find(|l| l.law == law)
            .unwrap()
            .as_needed_index
            .unwrap()
    };
    assert!(
        index(ControlLaw::Aan) > index(ControlLaw::Pd),
        "aan {} pd {}",
        index(ControlLaw::Aan),
        index(ControlLaw::Pd)
    );
}

/// The other subjects: the resisting one runs once per law (no ability), the recorded
/// wrench at each ability; the summaries, the index and the crossing stay the able
/// subject's (the same numbers with or without the other subjects' rows).
#[test]
fn resisting_and_recorded_subjects_run_beside_the_able_one() {
    let recording = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples/recorded-subject.csv");
    let laws = vec![ControlLaw::Aan, ControlLaw::Pd];
    let mut plan = BenchmarkPlan {
        laws: laws.clone(),
        subjects: vec![
            BenchSubject::Able,
            BenchSubject::Resisting,
            BenchSubject::Recorded(recording),
        ],
        abilities: vec![0.1, 0.9],
        seeds: Vec::new(),
        cycles: 1,
    };
    assert_eq!(cdpr_sim::benchmark::run_count(&plan), 2 * (2 + 1 + 2));
    let rows = run_benchmark(&plan, &|| {}).unwrap();
    assert_eq!(rows.len(), 10);
    let of = |who: &str| rows.iter().filter(|r| r.subject == who).count();
    assert_eq!((of("able"), of("resisting"), of("recorded")), (4, 2, 4));
    for r in &rows {
        // a run held by the supervisor is a result of the benchmark, not an error of it
        // (PD from zero weights against the resisting subject leaves the workspace and is
        // held); the bounded AAN law runs every subject
        if r.law == ControlLaw::Aan || r.subject != "resisting" {
            assert_eq!(r.failed, None, "{} {} at {}", r.law, r.subject, r.ability);
        }
        assert_eq!(r.ability.is_nan(), r.subject == "resisting", "{r:?}");
        assert!(r.effort_n_s.is_finite() && r.effort_n_s > 0.0, "{r:?}");
    }
    // a recorded wrench is not the able model: the runs differ
    let able = rows.iter().find(|r| r.subject == "able").unwrap();
    let recorded = rows.iter().find(|r| r.subject == "recorded").unwrap();
    assert_ne!(able.effort_n_s, recorded.effort_n_s);
    plan.subjects.truncate(1);
    let alone: Vec<BenchmarkRow> = rows
        .iter()
        .filter(|r| r.subject == "able")
        .cloned()
        .collect();
    assert_eq!(summaries(&rows, &laws), summaries(&alone, &laws));
}
