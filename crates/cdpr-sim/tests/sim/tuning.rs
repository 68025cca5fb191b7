//! Fair tuning: one deterministic optimiser over every law's declared ranges, independent
//! of the law's starting values, its tuned need-matching robust to camera noise.

use cdpr_sim::Scenario;
use cdpr_sim::benchmark::{
    BenchSubject, BenchmarkPlan, Tuning, minimise, summaries, tune_benchmark, tune_cell, unscale,
};
use cdpr_sim::cdpr_core::controller::ControlLaw;
use cdpr_sim::cdpr_core::controller::laws::free;

/// The optimiser spends at most its budget, is deterministic, and finds the minimum of a
/// smooth bowl off the grid to within its last step.
#[test]
fn the_optimiser_keeps_its_budget_and_finds_a_bowls_minimum() {
    let bowl = |u: &[f64]| (0, (u[0] - 0.37).powi(2) + (u[1] - 0.81).powi(2));
    let (x, fx, runs) = minimise(2, 40, bowl);
    assert!(runs <= 40, "{runs}");
    assert!(
        (x[0] - 0.37).abs() < 0.02 && (x[1] - 0.81).abs() < 0.02,
        "{x:?} {fx:?}"
    );
    assert_eq!(minimise(2, 40, bowl), (x.clone(), fx, runs));
    // a feasible point beats any infeasible one, whatever their values
    let (x, _, _) = minimise(
        1,
        10,
        |u: &[f64]| {
            if u[0] > 0.9 { (0, 100.0) } else { (1, u[0]) }
        },
    );
    assert!(x[0] > 0.9, "{x:?}");
    // log-scaled: the middle of 1e-5..1 is 3.2e-3
    let p = free("controller.rho", 1e-5, 1.0, true);
    assert!((unscale(&p, 0.5) - 10f64.powf(-2.5)).abs() < 1e-12);
    assert_eq!(unscale(&free("k", 0.0, 20.0, false), 0.25), 5.0);
}

/// The scenario path_tunnel starts from, with its free settings at `width`, `support` and
/// `weight_support`.
fn start(width: f64, support: f64, weight_support: f64) -> Scenario {
    Scenario::resolve("sim2")
        .unwrap()
        .with_values(&[
            (
                "controller.path_tunnel.width".into(),
                toml::Value::Float(width),
            ),
            (
                "controller.path_tunnel.support".into(),
                toml::Value::Float(support),
            ),
            (
                "controller.weight_support".into(),
                toml::Value::Float(weight_support),
            ),
        ])
        .unwrap()
}

/// A law's starting values do not change its tuned result: path_tunnel tuned from its
/// source's values and from others far off gives the same settings and need-matching.
#[test]
fn tuning_does_not_depend_on_the_starting_values() {
    let tuning = Tuning {
        budget: 6,
        ..Tuning::default()
    };
    let tune = |base: &Scenario| {
        tune_cell(
            base,
            ControlLaw::PathTunnel,
            &BenchSubject::Able,
            0.5,
            1,
            &tuning,
            &|| {},
        )
        .unwrap()
    };
    let a = tune(&start(0.05, 0.0, 0.0));
    let b = tune(&start(0.007, 18.0, 0.9));
    assert_eq!(a.values, b.values);
    assert!(a.runs <= 6);
    let (na, nb) = (a.row.need.need_matching, b.row.need.need_matching);
    assert!(
        na.is_finite() && (na - nb).abs() <= 0.05 * na.abs(),
        "{na} {nb}"
    );
    assert_eq!(a.met_limit, b.met_limit);
}

/// With camera noise from seeds 1 to 3, no law's tuned need-matching moves more than 0.05
/// from the noise-free run (phase-averaged assistance: zero-mean noise is not assistance).
#[test]
fn tuned_need_matching_moves_little_with_noise() {
    let plan = |seeds: Vec<u64>| BenchmarkPlan {
        laws: ControlLaw::ALL.to_vec(),
        subjects: vec![BenchSubject::Able],
        abilities: vec![0.5],
        seeds,
        cycles: 2,
        base: None,
    };
    let tuning = Tuning {
        budget: 3,
        ..Tuning::default()
    };
    let (quiet_cells, quiet) = tune_benchmark(&plan(Vec::new()), &tuning, &|| {}).unwrap();
    let (noisy_cells, noisy) = tune_benchmark(&plan(vec![1, 2, 3]), &tuning, &|| {}).unwrap();
    assert_eq!(quiet.len(), ControlLaw::ALL.len());
    assert_eq!(noisy.len(), 3 * ControlLaw::ALL.len());
    let q = summaries(&quiet, &ControlLaw::ALL);
    let n = summaries(&noisy, &ControlLaw::ALL);
    for ((q, n), (qc, nc)) in q.iter().zip(&n).zip(quiet_cells.iter().zip(&noisy_cells)) {
        assert_eq!(qc.values, nc.values, "{}", q.law);
        let (a, b) = (q.need_matching.unwrap(), n.need_matching.unwrap());
        assert!(
            (a - b).abs() <= 0.05,
            "{}: {a} noise-free, {b} with noise",
            q.law
        );
    }
}
