//! The leaderboard's summaries: one row per law over the abilities every law ran, the
//! `ideal` reference, the old as-needed index and the crossing with PD.

use super::{BenchmarkPlan, BenchmarkRow, INDEX_ABILITIES};
use crate::SimError;
use cdpr_core::controller::ControlLaw;
use cdpr_core::math::Real;
use serde::Serialize;

/// One law's summary over the runs of the able subject. The means are over the abilities
/// at which every law of the benchmark ran ([`common_abilities`]), so that the laws are
/// compared on the same runs; the abilities where this law failed are named.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct LawSummary {
    /// The law.
    pub law: ControlLaw,
    /// Runs, and how many of them failed.
    pub runs: usize,
    /// Failed runs.
    pub failed: usize,
    /// The abilities at which a run of this law failed.
    pub failed_at: Vec<Real>,
    /// The abilities the means are over (those every law ran at).
    pub common_abilities: usize,
    /// Mean need-matching ([`crate::need`]): 1 gives the deficit exactly.
    pub need_matching: Option<Real>,
    /// Mean need ratio: 1 gives as much as the deficit, 0 nothing.
    pub need_ratio: Option<Real>,
    /// Mean phase-averaged assistance beyond weight support (N s a cycle).
    pub phase_assistance_n_s: Option<Real>,
    /// Runs within the error limit [`super::ERROR_LIMIT_M`], of all this law's runs.
    pub within_limit: usize,
    /// Mean over the common abilities: effort (N s).
    pub effort_n_s: Real,
    /// Mean: assistance beyond weight support (N s).
    pub assistance_n_s: Real,
    /// Mean: RMS position error (m).
    pub rms_error_m: Real,
    /// Largest max position error (m).
    pub max_error_m: Real,
    /// Mean cycles to converge over the runs that converged.
    pub cycles_to_converge: Option<Real>,
    /// Runs that did not converge.
    pub not_converged: usize,
    /// Runs that chattered.
    pub chatter: usize,
    /// Runs in which the supervisor tripped.
    pub trips: usize,
    /// Mean over the runs of last-cycle over first-cycle assistance: below 1, the
    /// assistance faded over the run.
    pub fading: Option<Real>,
    /// `1 - A(0.9) / A(0.1)`, A the mean last-cycle assistance beyond weight support at that
    /// ability (`None` when an ability is missing or A(0.1) is 0).
    pub as_needed_index: Option<Real>,
    /// Where the law's effort crosses PD's: the ability below which it spends more than PD
    /// (see [`crossover`]).
    pub crosses_pd: Crossing,
}

/// Where a law's effort crosses the PD law's over the ability sweep.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
#[serde(tag = "kind", content = "ability", rename_all = "snake_case")]
pub enum Crossing {
    /// It spends more than PD below this ability (interpolated), less above.
    Below(Real),
    /// It spends less than PD below this ability (interpolated), more above.
    Above(Real),
    /// It spends more than PD at every ability.
    Always,
    /// It never spends more than PD.
    Never,
    /// Another pattern (several crossings), or PD or the law missing.
    Mixed,
    /// The law is PD itself.
    Reference,
}

impl Crossing {
    /// As the tables write it.
    pub fn label(&self) -> String {
        match self {
            Self::Below(a) => format!("below {a:.2}"),
            Self::Above(a) => format!("above {a:.2}"),
            Self::Always => "always more".into(),
            Self::Never => "never more".into(),
            Self::Mixed => "mixed".into(),
            Self::Reference => "(the reference)".into(),
        }
    }
}

/// The reference row of the exact-deficit assistant at one ability.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct IdealRow {
    /// The able subject's ability.
    pub ability: Real,
    /// Its need-matching (1 by construction) and assistance.
    #[serde(flatten)]
    pub need: super::NeedStats,
}

/// The `ideal` rows of the plan's abilities (the able subject, no noise).
pub fn ideal_rows(plan: &BenchmarkPlan) -> Result<Vec<IdealRow>, SimError> {
    plan.abilities
        .iter()
        .map(|&ability| {
            let sim2;
            let base = match &plan.base {
                Some(b) => b,
                None => {
                    sim2 = crate::Scenario::resolve("sim2")?;
                    &sim2
                }
            };
            let s = super::scenario_on(
                base,
                ControlLaw::WeightSupport,
                &super::BenchSubject::Able,
                ability,
                None,
                plan.cycles,
            )?;
            Ok(IdealRow {
                ability,
                need: crate::studies::need::ideal(&s)?,
            })
        })
        .collect()
}

/// `1 - A(0.9) / A(0.1)` of the ideal rows (their phase-averaged assistance).
pub fn ideal_index(ideal: &[IdealRow]) -> Option<Real> {
    let (lo, hi) = INDEX_ABILITIES;
    let at = |a: Real| {
        ideal
            .iter()
            .find(|r| (r.ability - a).abs() < 1e-9)
            .map(|r| r.need.phase_assistance_n_s)
    };
    let (a_lo, a_hi) = (at(lo)?, at(hi)?);
    (a_lo > 0.0).then(|| 1.0 - a_hi / a_lo)
}

/// The abilities of the able subject at which every one of `laws` ran (no failed run, over
/// every seed), in increasing order.
pub fn common_abilities(rows: &[BenchmarkRow], laws: &[ControlLaw]) -> Vec<Real> {
    let mut abilities: Vec<Real> = rows
        .iter()
        .filter(|r| r.subject == "able")
        .map(|r| r.ability)
        .collect();
    abilities.sort_by(Real::total_cmp);
    abilities.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    abilities.retain(|&a| {
        laws.iter().all(|&law| {
            let mine: Vec<&BenchmarkRow> = rows
                .iter()
                .filter(|r| r.law == law && r.subject == "able" && (r.ability - a).abs() < 1e-9)
                .collect();
            !mine.is_empty() && mine.iter().all(|r| r.failed.is_none())
        })
    });
    abilities
}

fn mean(v: impl Iterator<Item = Real>) -> Option<Real> {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    (n > 0).then(|| s / n as Real)
}

/// The mean of `f` over `law`'s runs of the able subject that ran at `ability` (over seeds).
fn at(
    rows: &[BenchmarkRow],
    law: ControlLaw,
    ability: Real,
    f: impl Fn(&BenchmarkRow) -> Real,
) -> Option<Real> {
    mean(
        rows.iter()
            .filter(|r| {
                r.law == law
                    && r.subject == "able"
                    && (r.ability - ability).abs() < 1e-9
                    && r.failed.is_none()
            })
            .map(f),
    )
}

/// `1 - A(0.9) / A(0.1)` for `law` (see [`LawSummary::as_needed_index`]).
pub fn as_needed_index(rows: &[BenchmarkRow], law: ControlLaw) -> Option<Real> {
    let (lo, hi) = INDEX_ABILITIES;
    let a_lo = at(rows, law, lo, |r| r.assistance_n_s)?;
    let a_hi = at(rows, law, hi, |r| r.assistance_n_s)?;
    (a_lo > 0.0).then(|| 1.0 - a_hi / a_lo)
}

/// Where `law`'s mean effort crosses PD's over the abilities both ran at: the ability
/// (linearly interpolated) below which it spends more.
pub fn crossover(rows: &[BenchmarkRow], law: ControlLaw) -> Crossing {
    let mut abilities: Vec<Real> = rows
        .iter()
        .filter(|r| r.subject == "able")
        .map(|r| r.ability)
        .collect();
    abilities.sort_by(Real::total_cmp);
    abilities.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    let diff: Vec<(Real, Real)> = abilities
        .iter()
        .filter_map(|&a| {
            let mine = at(rows, law, a, |r| r.effort_n_s)?;
            let pd = at(rows, ControlLaw::Pd, a, |r| r.effort_n_s)?;
            Some((a, mine - pd))
        })
        .collect();
    if law == ControlLaw::Pd {
        return Crossing::Reference;
    }
    if diff.is_empty() {
        return Crossing::Mixed;
    }
    let more: Vec<bool> = diff.iter().map(|(_, d)| *d > 0.0).collect();
    if more.iter().all(|&m| m) {
        return Crossing::Always;
    }
    if more.iter().all(|&m| !m) {
        return Crossing::Never;
    }
    let changes = more.windows(2).filter(|w| w[0] != w[1]).count();
    if changes == 1 {
        let k = more.iter().position(|&m| m != more[0]).unwrap_or(1);
        let ((a0, d0), (a1, d1)) = (diff[k - 1], diff[k]);
        let at = a0 + (a1 - a0) * d0 / (d0 - d1);
        return if more[0] {
            Crossing::Below(at)
        } else {
            Crossing::Above(at)
        };
    }
    Crossing::Mixed
}

/// One summary per law, in the plan's order, over the able subject's runs at the abilities
/// every law ran at.
pub fn summaries(rows: &[BenchmarkRow], laws: &[ControlLaw]) -> Vec<LawSummary> {
    let common = common_abilities(rows, laws);
    let is_common = |r: &BenchmarkRow| common.iter().any(|a| (r.ability - a).abs() < 1e-9);
    laws.iter()
        .map(|&law| {
            let mine: Vec<&BenchmarkRow> = rows
                .iter()
                .filter(|r| r.law == law && r.subject == "able")
                .collect();
            let ran: Vec<&&BenchmarkRow> = mine
                .iter()
                .filter(|r| r.failed.is_none() && is_common(r))
                .collect();
            let mut failed_at: Vec<Real> = mine
                .iter()
                .filter(|r| r.failed.is_some())
                .map(|r| r.ability)
                .collect();
            failed_at.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
            let converged: Vec<Real> = ran
                .iter()
                .filter_map(|r| r.cycles_to_converge.map(Real::from))
                .collect();
            let finite = |v: Real| v.is_finite().then_some(v);
            LawSummary {
                law,
                runs: mine.len(),
                failed: mine.iter().filter(|r| r.failed.is_some()).count(),
                failed_at,
                common_abilities: common.len(),
                need_matching: mean(ran.iter().filter_map(|r| finite(r.need.need_matching))),
                need_ratio: mean(ran.iter().filter_map(|r| finite(r.need.need_ratio))),
                phase_assistance_n_s: mean(
                    ran.iter()
                        .filter_map(|r| finite(r.need.phase_assistance_n_s)),
                ),
                within_limit: mine.iter().filter(|r| r.within_limit == Some(true)).count(),
                effort_n_s: mean(ran.iter().map(|r| r.effort_n_s)).unwrap_or(Real::NAN),
                assistance_n_s: mean(ran.iter().map(|r| r.assistance_n_s)).unwrap_or(Real::NAN),
                rms_error_m: mean(ran.iter().map(|r| r.rms_error_m)).unwrap_or(Real::NAN),
                max_error_m: ran.iter().map(|r| r.max_error_m).fold(Real::NAN, Real::max),
                cycles_to_converge: mean(converged.iter().copied()),
                not_converged: ran.len() - converged.len(),
                chatter: mine.iter().filter(|r| r.chatter).count(),
                trips: mine.iter().filter(|r| r.trip.is_some()).count(),
                fading: mean(
                    ran.iter()
                        .filter(|r| r.first_assistance_n_s > 0.0)
                        .map(|r| r.assistance_n_s / r.first_assistance_n_s),
                ),
                as_needed_index: as_needed_index(rows, law),
                crosses_pd: crossover(rows, law),
            }
        })
        .collect()
}
