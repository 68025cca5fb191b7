//! The benchmark of assistance laws: its index and crossing, every law through a whole
//! supervised run, and the paper's claim in one number.

use cdpr_sim::benchmark::{
    BenchSubject, BenchmarkPlan, BenchmarkRow, Crossing, NeedStats, as_needed_index,
    common_abilities, crossover, ideal_index, ideal_rows, run_benchmark, summaries,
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
        within_limit: Some(true),
        need: NeedStats::unmeasured(),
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
        base: None,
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
        base: None,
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

fn able_plan(
    laws: Vec<ControlLaw>,
    abilities: Vec<f64>,
    seeds: Vec<u64>,
    cycles: u32,
) -> BenchmarkPlan {
    BenchmarkPlan {
        laws,
        subjects: vec![BenchSubject::Able],
        abilities,
        seeds,
        cycles,
        base: None,
    }
}

/// The old index pays for under-assistance: the exact-deficit assistant scores 0.889 on it
/// (below aan's 0.98), while on need-matching it is best by construction (1) and every law
/// is below it.
#[test]
fn the_ideal_assistant_is_best_on_need_matching_and_the_old_index_is_not() {
    let plan = able_plan(
        vec![ControlLaw::Aan, ControlLaw::Pd],
        vec![0.1, 0.9],
        Vec::new(),
        2,
    );
    let ideal = ideal_rows(&plan).unwrap();
    for r in &ideal {
        assert!((r.need.need_matching - 1.0).abs() < 1e-12, "{r:?}");
        assert!((r.need.need_ratio - 1.0).abs() < 1e-12, "{r:?}");
    }
    // the deficit is (1 - a) W_d: A(0.1) = 9 A(0.9) (9.52 and 1.06 N s phase-averaged on
    // sim2's gait), the old index 1 - 1/9 = 0.889
    let index = ideal_index(&ideal).unwrap();
    assert!((index - 8.0 / 9.0).abs() < 1e-9, "{index}");
    assert!(
        (ideal[0].need.phase_assistance_n_s - 9.52).abs() < 0.01,
        "{:?}",
        ideal[0]
    );
    let rows = run_benchmark(&plan, &|| {}).unwrap();
    let s = summaries(&rows, &plan.laws);
    let aan = s.iter().find(|l| l.law == ControlLaw::Aan).unwrap();
    assert!(aan.as_needed_index.unwrap() > index, "{aan:?}");
    for r in &rows {
        assert!(r.need.need_matching < 1.0 - 1e-3, "{r:?}");
    }
}

/// Zero-mean camera noise is not assistance: it raises PD's last-cycle assistance (|tau0|
/// integrated) by more than 10 % at ability 0.5, its phase-averaged assistance and its
/// need-matching by under 1 %.
#[test]
fn noise_is_not_assistance() {
    let quiet = run_benchmark(
        &able_plan(vec![ControlLaw::Pd], vec![0.5], Vec::new(), 5),
        &|| {},
    )
    .unwrap()
    .remove(0);
    let noisy = run_benchmark(
        &able_plan(vec![ControlLaw::Pd], vec![0.5], vec![1], 5),
        &|| {},
    )
    .unwrap()
    .remove(0);
    assert!(
        noisy.assistance_n_s > 1.1 * quiet.assistance_n_s,
        "{noisy:?} {quiet:?}"
    );
    let change = |a: f64, b: f64| ((a - b) / b).abs();
    let (n, q) = (noisy.need, quiet.need);
    assert!(
        change(n.phase_assistance_n_s, q.phase_assistance_n_s) < 0.01,
        "{n:?} {q:?}"
    );
    assert!(
        change(n.need_matching, q.need_matching) < 0.01,
        "{n:?} {q:?}"
    );
}

/// Means are over the same abilities for every law: a law that fails at ability 0 takes
/// that ability out of every law's means, and its failure is named.
#[test]
fn means_are_over_the_abilities_every_law_ran() {
    let mut rows = vec![
        row(ControlLaw::Pd, 0.0, 100.0, 8.0),
        row(ControlLaw::Pd, 0.5, 50.0, 4.0),
        row(ControlLaw::Aan, 0.0, 130.0, 8.0),
        row(ControlLaw::Aan, 0.5, 30.0, 6.0),
    ];
    rows[0].failed = Some("supervisor holding (tracking_error)".into());
    let s = summaries(&rows, &[ControlLaw::Aan, ControlLaw::Pd]);
    assert_eq!(
        common_abilities(&rows, &[ControlLaw::Aan, ControlLaw::Pd]),
        vec![0.5]
    );
    assert_eq!(
        s[0].effort_n_s, 30.0,
        "aan's mean leaves out the ability pd failed at"
    );
    assert_eq!(s[1].effort_n_s, 50.0);
    assert_eq!(s[1].failed_at, vec![0.0]);
    assert!(s[0].failed_at.is_empty());
    assert_eq!(s[0].common_abilities, 1);
}

/// The resisting subject is carried by gains, not by the bound: PD with 3x `K_p` and 2x
/// `K_d` carries it through the supervised run as the bounded AAN law does (docs/laws.md:
/// 0.232 against 0.242 m RMS error); with the paper's gains PD is held.
#[test]
fn pd_with_higher_gains_carries_the_resisting_subject() {
    use cdpr_sim::benchmark::{row, scenario};
    let run = |law: ControlLaw, scale: Option<(f64, f64)>| {
        let mut s = scenario(law, &BenchSubject::Resisting, f64::NAN, None, 5).unwrap();
        if let Some((p, d)) = scale {
            s.controller.config.kp *= p;
            s.controller.config.kd *= d;
        }
        row(&s, cdpr_sim::run(&s, &Default::default(), &mut ()))
    };
    let pd = run(ControlLaw::Pd, None);
    assert!(pd.failed.is_some(), "{pd:?}");
    let strong = run(ControlLaw::Pd, Some((3.0, 2.0)));
    let aan = run(ControlLaw::Aan, None);
    assert_eq!(strong.failed, None, "{strong:?}");
    assert_eq!(aan.failed, None, "{aan:?}");
    assert!(
        strong.rms_error_m < aan.rms_error_m,
        "{} {}",
        strong.rms_error_m,
        aan.rms_error_m
    );
    assert!(
        (strong.rms_error_m - 0.232).abs() < 0.005,
        "{}",
        strong.rms_error_m
    );
}
