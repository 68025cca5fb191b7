//! The benchmark of assistance laws (docs/laws.md): every law on the same robot, gait,
//! subjects and metrics, over an ability sweep and noise seeds, the supervisor on.
//!
//! Each run is sim2's robot, gait, controller gains and supervisor with the law under test,
//! starting from nothing learned (`initial_weights = "zero"`), with one of the subjects
//! ([`BenchSubject`]): the able subject and a recorded wrench at each swept ability, the
//! resisting subject once. The summary rows, the as-needed index and the crossing with PD
//! are the able subject's. With seeds, each seed draws the camera noise of `examples/sim1-noisy.toml`
//! (1 mm, 2 mrad, 5 mm/s) and every law gets the 5 ms `e_ddot` filter such noise needs.

use crate::run::RunSummary;
use crate::{Scenario, SimError};
use cdpr_core::controller::ControlLaw;
use cdpr_core::math::Real;
use cdpr_core::supervisor::FaultReason;
use serde::Serialize;

mod summary;
mod tune;
pub use super::need::{NeedStats, PHASE_BINS};
pub use summary::{
    Crossing, IdealRow, LawSummary, as_needed_index, common_abilities, crossover, ideal_index,
    ideal_rows, summaries,
};
pub use tune::{
    DEFAULT_BUDGET, MAX_BUDGET, MIN_STEP, TunedCell, TunedValue, Tuning, measured_row, minimise,
    tune_benchmark, tune_cell, tuned_scenario, tuning_runs, unscale, with_absolute_paths,
};

/// The abilities the as-needed index compares: `1 - A(HIGH) / A(LOW)`.
pub const INDEX_ABILITIES: (Real, Real) = (0.1, 0.9);

/// The error limit a run's last-cycle RMS position error is judged against (m): the
/// dead-zone width of the paper's law, the tunnel the summaries' convergence uses.
pub const ERROR_LIMIT_M: Real = 0.05;

/// A subject of the benchmark.
#[derive(Clone, Debug, PartialEq)]
pub enum BenchSubject {
    /// The able subject (`subject.kind = "able"`) at each swept ability.
    Able,
    /// The resisting subject (`"resisting"`, opposing 10% of the desired wrench), once per
    /// law and seed: the ability sweep does not apply to it.
    Resisting,
    /// A recorded wrench (`"recorded"`, a CSV file `t,fx,fy,mz` of one cycle), scaled by each
    /// swept ability.
    Recorded(std::path::PathBuf),
}

impl BenchSubject {
    /// The name in the leaderboard (`able`, `resisting`, `recorded`).
    pub fn name(&self) -> &'static str {
        match self {
            Self::Able => "able",
            Self::Resisting => "resisting",
            Self::Recorded(_) => "recorded",
        }
    }

    /// Whether the ability sweep applies to it.
    pub fn swept(&self) -> bool {
        !matches!(self, Self::Resisting)
    }
}

/// What a benchmark runs.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchmarkPlan {
    /// The laws, in the order of the tables.
    pub laws: Vec<ControlLaw>,
    /// The subjects; the able one is always run first (the summaries are its).
    pub subjects: Vec<BenchSubject>,
    /// The subject's abilities (the able subject's `beta`).
    pub abilities: Vec<Real>,
    /// Noise seeds; empty runs once without noise.
    pub seeds: Vec<u64>,
    /// Gait cycles of each run.
    pub cycles: u32,
    /// The scenario every run starts from (its robot, gait, gains, supervisor, faults and
    /// each law's settings; the benchmark sets the law, the subject, the cycles and zero
    /// initial weights). `None`: sim2.
    pub base: Option<Scenario>,
}

impl Default for BenchmarkPlan {
    fn default() -> Self {
        Self {
            laws: ControlLaw::ALL.to_vec(),
            subjects: vec![BenchSubject::Able],
            abilities: (0..11).map(|i| i as Real / 10.0).collect(),
            seeds: Vec::new(),
            cycles: 5,
            base: None,
        }
    }
}

/// Most gait cycles of one benchmark run.
pub const MAX_CYCLES: u32 = 50;

/// The argument of a benchmark a [`PlanError`] names (`--laws` in the CLI, `laws=` in
/// Python).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlanArgument {
    /// The laws.
    Laws,
    /// The subjects.
    Subjects,
    /// The recorded subject's file.
    Recording,
    /// The abilities.
    Abilities,
    /// The gait cycles of a run.
    Cycles,
    /// The plan as a whole (too many runs).
    Plan,
}

impl PlanArgument {
    /// Its name (`laws`, `subjects`, `recording`, `abilities`, `cycles`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Laws => "laws",
            Self::Subjects => "subjects",
            Self::Recording => "recording",
            Self::Abilities => "abilities",
            Self::Cycles => "cycles",
            Self::Plan => "plan",
        }
    }
}

/// A benchmark that cannot be planned: the argument and one sentence.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct PlanError {
    /// Which argument.
    pub argument: PlanArgument,
    /// What is wrong with it.
    pub message: String,
}

fn plan_error(argument: PlanArgument, message: String) -> PlanError {
    PlanError { argument, message }
}

impl BenchmarkPlan {
    /// The plan a user names, checked before any run, the one reading of the benchmark's
    /// arguments for the CLI and Python: `laws` by name (`None`: all six; repeats
    /// dropped), `subjects` beside the able one (`resisting`, `recorded`, which needs
    /// `recording`), `abilities` in [0, 1], noise `seeds`, 1 to [`MAX_CYCLES`] `cycles`, at
    /// most [`MAX_RUNS`](crate::batch::MAX_RUNS) runs.
    pub fn from_names(
        laws: Option<&[String]>,
        subjects: &[String],
        recording: Option<&std::path::Path>,
        abilities: Vec<Real>,
        seeds: Vec<u64>,
        cycles: u32,
    ) -> Result<Self, PlanError> {
        let laws = match laws {
            None => ControlLaw::ALL.to_vec(),
            Some(names) => {
                let mut laws = Vec::new();
                for name in names {
                    let law = ControlLaw::from_name(name).ok_or_else(|| {
                        let all: Vec<&str> = ControlLaw::ALL.iter().map(|l| l.name()).collect();
                        plan_error(
                            PlanArgument::Laws,
                            format!(
                                "`{name}` is not a control law: expected one of {}",
                                all.join(", ")
                            ),
                        )
                    })?;
                    if !laws.contains(&law) {
                        laws.push(law);
                    }
                }
                if laws.is_empty() {
                    return Err(plan_error(PlanArgument::Laws, "names no law".into()));
                }
                laws
            }
        };
        let mut all = vec![BenchSubject::Able];
        for name in subjects {
            let subject = match name.as_str() {
                "able" => BenchSubject::Able,
                "resisting" => BenchSubject::Resisting,
                "recorded" => match recording {
                    Some(p) => BenchSubject::Recorded(std::path::absolute(p).map_err(|e| {
                        plan_error(PlanArgument::Recording, format!("{}: {e}", p.display()))
                    })?),
                    None => {
                        return Err(plan_error(
                            PlanArgument::Recording,
                            "the subject `recorded` needs one (a CSV file t,fx,fy,mz of one gait cycle)".into(),
                        ));
                    }
                },
                other => {
                    return Err(plan_error(
                        PlanArgument::Subjects,
                        format!(
                            "`{other}` is not a subject of the benchmark (able, resisting, recorded)"
                        ),
                    ));
                }
            };
            if !all.contains(&subject) {
                all.push(subject);
            }
        }
        if recording.is_some() && !all.iter().any(|s| matches!(s, BenchSubject::Recorded(_))) {
            return Err(plan_error(
                PlanArgument::Recording,
                "is given but the subjects do not name `recorded`".into(),
            ));
        }
        if abilities.is_empty() {
            return Err(plan_error(
                PlanArgument::Abilities,
                "names no ability".into(),
            ));
        }
        if let Some(bad) = abilities.iter().find(|v| !(0.0..=1.0).contains(*v)) {
            return Err(plan_error(
                PlanArgument::Abilities,
                format!("{bad} is outside [0, 1]"),
            ));
        }
        if !(1..=MAX_CYCLES).contains(&cycles) {
            return Err(plan_error(
                PlanArgument::Cycles,
                format!("{cycles} is invalid: expected 1 to {MAX_CYCLES} gait cycles"),
            ));
        }
        let plan = Self {
            laws,
            subjects: all,
            abilities,
            seeds,
            cycles,
            base: None,
        };
        let runs = run_count(&plan);
        if runs > crate::batch::MAX_RUNS {
            return Err(plan_error(
                PlanArgument::Plan,
                format!(
                    "the benchmark would make {runs} runs: at most {}",
                    crate::batch::MAX_RUNS
                ),
            ));
        }
        Ok(plan)
    }
}

/// One run's row of the leaderboard.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct BenchmarkRow {
    /// The law.
    pub law: ControlLaw,
    /// The subject model (`able`, `resisting`, `recorded`).
    pub subject: String,
    /// The subject's ability (NaN for the resisting subject, which has none).
    pub ability: Real,
    /// The noise seed (`None`: no noise).
    pub seed: Option<u64>,
    /// Why the run failed (an error, or the supervisor holding at its end); `None` when it ran.
    pub failed: Option<String>,
    /// Last cycle: the robot's effort `sum |tau0| dt` (N s).
    pub effort_n_s: Real,
    /// Last cycle: the assistance beyond weight support (N s).
    pub assistance_n_s: Real,
    /// First cycle: the assistance beyond weight support (N s), for the fading.
    pub first_assistance_n_s: Real,
    /// Last cycle: RMS position error (m).
    pub rms_error_m: Real,
    /// Last cycle: max position error (m).
    pub max_error_m: Real,
    /// First cycle from which the RMS error stays in the 0.05 m tunnel (`None`: never).
    pub cycles_to_converge: Option<u32>,
    /// Whether a cycle chattered (p99 tension rate or `f_hat` reversals over their limits).
    pub chatter: bool,
    /// Whether the supervisor tripped, and why.
    pub trip: Option<FaultReason>,
    /// Whether the last-cycle RMS position error is within [`ERROR_LIMIT_M`] (`None`: failed).
    pub within_limit: Option<bool>,
    /// Need-matching over the last half of the cycles ([`super::need`]; NaN when not measured).
    #[serde(flatten)]
    pub need: NeedStats,
}

/// The scenario of one run (see the module documentation); `ability` is ignored for the
/// resisting subject.
pub fn scenario(
    law: ControlLaw,
    subject: &BenchSubject,
    ability: Real,
    seed: Option<u64>,
    cycles: u32,
) -> Result<Scenario, SimError> {
    scenario_on(
        &Scenario::resolve("sim2")?,
        law,
        subject,
        ability,
        seed,
        cycles,
    )
}

/// The scenario of one run on `base` (a lab's own robot and gait; [`scenario`] is sim2's).
pub fn scenario_on(
    base: &Scenario,
    law: ControlLaw,
    subject: &BenchSubject,
    ability: Real,
    seed: Option<u64>,
    cycles: u32,
) -> Result<Scenario, SimError> {
    let who = match subject {
        BenchSubject::Able => format!("{ability:.2}"),
        BenchSubject::Resisting => "resisting".into(),
        BenchSubject::Recorded(_) => format!("recorded-{ability:.2}"),
    };
    let name = match seed {
        Some(s) => format!("bench-{}-{who}-seed{s}", law.name()),
        None => format!("bench-{}-{who}", law.name()),
    };
    let described = match subject {
        BenchSubject::Able => format!("able subject of ability {ability}"),
        BenchSubject::Resisting => "resisting subject (10%)".into(),
        BenchSubject::Recorded(p) => {
            format!("recorded wrench {} scaled by {ability}", p.display())
        }
    };
    let mut values = vec![
        ("name".to_string(), toml::Value::String(name)),
        (
            "description".into(),
            toml::Value::String(format!("benchmark: {} law, {described}", law.name())),
        ),
        ("cycles".into(), toml::Value::Integer(cycles.into())),
        (
            "controller.law".into(),
            toml::Value::String(law.name().into()),
        ),
        (
            "controller.initial_weights".into(),
            toml::Value::String("zero".into()),
        ),
        (
            "subject.kind".into(),
            toml::Value::String(subject.name().into()),
        ),
    ];
    match subject {
        BenchSubject::Able => values.push(("subject.ability".into(), toml::Value::Float(ability))),
        BenchSubject::Resisting => {
            values.push(("subject.fraction".into(), toml::Value::Float(0.1)));
        }
        BenchSubject::Recorded(path) => values.extend([
            ("subject.ability".to_string(), toml::Value::Float(ability)),
            (
                "subject.path".into(),
                toml::Value::String(path.display().to_string()),
            ),
        ]),
    }
    if let Some(s) = seed {
        values.extend([
            ("faults.seed".to_string(), toml::Value::Integer(s as i64)),
            ("faults.noise_position".into(), toml::Value::Float(0.001)),
            ("faults.noise_angle".into(), toml::Value::Float(0.002)),
            ("faults.noise_velocity".into(), toml::Value::Float(0.005)),
            (
                "controller.accel_filter_time".into(),
                toml::Value::Float(0.005),
            ),
        ]);
    }
    base.with_values(&values)
}

/// Every scenario of the plan, law by law, ability by ability, seed by seed. Fails before
/// any run if one is invalid.
pub fn scenarios(plan: &BenchmarkPlan) -> Result<Vec<Scenario>, SimError> {
    let seeds: Vec<Option<u64>> = if plan.seeds.is_empty() {
        vec![None]
    } else {
        plan.seeds.iter().copied().map(Some).collect()
    };
    let base = match &plan.base {
        Some(b) => b.clone(),
        None => Scenario::resolve("sim2")?,
    };
    let mut out = Vec::new();
    for &law in &plan.laws {
        for subject in &plan.subjects {
            let abilities: &[Real] = if subject.swept() {
                &plan.abilities
            } else {
                &[Real::NAN]
            };
            for &ability in abilities {
                for &seed in &seeds {
                    out.push(scenario_on(
                        &base,
                        law,
                        subject,
                        ability,
                        seed,
                        plan.cycles,
                    )?);
                }
            }
        }
    }
    Ok(out)
}

/// The number of runs of `plan`.
pub fn run_count(plan: &BenchmarkPlan) -> usize {
    let per_law: usize = plan
        .subjects
        .iter()
        .map(|s| if s.swept() { plan.abilities.len() } else { 1 })
        .sum();
    plan.laws.len() * per_law * plan.seeds.len().max(1)
}

/// Runs the plan in parallel; `done` is called after each run.
pub fn run_benchmark(
    plan: &BenchmarkPlan,
    done: &(dyn Fn() + Sync),
) -> Result<Vec<BenchmarkRow>, SimError> {
    let scenarios = scenarios(plan)?;
    for s in &scenarios {
        crate::run::preflight(s)?;
    }
    let one = |s: &Scenario| {
        let r = super::need::run_with_need(s);
        done();
        match r {
            Ok((summary, need)) => {
                let mut row = row(s, Ok(summary));
                if row.failed.is_none() {
                    row.need = need;
                }
                row
            }
            Err(e) => row(s, Err(e)),
        }
    };
    #[cfg(feature = "parallel")]
    let rows = {
        use rayon::prelude::*;
        scenarios.par_iter().map(one).collect()
    };
    #[cfg(not(feature = "parallel"))]
    let rows = scenarios.iter().map(one).collect();
    Ok(rows)
}

/// The leaderboard row of one run of the benchmark's scenario `s`.
pub fn row(s: &Scenario, r: Result<RunSummary, SimError>) -> BenchmarkRow {
    use crate::scenario::SubjectKind;
    let (subject, ability) = match s.subject.kind {
        SubjectKind::Resisting => ("resisting", Real::NAN),
        SubjectKind::Recorded => ("recorded", s.subject.ability),
        SubjectKind::Able | SubjectKind::Passive => ("able", s.subject.ability),
    };
    let mut row = BenchmarkRow {
        law: s.controller.law,
        subject: subject.into(),
        ability,
        seed: s.faults.is_random().then_some(s.faults.seed),
        failed: None,
        effort_n_s: Real::NAN,
        assistance_n_s: Real::NAN,
        first_assistance_n_s: Real::NAN,
        rms_error_m: Real::NAN,
        max_error_m: Real::NAN,
        cycles_to_converge: None,
        chatter: false,
        trip: None,
        within_limit: None,
        need: NeedStats::unmeasured(),
    };
    match r {
        Err(e) => row.failed = Some(e.to_string()),
        Ok(sum) => {
            row.trip = sum.supervisor.reason;
            row.chatter = sum.chatter.warning.is_some();
            row.cycles_to_converge = sum.convergence.cycles_to_converge;
            if let (Some(first), Some(last)) = (sum.cycles.first(), sum.cycles.last()) {
                row.effort_n_s = last.effort_integral;
                row.assistance_n_s = last.assistance_integral;
                row.first_assistance_n_s = first.assistance_integral;
                row.rms_error_m = last.rms_position_error_m;
                row.max_error_m = last.max_position_error_m;
                row.within_limit = Some(last.rms_position_error_m <= ERROR_LIMIT_M);
            }
            if !sum.complete {
                row.failed = Some(sum.error.unwrap_or_else(|| "incomplete".into()));
            } else if sum.supervisor.holding() {
                row.failed = Some(format!(
                    "supervisor holding ({})",
                    sum.supervisor.reason.map_or("", FaultReason::name)
                ));
            }
            if row.failed.is_some() {
                row.within_limit = None;
            }
        }
    }
    row
}
