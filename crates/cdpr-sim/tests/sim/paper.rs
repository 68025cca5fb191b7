//! The paper's claims (docs/scenarios.md sections 7-8) as integration tests, on the built-in scenarios.

use cdpr_sim::run::RunSummary;
use cdpr_sim::{RunOptions, Scenario, run};
use std::sync::OnceLock;

/// sim1, sim2 and sim3 (from sim1's final weights), run once for all tests here.
fn runs() -> &'static [RunSummary; 3] {
    static RUNS: OnceLock<[RunSummary; 3]> = OnceLock::new();
    RUNS.get_or_init(|| cdpr_sim::paper::Reproduction::run().unwrap().sims)
}

/// Fig. 5-6: after learning, the error stays inside the dead zone (about 0.05 m).
#[test]
fn sim1_last_cycle_error_is_inside_the_dead_zone() {
    let s1 = &runs()[0];
    assert!(s1.complete);
    assert_eq!(s1.cycles.len(), 20);
    let last = s1.last_cycle().unwrap();
    assert!(
        last.rms_position_error_m < 0.05,
        "RMS {}",
        last.rms_position_error_m
    );
}

/// Fig. 7: tensions never drop below tau_min (the minimum-tension rule puts the lowest
/// exactly there) and never saturate.
#[test]
fn sim1_tensions_never_below_minimum() {
    for c in &runs()[0].cycles {
        assert!(
            c.min_tension_n >= 5.0 - 1e-9,
            "cycle {} min {}",
            c.cycle,
            c.min_tension_n
        );
        assert!(c.max_tension_n <= 400.0);
        assert_eq!(c.saturated_samples, 0);
    }
}

/// docs/scenarios.md section 7 (an expectation of the specification, not of the paper):
/// the network learns gravity slowly, the first cycles sag by about 0.2 m.
#[test]
fn sim1_first_cycle_sags_about_two_decimetres() {
    let first = &runs()[0].cycles[0];
    let (lo, hi) = cdpr_sim::paper::FIRST_CYCLE_SAG_M;
    assert!(
        (lo..=hi).contains(&first.max_position_error_m),
        "{}",
        first.max_position_error_m
    );
}

/// Every claim the report judges holds, by the same thresholds `reproduce` uses, except the
/// size of the effort ratio: only its direction is the paper's (choices.md row 21).
#[test]
fn every_claim_of_the_report_holds() {
    use cdpr_sim::paper::{Reproduction, Source, Verdict};
    let r = Reproduction {
        sims: runs().clone(),
    };
    let claims = r.claims();
    assert_eq!(claims.len(), 6);
    for c in &claims {
        let want = if c.source == Source::Paper("Fig. 15") {
            Verdict::DirectionHolds
        } else {
            Verdict::Holds
        };
        assert_eq!(c.verdict, want, "{c:?}");
    }
    let ratio = claims
        .iter()
        .find(|c| c.source == Source::Paper("Fig. 15"))
        .unwrap();
    assert!(
        ratio.compared.starts_with("direction holds (ratio 9.4"),
        "{}",
        ratio.compared
    );
    assert!(ratio.compared.contains("vs 3.3"), "{}", ratio.compared);
    assert_eq!(
        claims
            .iter()
            .filter(|c| c.source == Source::Specification)
            .count(),
        1
    );
}

/// Figs. 13-14: with rho = 0.1 and an able subject the network's weights fall below 5% of
/// their start (sim1's final |W|) within 2 cycles.
#[test]
fn sim2_weights_fade_within_two_cycles() {
    use cdpr_sim::paper::{FADE_CYCLES, FADE_FRACTION};
    let [s1, s2, _] = runs();
    let start = s1.last_cycle().unwrap().final_w_hat_norm;
    let after = s2.cycles[FADE_CYCLES - 1].final_w_hat_norm;
    assert!(after < FADE_FRACTION * start, "{after} vs start {start}");
}

/// Figs. 15-16: the PD-type law spends more effort for a smaller position error.
#[test]
fn pd_spends_more_effort_for_smaller_error() {
    let [_, s2, s3] = runs();
    let (aan, pd) = (s2.last_cycle().unwrap(), s3.last_cycle().unwrap());
    assert!(
        pd.effort_integral > aan.effort_integral,
        "PD {} AAN {}",
        pd.effort_integral,
        aan.effort_integral
    );
    assert!(pd.rms_position_error_m < aan.rms_position_error_m);
}

/// The supervisor runs in the paper scenarios and never acts: no trip, no rate limiting, so
/// the numbers are those of docs/scenarios.md.
#[test]
fn paper_scenarios_run_without_a_trip() {
    for s in runs() {
        assert_eq!(s.supervisor.state_name(), "running", "{}", s.scenario);
        assert!(s.supervisor.tripped_at_s.is_none());
        assert_eq!(s.supervisor.rate_limited_samples, 0, "{}", s.scenario);
    }
    let mut plain = Scenario::builtin("sim1").unwrap();
    plain.supervisor.enabled = false;
    plain.cycles = 2;
    let a = run(&plain, &RunOptions::default(), &mut ()).unwrap();
    let b = &runs()[0];
    assert_eq!(
        a.cycles[1], b.cycles[1],
        "supervised and unsupervised runs are bit-identical"
    );
}

/// `initial_weights = "scenario:sim1"` in the built-in sim2 runs sim1 first: same result as
/// passing sim1's weights explicitly.
#[test]
fn scenario_reference_weights_equal_explicit_weights() {
    let mut s2 = Scenario::builtin("sim2").unwrap();
    s2.cycles = 1;
    let implicit = run(&s2, &RunOptions::default(), &mut ()).unwrap();
    let explicit = run(
        &s2,
        &RunOptions {
            cycles: None,
            initial_weights: Some(runs()[0].final_weights.clone()),
        },
        &mut (),
    )
    .unwrap();
    assert_eq!(implicit.cycles, explicit.cycles);
}

/// Batches on every core give exactly the sequential results, in order.
#[test]
fn batch_equals_sequential() {
    let mut scenarios = Vec::new();
    for seed in 1..=4 {
        let mut s = Scenario::builtin("sim1").unwrap();
        s.cycles = 1;
        s.faults.seed = seed;
        s.faults.noise_position = 1e-3;
        scenarios.push(s);
    }
    let batch = cdpr_sim::batch::run_batch(&scenarios, &RunOptions::default(), &|| {});
    for (s, b) in scenarios.iter().zip(batch) {
        let seq = run(s, &RunOptions::default(), &mut ()).unwrap();
        assert_eq!(seq.cycles, b.unwrap().cycles);
    }
}
