//! Fair tuning (docs/laws.md, "Tuning"): every law tuned by one and the same optimiser
//! over its declared free parameters ([`ControlLaw::free_parameters`]) with the same
//! budget of runs, at each subject and ability of the plan, to the least phase-averaged
//! force on the body (weight support included: [`crate::need::NeedStats::phase_force_n_s`])
//! that keeps the last cycle's RMS error within the error limit, or, where no
//! setting the search tried meets it, to the least error.
//!
//! The optimiser works in the scaled cube `[0, 1]^d` (a parameter declared `log` maps as
//! `lo (hi / lo)^u`, the others as `lo + u (hi - lo)`), deterministically:
//!
//! 1. a grid of `g^d` points with both ends of every range, `g` the largest with
//!    `g^d <= budget / 2` (at least 2 points per axis when the budget allows, else the
//!    cube's centre);
//! 2. from the grid's best point, a compass (pattern) search: each axis is tried a step up
//!    and down, a better point is moved to at once; a sweep that finds none halves the step
//!    (from half the grid spacing) until the budget is spent or the step falls below
//!    [`MIN_STEP`].
//!
//! The search never reads the scenario's own values of the free parameters: every run sets
//! all of them, so a law's starting values cannot change its tuned result. Tuning runs are
//! noise-free; with seeds, the benchmark's rows are the tuned settings run under each seed.

use super::{BenchSubject, BenchmarkPlan, BenchmarkRow, row, scenario_on};
use crate::{Scenario, SimError};
use cdpr_core::controller::ControlLaw;
use cdpr_core::controller::laws::FreeParameter;
use cdpr_core::math::Real;
use serde::Serialize;

/// The default budget: runs per law, subject and ability (every law the same).
pub const DEFAULT_BUDGET: usize = 40;

/// Most runs per law, subject and ability.
pub const MAX_BUDGET: usize = 1000;

/// The pattern search stops when its step falls below this (of a scaled range).
pub const MIN_STEP: Real = 1e-3;

/// How the benchmark tunes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Tuning {
    /// The RMS position error a tuned law must stay within (m).
    pub error_limit: Real,
    /// Runs per law, subject and ability.
    pub budget: usize,
}

impl Default for Tuning {
    fn default() -> Self {
        Self {
            error_limit: super::ERROR_LIMIT_M,
            budget: DEFAULT_BUDGET,
        }
    }
}

impl Tuning {
    /// Checks the limit (finite, > 0) and the budget (1 to [`MAX_BUDGET`]); the error is
    /// one sentence.
    pub fn check(&self) -> Result<(), String> {
        if !(self.error_limit.is_finite() && self.error_limit > 0.0) {
            return Err(format!(
                "{} is invalid: expected an RMS error > 0 m",
                self.error_limit
            ));
        }
        if !(1..=MAX_BUDGET).contains(&self.budget) {
            return Err(format!(
                "{} is invalid: expected 1 to {MAX_BUDGET} runs per law and ability",
                self.budget
            ));
        }
        Ok(())
    }
}

/// One tuned setting.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct TunedValue {
    /// The scenario key (`controller.path_tunnel.width`).
    pub key: &'static str,
    /// Its tuned value.
    pub value: Real,
}

/// A law tuned at one subject and ability.
#[derive(Clone, Debug, Serialize)]
pub struct TunedCell {
    /// The law.
    pub law: ControlLaw,
    /// The subject's name (`able`, `resisting`, `recorded`).
    pub subject: String,
    /// The ability (NaN for the resisting subject).
    pub ability: Real,
    /// The tuned values of the law's free parameters (in their declared order).
    pub values: Vec<TunedValue>,
    /// Whether the tuned setting keeps the error within the limit (`false`: the least
    /// error the search found).
    pub met_limit: bool,
    /// Runs the search made.
    pub runs: usize,
    /// The tuned setting's noise-free run.
    pub row: BenchmarkRow,
    /// The scenario of that run (the benchmark's, with the tuned values).
    #[serde(skip)]
    pub scenario: Scenario,
}

/// A point's rank: feasible by assistance, then infeasible by error, then failed.
pub type Score = (u8, Real);

fn score(r: &BenchmarkRow, limit: Real) -> Score {
    if r.failed.is_some() || !r.rms_error_m.is_finite() {
        return (2, 0.0);
    }
    if r.rms_error_m <= limit {
        // the whole force on the body, weight support included: holding a weight the
        // subject could carry is assistance too (minimising the assistance beyond weight
        // support made it free, and gave three laws need-matching near -3 at ability 0.9)
        let a = if r.need.phase_force_n_s.is_finite() {
            r.need.phase_force_n_s
        } else {
            r.effort_n_s
        };
        (0, a)
    } else {
        (1, r.rms_error_m)
    }
}

fn better(a: Score, b: Score) -> bool {
    a.0 < b.0 || (a.0 == b.0 && a.1 < b.1)
}

/// The value of `p` at the scaled coordinate `u` in [0, 1].
pub fn unscale(p: &FreeParameter, u: Real) -> Real {
    let u = u.clamp(0.0, 1.0);
    if p.log && p.lo > 0.0 {
        p.lo * (p.hi / p.lo).powf(u)
    } else {
        p.lo + u * (p.hi - p.lo)
    }
}

/// The grid points per axis for `d` parameters and `budget` runs.
fn grid_size(d: usize, budget: usize) -> usize {
    let half = (budget / 2).max(1);
    let mut g = 1usize;
    while (g + 1).checked_pow(d as u32).is_some_and(|n| n <= half) {
        g += 1;
    }
    g
}

/// Every point of the grid `g^d` in the unit cube (the centre when `g` is 1).
fn grid(d: usize, g: usize) -> Vec<Vec<Real>> {
    let coord = |i: usize| {
        if g == 1 {
            0.5
        } else {
            i as Real / (g - 1) as Real
        }
    };
    let mut out = vec![Vec::new()];
    for _ in 0..d {
        out = out
            .into_iter()
            .flat_map(|p| {
                (0..g).map(move |i| {
                    let mut q = p.clone();
                    q.push(coord(i));
                    q
                })
            })
            .collect();
    }
    out
}

/// Minimises `f` over the unit cube `[0, 1]^d` with at most `budget` evaluations (grid,
/// then compass search; see the module documentation). Returns the best point, its value
/// and the evaluations made. Deterministic; ties keep the earlier point.
pub fn minimise(
    d: usize,
    budget: usize,
    mut f: impl FnMut(&[Real]) -> Score,
) -> (Vec<Real>, Score, usize) {
    let g = grid_size(d, budget);
    let mut seen: Vec<(Vec<Real>, Score)> = Vec::new();
    let mut best: Option<(Vec<Real>, Score)> = None;
    for p in grid(d, g) {
        if seen.len() >= budget {
            break;
        }
        let s = f(&p);
        seen.push((p.clone(), s));
        if best.as_ref().is_none_or(|b| better(s, b.1)) {
            best = Some((p, s));
        }
    }
    let (mut x, mut fx) = best.unwrap_or_else(|| (vec![0.5; d], (2, 0.0)));
    let mut step = if g > 1 { 0.5 / (g - 1) as Real } else { 0.25 };
    while seen.len() < budget && step >= MIN_STEP && d > 0 {
        let mut improved = false;
        'axes: for i in 0..d {
            for sign in [1.0, -1.0] {
                let mut c = x.clone();
                c[i] = (c[i] + sign * step).clamp(0.0, 1.0);
                if c == x || seen.iter().any(|(p, _)| *p == c) {
                    continue;
                }
                if seen.len() >= budget {
                    break 'axes;
                }
                let s = f(&c);
                seen.push((c.clone(), s));
                if better(s, fx) {
                    (x, fx) = (c, s);
                    improved = true;
                }
            }
        }
        if !improved {
            step /= 2.0;
        }
    }
    (x, fx, seen.len())
}

/// The scenario of `law` at `subject` and `ability` on `base` with its free parameters set
/// to `values` (seed `None`: noise-free).
pub fn tuned_scenario(
    base: &Scenario,
    law: ControlLaw,
    subject: &BenchSubject,
    ability: Real,
    seed: Option<u64>,
    cycles: u32,
    values: &[TunedValue],
) -> Result<Scenario, SimError> {
    let s = scenario_on(base, law, subject, ability, seed, cycles)?;
    let set: Vec<(String, toml::Value)> = values
        .iter()
        .map(|v| (v.key.to_string(), toml::Value::Float(v.value)))
        .collect();
    if set.is_empty() {
        Ok(s)
    } else {
        s.with_values(&set)
    }
}

/// A run's row, its need-matching measured and its verdict against `limit`.
pub fn measured_row(s: &Scenario, limit: Real) -> BenchmarkRow {
    let mut r = match super::super::need::run_with_need(s) {
        Ok((summary, need)) => {
            let mut r = row(s, Ok(summary));
            if r.failed.is_none() {
                r.need = need;
            }
            r
        }
        Err(e) => row(s, Err(e)),
    };
    if r.failed.is_none() && r.rms_error_m.is_finite() {
        r.within_limit = Some(r.rms_error_m <= limit);
    }
    r
}

/// Tunes `law` at one subject and ability (see the module documentation); `done` is
/// called after each run.
pub fn tune_cell(
    base: &Scenario,
    law: ControlLaw,
    subject: &BenchSubject,
    ability: Real,
    cycles: u32,
    tuning: &Tuning,
    done: &(dyn Fn() + Sync),
) -> Result<TunedCell, SimError> {
    let free = law.free_parameters();
    let values_at = |u: &[Real]| -> Vec<TunedValue> {
        free.iter()
            .zip(u)
            .map(|(p, &u)| TunedValue {
                key: p.key,
                value: unscale(p, u),
            })
            .collect()
    };
    let mut best_row: Option<(Vec<Real>, BenchmarkRow, Scenario)> = None;
    let mut best_score: Score = (3, 0.0);
    let (x, fx, runs) = minimise(free.len(), tuning.budget, |u| {
        let values = values_at(u);
        let (s, r) = match tuned_scenario(base, law, subject, ability, None, cycles, &values) {
            Ok(s) => {
                let r = measured_row(&s, tuning.error_limit);
                (s, r)
            }
            // a combination the scenario refuses (e.g. a stability bound): failed
            Err(e) => {
                let s = match scenario_on(base, law, subject, ability, None, cycles) {
                    Ok(s) => s,
                    Err(_) => base.clone(),
                };
                let r = row(&s, Err(e));
                (s, r)
            }
        };
        done();
        let sc = score(&r, tuning.error_limit);
        if better(sc, best_score) {
            best_score = sc;
            best_row = Some((u.to_vec(), r, s));
        }
        sc
    });
    let values = values_at(&x);
    let (row, scenario) = match best_row {
        Some((u, r, s)) if u == x => (r, s),
        _ => {
            let s = tuned_scenario(base, law, subject, ability, None, cycles, &values)?;
            (measured_row(&s, tuning.error_limit), s)
        }
    };
    Ok(TunedCell {
        law,
        subject: subject.name().into(),
        ability,
        values,
        met_limit: fx.0 == 0,
        runs,
        row,
        scenario,
    })
}

/// The number of tuning runs of `plan` at most (cells times the budget).
pub fn tuning_runs(plan: &BenchmarkPlan, tuning: &Tuning) -> usize {
    let seeds = plan.seeds.len().max(1);
    super::run_count(plan) / seeds * tuning.budget
}

/// Tunes every law of `plan` at each of its subjects and abilities, then makes the
/// benchmark's rows from the tuned settings: the tuning's own noise-free runs without
/// seeds, else one run per seed. `done` is called after each run.
pub fn tune_benchmark(
    plan: &BenchmarkPlan,
    tuning: &Tuning,
    done: &(dyn Fn() + Sync),
) -> Result<(Vec<TunedCell>, Vec<BenchmarkRow>), SimError> {
    let base = match &plan.base {
        Some(b) => b.clone(),
        None => Scenario::resolve("sim2")?,
    };
    let mut cells: Vec<(ControlLaw, BenchSubject, Real)> = Vec::new();
    for &law in &plan.laws {
        for subject in &plan.subjects {
            let abilities: &[Real] = if subject.swept() {
                &plan.abilities
            } else {
                &[Real::NAN]
            };
            for &ability in abilities {
                cells.push((law, subject.clone(), ability));
            }
        }
    }
    let one = |c: &(ControlLaw, BenchSubject, Real)| {
        tune_cell(&base, c.0, &c.1, c.2, plan.cycles, tuning, done)
    };
    #[cfg(feature = "parallel")]
    let tuned: Vec<Result<TunedCell, SimError>> = {
        use rayon::prelude::*;
        cells.par_iter().map(one).collect()
    };
    #[cfg(not(feature = "parallel"))]
    let tuned: Vec<Result<TunedCell, SimError>> = cells.iter().map(one).collect();
    let tuned: Vec<TunedCell> = tuned.into_iter().collect::<Result<_, _>>()?;
    if plan.seeds.is_empty() {
        let rows = tuned.iter().map(|c| c.row.clone()).collect();
        return Ok((tuned, rows));
    }
    let mut noisy = Vec::new();
    for (c, (law, subject, ability)) in tuned.iter().zip(&cells) {
        for &seed in &plan.seeds {
            noisy.push(tuned_scenario(
                &base,
                *law,
                subject,
                *ability,
                Some(seed),
                plan.cycles,
                &c.values,
            )?);
        }
    }
    let run = |s: &Scenario| {
        let r = measured_row(s, tuning.error_limit);
        done();
        r
    };
    #[cfg(feature = "parallel")]
    let rows = {
        use rayon::prelude::*;
        noisy.par_iter().map(run).collect()
    };
    #[cfg(not(feature = "parallel"))]
    let rows = noisy.iter().map(run).collect();
    Ok((tuned, rows))
}

/// `s` with its file paths (robot, robot as built, gait and recorded wrench) absolute, so
/// that it can be written to another folder and still read.
pub fn with_absolute_paths(s: &Scenario) -> Scenario {
    let mut s = s.clone();
    let abs = |s: &Scenario, p: &str| {
        let p = s.path(p);
        std::path::absolute(&p).unwrap_or(p).display().to_string()
    };
    if let Some(p) = s.robot.clone() {
        s.robot = Some(abs(&s, &p));
    }
    if let Some(p) = s.faults.true_robot.clone() {
        s.faults.true_robot = Some(abs(&s, &p));
    }
    if let Some(p) = s.trajectory.path.clone() {
        s.trajectory.path = Some(abs(&s, &p));
    }
    if let Some(p) = s.subject.path.clone() {
        s.subject.path = Some(abs(&s, &p));
    }
    s
}
