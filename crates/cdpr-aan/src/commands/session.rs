//! A patient's session, as `simulate --patient`, `serve --patient` and `study recovery`
//! make it: the therapist's limits checked and applied (the stricter of the scenario's and
//! the therapist's), the weights to resume from, and the record of the session.

use anyhow::{Context, Result, bail};
use cdpr_core::math::{Real, Short, Wrench};
use cdpr_sim::Scenario;
use cdpr_sim::metrics::DEAD_ZONE_M;
use cdpr_sim::robot_file::RobotFileExt;
use cdpr_sim::run::RunSummary;
use cdpr_store::{Date, LimitName, Limits, NewSession, Store};
use serde_json::json;
use std::path::Path;

/// Shortest and longest gait period (s) a therapist may set: the paper's gait is 3 s; the
/// raw `e_ddot` of the paper's scenarios chatters from 2 s down (docs/scenario.md,
/// "Chatter"), and beyond 10 s a gait cycle is a stand, not a step.
pub const GAIT_PERIOD_RANGE: (Real, Real) = (2.0, 10.0);

/// Narrowest and widest dead zone (m) a therapist may set: from 1 cm (the robot corrects
/// nearly every error) to 15 cm (the shank's own length scale).
pub const DEAD_ZONE_RANGE: (Real, Real) = (0.01, 0.15);

/// Smallest and largest cap (N) on the assistance beyond weight support.
pub const ASSISTANCE_CAP_RANGE: (Real, Real) = (0.1, 500.0);

/// The paper's dead-zone sharpness `gamma` (1/m^3), whose width is [`DEAD_ZONE_M`].
const PAPER_GAMMA: Real = 120.0;
/// The limits in words.
pub fn describe(l: &Limits) -> String {
    let mut parts = Vec::new();
    if let Some(v) = l.gait_period_s {
        parts.push(format!("gait period {} s", Short(v)));
    }
    if let Some(v) = l.dead_zone_width_m {
        parts.push(format!("dead-zone width {} m", Short(v)));
    }
    if let Some(v) = l.assistance_cap_n {
        parts.push(format!("assistance cap {} N", Short(v)));
    }
    if parts.is_empty() {
        "none".into()
    } else {
        parts.join(", ")
    }
}

pub(crate) fn in_range(
    what: &str,
    flag: &str,
    v: Option<f64>,
    (lo, hi): (Real, Real),
    unit: &str,
) -> Result<()> {
    if let Some(v) = v
        && !(v >= lo && v <= hi)
    {
        bail!(
            "{flag} {v} is invalid: the {what} must be {} to {} {unit}",
            Short(lo),
            Short(hi)
        );
    }
    Ok(())
}
/// Each limit given within its range; `flags` names them by their flag, else as limits.
pub fn check_ranges(l: &Limits, flags: bool) -> Result<()> {
    let name = |flag: &'static str| if flags { flag } else { "the limit" };
    in_range(
        "gait period",
        name("--gait-period"),
        l.gait_period_s,
        GAIT_PERIOD_RANGE,
        "s",
    )?;
    in_range(
        "dead-zone width",
        name("--dead-zone-width"),
        l.dead_zone_width_m,
        DEAD_ZONE_RANGE,
        "m",
    )?;
    in_range(
        "assistance cap",
        name("--assistance-cap"),
        l.assistance_cap_n,
        ASSISTANCE_CAP_RANGE,
        "N",
    )
}

/// `scenario` with the patient's limits applied: the gait period sets `trajectory.period`,
/// the dead-zone width sets `controller.gamma` (the width at which `tanh(gamma e^3)` passes
/// what the paper's passes at [`DEAD_ZONE_M`]: `gamma = 120 (0.05 / width)^3`), the
/// assistance cap sets `limits.assistance_cap`, unless the scenario's own cap is stricter
/// (the smaller one applies: a limit only tightens). Each within its range, then validated.
/// Returns the scenario and the limits in force, each with where it came from.
pub fn apply_limits(scenario: &Scenario, limits: &Limits) -> Result<(Scenario, Vec<InForce>)> {
    check_ranges(limits, false)?;
    let mut s = scenario.clone();
    let mut in_force = Vec::new();
    let therapist = |name, value| InForce {
        name,
        value,
        from: "therapist",
        looser: None,
    };
    if let Some(p) = limits.gait_period_s {
        s = s.with_value("trajectory.period", p)?;
        in_force.push(therapist(LimitName::GaitPeriod, p));
    }
    if let Some(w) = limits.dead_zone_width_m {
        s = s.with_value("controller.gamma", dead_zone_gamma(w))?;
        in_force.push(therapist(LimitName::DeadZoneWidth, w));
    }
    let cap = match (scenario.limits.assistance_cap, limits.assistance_cap_n) {
        (Some(own), Some(set)) if own <= set => Some(InForce {
            name: LimitName::AssistanceCap,
            value: own,
            from: "scenario",
            looser: Some(("therapist", set)),
        }),
        (Some(own), Some(set)) => Some(InForce {
            looser: Some(("scenario", own)),
            ..therapist(LimitName::AssistanceCap, set)
        }),
        (None, Some(set)) => Some(therapist(LimitName::AssistanceCap, set)),
        (Some(own), None) => Some(InForce {
            name: LimitName::AssistanceCap,
            value: own,
            from: "scenario",
            looser: None,
        }),
        (None, None) => None,
    };
    if let Some(cap) = cap {
        s.limits.assistance_cap = Some(cap.value);
        s.validate()?;
        in_force.push(cap);
    }
    Ok((s, in_force))
}

/// A limit in force in a session and where it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct InForce {
    /// Which limit.
    pub name: LimitName,
    /// Its value (s, m or N).
    pub value: Real,
    /// `therapist` (the patient's limits) or `scenario` (the scenario's own).
    pub from: &'static str,
    /// The other source's looser value, when both set it.
    pub looser: Option<(&'static str, Real)>,
}

impl InForce {
    /// The limit's unit.
    fn unit(&self) -> &'static str {
        match self.name {
            LimitName::GaitPeriod => "s",
            LimitName::DeadZoneWidth => "m",
            LimitName::AssistanceCap => "N",
        }
    }

    /// What the session's files say of it.
    pub fn to_json(&self) -> serde_json::Value {
        let mut v = json!({"value": self.value, "from": self.from});
        if let Some((who, looser)) = self.looser {
            v[format!("{who}_looser")] = json!(looser);
        }
        v
    }
}

/// The limits in force in words, each with its source: `assistance cap 5 N (scenario's;
/// the therapist's 200 N is looser)`.
pub fn describe_in_force(in_force: &[InForce]) -> String {
    if in_force.is_empty() {
        return "none".into();
    }
    in_force
        .iter()
        .map(|l| {
            let what = match l.name {
                LimitName::GaitPeriod => "gait period",
                LimitName::DeadZoneWidth => "dead-zone width",
                LimitName::AssistanceCap => "assistance cap",
            };
            let looser = l
                .looser
                .map(|(who, v)| format!("; the {who}'s {} {} is looser", Short(v), l.unit()))
                .unwrap_or_default();
            format!(
                "{what} {} {} ({}'s{looser})",
                Short(l.value),
                l.unit(),
                l.from
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The limits in force as the session's files keep them: `{"assistance_cap_n": {"value":
/// 5, "from": "scenario", "therapist_looser": 200}, ...}`.
pub fn in_force_json(in_force: &[InForce]) -> serde_json::Value {
    let key = |n: LimitName| match n {
        LimitName::GaitPeriod => "gait_period_s",
        LimitName::DeadZoneWidth => "dead_zone_width_m",
        LimitName::AssistanceCap => "assistance_cap_n",
    };
    serde_json::Value::Object(
        in_force
            .iter()
            .map(|l| (key(l.name).to_string(), l.to_json()))
            .collect(),
    )
}

/// The dead-zone sharpness `gamma` (1/m^3) of a dead zone `width` m wide.
pub fn dead_zone_gamma(width: Real) -> Real {
    PAPER_GAMMA * (DEAD_ZONE_M / width).powi(3)
}

/// The patient's session, as `simulate --patient` and `serve --patient` prepare it.
pub struct Prepared {
    /// The scenario with the limits applied.
    pub scenario: Scenario,
    /// The weights to start from (`--resume`), else `None` (the scenario's own).
    pub initial_weights: Option<Vec<Wrench>>,
    /// The therapist's limits, if any.
    pub limits: Option<Limits>,
    /// The limits in force and where each came from.
    pub in_force: Vec<InForce>,
    /// The session resumed from (its number among the patient's and its date), if any.
    pub resumed_from: Option<(u32, String)>,
    /// Said when `--resume` found no session to start from (a first visit): the session
    /// starts from zero weights.
    pub fresh_start: Option<String>,
    /// The dead zone's width (m) the session's convergence and time in the dead zone are
    /// measured with: the patient's when set, else [`DEAD_ZONE_M`].
    pub dead_zone_m: Real,
}

/// Prepares a session of `patient` dated `date` on `scenario`: the therapist's limits
/// applied, and with `resume`, the weights of their latest completed, untripped session
/// dated on or before `date` ([`Store::resume_from`]), refused with a sentence when that
/// session ran another robot or law, another network size, or its weights exceed `W_max`;
/// without such a session (a first visit) the session starts from zero weights and
/// [`Prepared::fresh_start`] says so. Everything is checked before any file is touched.
pub fn prepare(
    store: &Store,
    patient: &str,
    scenario: &Scenario,
    resume: bool,
    date: Date,
) -> Result<Prepared> {
    store.patient(patient)?;
    let limits = store
        .limits(patient)?
        .map(|l| l.limits)
        .filter(|l| !l.is_empty());
    let (scenario, in_force) =
        apply_limits(scenario, limits.as_ref().unwrap_or(&Limits::default())).with_context(
            || {
                format!(
                    "the limits of patient {patient} ({}) do not fit scenario `{}`",
                    describe(limits.as_ref().unwrap_or(&Limits::default())),
                    scenario.name
                )
            },
        )?;
    let dead_zone_m = limits
        .as_ref()
        .and_then(|l| l.dead_zone_width_m)
        .unwrap_or(DEAD_ZONE_M);
    let mut initial_weights = None;
    let mut resumed_from = None;
    let mut fresh_start = None;
    if resume {
        let config = scenario.controller.config();
        let neurons = config.neurons();
        let Some(last) = store.resume_from(patient, date)? else {
            fresh_start = Some(format!(
                "--resume: patient {patient} has no completed, untripped session on or before {date} (a first visit): the session starts from zero weights"
            ));
            return Ok(Prepared {
                scenario,
                initial_weights: Some(vec![Wrench::zeros(); neurons]),
                limits,
                in_force,
                resumed_from,
                fresh_start,
                dead_zone_m,
            });
        };
        let d = &last.data;
        let robot = cdpr_sim::run::robot_file(&scenario)?.to_commented_toml();
        let law = scenario.controller.law.name();
        if d.robot_toml != robot {
            bail!(
                "--resume refused: patient {patient}'s last session ({}, session {}) ran another robot than scenario `{}`'s; its weights do not fit this one",
                d.date,
                last.number,
                scenario.name
            );
        }
        if d.law != law {
            bail!(
                "--resume refused: patient {patient}'s last session ({}, session {}) ran the {} law, scenario `{}` runs the {law} law",
                d.date,
                last.number,
                d.law,
                scenario.name
            );
        }
        let w = cdpr_sim::weights::parse(&d.final_weights, &format!("of session {}", last.number), neurons)
            .with_context(|| format!("--resume refused: the weights of patient {patient}'s last session do not fit scenario `{}`", scenario.name))?;
        let norm = w.iter().map(|v| v.norm_squared()).sum::<Real>().sqrt();
        if !(norm <= config.w_max) {
            bail!(
                "--resume refused: the weights of patient {patient}'s last session ({}, session {}) have |W| = {}, beyond the bound W_max = {} of scenario `{}`",
                d.date,
                last.number,
                Short(norm),
                Short(config.w_max),
                scenario.name
            );
        }
        initial_weights = Some(w);
        resumed_from = Some((last.number, d.date.clone()));
    }
    Ok(Prepared {
        scenario,
        initial_weights,
        limits,
        in_force,
        resumed_from,
        fresh_start,
        dead_zone_m,
    })
}

/// What a session record needs besides the run: who, when, what made it.
#[derive(Clone, Copy, Debug)]
pub struct Recording<'a> {
    /// The patient.
    pub patient: &'a str,
    /// The session's date.
    pub date: Date,
    /// `simulate` or `serve`.
    pub source: &'a str,
    /// The control period (s): a cycle lasts its samples times `dt`.
    pub dt: Real,
    /// Per-cycle time with the position error inside the dead-zone tunnel (s), when
    /// measured.
    pub dead_zone: Option<&'a [Real]>,
    /// The therapist limits the session ran under.
    pub limits: Option<&'a Limits>,
    /// The limits in force and where each came from.
    pub in_force: &'a [InForce],
}

/// The session record of a run: what `simulate` and `serve` both store.
pub fn session_of(
    rec: &Recording<'_>,
    summary: &RunSummary,
    scenario_toml: &str,
    robot_toml: &str,
    folder: Option<&Path>,
) -> Result<NewSession> {
    let cycles = summary
        .cycles
        .iter()
        .enumerate()
        .map(|(i, c)| {
            Ok(cdpr_store::CycleRecord {
                cycle: c.cycle,
                samples: c.samples,
                duration_s: c.samples as Real * rec.dt,
                effort_n_s: c.effort_integral,
                weight_support_n_s: c.weight_support_integral,
                assistance_n_s: c.assistance_integral,
                nn_effort_n_s: c.nn_effort_integral,
                rms_position_error_m: c.rms_position_error_m,
                max_position_error_m: c.max_position_error_m,
                dead_zone_s: rec.dead_zone.and_then(|d| d.get(i).copied()),
                metrics_json: serde_json::to_string(c)?,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let weights_norm = summary
        .final_weights
        .iter()
        .map(|v| v.norm_squared())
        .sum::<Real>()
        .sqrt();
    Ok(NewSession {
        patient: rec.patient.into(),
        date: rec.date.to_string(),
        recorded_at: cdpr_store::utc_now_rfc3339(),
        source: rec.source.into(),
        scenario_name: summary.scenario.clone(),
        scenario_toml: scenario_toml.into(),
        robot_toml: robot_toml.into(),
        law: summary.law.name().into(),
        cables: summary.cables as u32,
        neurons: summary.final_weights.len() as u32,
        complete: summary.complete,
        trips: u32::from(summary.supervisor.tripped_at_s.is_some()),
        trip: summary.supervisor.trip_phrase(),
        cycles_to_converge: summary.convergence.cycles_to_converge,
        final_weights: cdpr_sim::weights::to_csv(&summary.final_weights),
        weights_norm,
        folder: folder.map(|f| {
            std::path::absolute(f)
                .unwrap_or_else(|_| f.to_path_buf())
                .display()
                .to_string()
        }),
        summary_json: serde_json::to_string(summary)?,
        limits_json: (rec.limits.is_some() || !rec.in_force.is_empty()).then(|| {
            let l = rec.limits.cloned().unwrap_or_default();
            json!({
                "gait_period_s": l.gait_period_s,
                "dead_zone_width_m": l.dead_zone_width_m,
                "assistance_cap_n": l.assistance_cap_n,
                "in_force": in_force_json(rec.in_force),
            })
            .to_string()
        }),
        cycles,
    })
}

/// Records the session of a published run folder `dir` into `store`: the folder's
/// `scenario.toml` and `robot.toml` (the texts as the run used them), the summary and the
/// final weights. What `serve --patient` calls once its folder is published, with what
/// serve has (`source = "serve"`, its `dt`, no dead-zone times). Returns the session's
/// number among the patient's.
pub fn record_folder(
    store: &mut Store,
    rec: &Recording<'_>,
    summary: &RunSummary,
    dir: &Path,
) -> Result<u32> {
    let read = |name: &str| {
        std::fs::read_to_string(dir.join(name)).with_context(|| {
            format!(
                "cannot read {} to record the session",
                dir.join(name).display()
            )
        })
    };
    let session = session_of(
        rec,
        summary,
        &read("scenario.toml")?,
        &read("robot.toml")?,
        Some(dir),
    )?;
    Ok(store.record_session(&session)?.1)
}
