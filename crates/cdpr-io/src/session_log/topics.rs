//! The five topics of a session log as types: what `serve` writes, what the view and a
//! reader read, and (through `schemars`) the JSON schema each MCAP channel carries. One
//! definition: a field added here is in the file, in its schema and in the reader at once.

use crate::runtime::PeriodRecord;
use cdpr_core::math::Vector3;
use schemars::JsonSchema;
use serde::{Deserialize, Deserializer, Serialize};

/// `/measurement`: what the robot reported, or the pose estimated from its cable lengths.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(deny_unknown_fields)]
pub struct MeasurementTopic {
    /// Session time (s).
    pub t: f64,
    /// The robot's sequence number of the measurement used; null when none arrived.
    pub sequence: Option<u32>,
    /// Measured pose x, y, phi (m, m, rad), or the pose estimated from cable lengths when
    /// the robot sends lengths; null when no measurement arrived, an element null when the
    /// robot sent a number that is not finite.
    #[serde(deserialize_with = "floats_or_none")]
    #[schemars(with = "Option<[Option<f64>; 3]>")]
    pub pose: Option<[f64; 3]>,
    /// Measured (or estimated) twist (m/s, m/s, rad/s); null when no measurement arrived.
    #[serde(deserialize_with = "floats_or_none")]
    #[schemars(with = "Option<[Option<f64>; 3]>")]
    pub twist: Option<[f64; 3]>,
    /// Measured cable tensions (N), cable 1 first; null when none came with the
    /// measurement (no load cells, or none yet: an emulated robot's first period).
    #[serde(deserialize_with = "float_vec_or_none")]
    #[schemars(with = "Option<Vec<Option<f64>>>", length(min = 4, max = 8))]
    pub measured_tensions: Option<Vec<f64>>,
    /// Measured cable lengths (m), cable 1 first, when the robot sends lengths (then `pose`
    /// and `twist` are estimated from them); null when it sends a pose. Not in logs
    /// written before 2026-12-16, which read it as null (the one field not required: [`OPTIONAL_FIELDS`]).
    #[serde(default, deserialize_with = "float_vec_or_none")]
    #[schemars(with = "Option<Vec<Option<f64>>>", length(min = 4, max = 8))]
    pub lengths: Option<Vec<f64>>,
    /// Whether `pose` and `twist` came from the robot's pose sensor (`true`), or were
    /// estimated from its cable lengths (`false`); null when no pose came. A calibration
    /// reads only a sensor's pose as a pose (an estimate is the drawings' own). Not in logs
    /// written before 2026-12-22, which read it as null ([`OPTIONAL_FIELDS`]).
    #[serde(default)]
    pub pose_measured: Option<bool>,
}

/// `/desired`: the reference of the period.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(deny_unknown_fields)]
pub struct DesiredTopic {
    /// Session time (s).
    pub t: f64,
    /// Trajectory time (s): it advances only while the law controls.
    pub trajectory_time: f64,
    /// Desired pose (m, m, rad).
    #[serde(deserialize_with = "floats")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub pose: [f64; 3],
    /// Desired velocity (m/s, m/s, rad/s).
    #[serde(deserialize_with = "floats")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub velocity: [f64; 3],
    /// Desired acceleration (m/s^2, m/s^2, rad/s^2).
    #[serde(deserialize_with = "floats")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub acceleration: [f64; 3],
}

/// `/control`: the law's output (eqs. 10 and 23) and its errors (eq. 3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(deny_unknown_fields)]
pub struct ControlTopic {
    /// Session time (s).
    pub t: f64,
    /// Whether the law commanded this period: false while the supervisor holds, while it
    /// approaches the start in `ready`, and in a period without a measurement (the last
    /// command is repeated). While false, the fields below keep the law's last values.
    pub controlled: bool,
    /// The wrench the law asks for, tau0 (N, N, N m).
    #[serde(deserialize_with = "floats")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub tau0: [f64; 3],
    /// The network's estimate f_hat (N, N, N m).
    #[serde(deserialize_with = "floats")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub f_hat: [f64; 3],
    /// Tracking error e = q - q_d (m, m, rad).
    #[serde(deserialize_with = "floats")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub error: [f64; 3],
    /// Error rate e_dot (m/s, m/s, rad/s).
    #[serde(deserialize_with = "floats")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub error_rate: [f64; 3],
    /// Frobenius norm |W|_F of the network's weights (in f_hat's units, N and N m, as
    /// `timeseries.csv`'s `w_hat_norm`).
    #[serde(deserialize_with = "float")]
    #[schemars(with = "Option<f64>")]
    pub weight_norm: f64,
}

/// `/tensions`: what was sent to the motors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(deny_unknown_fields)]
pub struct TensionsTopic {
    /// Session time (s).
    pub t: f64,
    /// Commanded tensions (N), cable 1 first.
    #[serde(deserialize_with = "float_vec")]
    #[schemars(with = "Vec<Option<f64>>", length(min = 4, max = 8))]
    pub tensions: Vec<f64>,
    /// Whether the distribution clamped a tension at its limit.
    pub saturated: bool,
    /// Whether the tension rate limit bound a cable.
    pub rate_limited: bool,
}

/// `/supervisor`: the supervisor's state, its trip, and the period's timing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[schemars(deny_unknown_fields)]
pub struct SupervisorTopic {
    /// Session time (s).
    pub t: f64,
    /// The supervisor's state (`running`, `holding`, ...).
    pub state: String,
    /// The reason of a trip in this period, named once per trip (as summary.json's
    /// transitions); null in every other period.
    pub tripped: Option<String>,
    /// Cables (1-based) the supervisor counts as failed.
    pub failed_cables: Vec<usize>,
    /// The tension factor (0 to 1, `closure_margin` as in summary.json) of the measured
    /// pose over the remaining cables; null when not checked this period.
    pub closure_margin: Option<f64>,
    /// How late the period woke (us).
    pub wake_us: f64,
    /// The period's computation (us).
    pub compute_us: f64,
    /// Command sent to its echo (us); null without an echo.
    pub round_trip_us: Option<f64>,
}

/// One period of a session: a message on each of the five topics.
#[derive(Clone, Debug, PartialEq)]
pub struct SessionPeriod {
    /// `/measurement`.
    pub measurement: MeasurementTopic,
    /// `/desired`.
    pub desired: DesiredTopic,
    /// `/control`.
    pub control: ControlTopic,
    /// `/tensions`.
    pub tensions: TensionsTopic,
    /// `/supervisor`.
    pub supervisor: SupervisorTopic,
}

/// The topics in the order a period writes them (a reader starts a period at the first).
pub const TOPICS: [&str; 5] = [
    "/measurement",
    "/desired",
    "/control",
    "/tensions",
    "/supervisor",
];

/// The JSON schema (draft 2020-12) of a topic's messages, generated from its type; `None`
/// for a name that is not one of [`TOPICS`]. Every field is required, null where the type
/// allows it (the writer always writes every field), but [`OPTIONAL_FIELDS`].
pub fn topic_schema(topic: &str) -> Option<serde_json::Value> {
    let schema = match topic {
        "/measurement" => schemars::schema_for!(MeasurementTopic),
        "/desired" => schemars::schema_for!(DesiredTopic),
        "/control" => schemars::schema_for!(ControlTopic),
        "/tensions" => schemars::schema_for!(TensionsTopic),
        "/supervisor" => schemars::schema_for!(SupervisorTopic),
        _ => return None,
    };
    let mut schema = schema.to_value();
    // schemars' own `required` would also forbid null: list the names instead
    let required: Vec<serde_json::Value> = schema["properties"]
        .as_object()
        .map(|p| {
            p.keys()
                .filter(|k| !OPTIONAL_FIELDS.contains(&k.as_str()))
                .map(|k| serde_json::Value::String(k.clone()))
                .collect()
        })
        .unwrap_or_default();
    schema["required"] = serde_json::Value::Array(required);
    Some(schema)
}

/// Fields a message may lack: `lengths`, which logs written before 2026-12-16 do not have.
pub const OPTIONAL_FIELDS: [&str; 2] = ["lengths", "pose_measured"];

impl SessionPeriod {
    /// The messages of one period record.
    pub fn of<const N: usize>(r: &PeriodRecord<N>) -> Self {
        let v3 = |v: &Vector3| [v.x, v.y, v.z];
        let t = r.time;
        Self {
            measurement: MeasurementTopic {
                t,
                sequence: r.sequence,
                pose: r.measurement.map(|m| v3(&m.pose)),
                twist: r.measurement.map(|m| v3(&m.velocity)),
                measured_tensions: r.measured_tensions.map(|m| m.as_slice().to_vec()),
                lengths: r.lengths.map(|l| l.as_slice().to_vec()),
                pose_measured: r
                    .measurement
                    .map(|_| r.robot_flags & crate::protocol::FLAG_POSE != 0),
            },
            desired: DesiredTopic {
                t,
                trajectory_time: r.trajectory_time,
                pose: v3(&r.desired.pose),
                velocity: v3(&r.desired.velocity),
                acceleration: v3(&r.desired.acceleration),
            },
            control: ControlTopic {
                t,
                controlled: r.report.controlled,
                tau0: v3(&r.control.tau0),
                f_hat: v3(&r.control.f_hat),
                error: v3(&r.control.error),
                error_rate: v3(&r.control.error_rate),
                weight_norm: r.control.weight_norm,
            },
            tensions: TensionsTopic {
                t,
                tensions: r.tensions.as_slice().to_vec(),
                saturated: r.report.saturated,
                rate_limited: r.report.rate_limited,
            },
            supervisor: SupervisorTopic {
                t,
                state: r.report.state.name().to_string(),
                tripped: r.report.tripped.map(|f| f.name().to_string()),
                failed_cables: r.report.failed_cables.numbers().collect(),
                closure_margin: r.report.closure_margin,
                wake_us: r.wake_ns as f64 / 1e3,
                compute_us: r.compute_ns as f64 / 1e3,
                round_trip_us: r.round_trip_ns.map(|n| n as f64 / 1e3),
            },
        }
    }

    /// Each topic's message as JSON, in [`TOPICS`]' order.
    pub fn messages(&self) -> [(&'static str, Result<Vec<u8>, serde_json::Error>); 5] {
        [
            (TOPICS[0], serde_json::to_vec(&self.measurement)),
            (TOPICS[1], serde_json::to_vec(&self.desired)),
            (TOPICS[2], serde_json::to_vec(&self.control)),
            (TOPICS[3], serde_json::to_vec(&self.tensions)),
            (TOPICS[4], serde_json::to_vec(&self.supervisor)),
        ]
    }
}

// JSON has no NaN: serde_json writes a non-finite number as null, and these read it back as
// NaN (a pose the robot sent as NaN stays a gap in a plot, never an unreadable period).

fn float<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

fn floats<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
    Ok(<[Option<f64>; 3]>::deserialize(d)?.map(|v| v.unwrap_or(f64::NAN)))
}

fn floats_or_none<'de, D: Deserializer<'de>>(d: D) -> Result<Option<[f64; 3]>, D::Error> {
    Ok(Option::<[Option<f64>; 3]>::deserialize(d)?.map(|a| a.map(|v| v.unwrap_or(f64::NAN))))
}

fn float_vec<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    Ok(Vec::<Option<f64>>::deserialize(d)?
        .into_iter()
        .map(|v| v.unwrap_or(f64::NAN))
        .collect())
}

fn float_vec_or_none<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<f64>>, D::Error> {
    Ok(Option::<Vec<Option<f64>>>::deserialize(d)?
        .map(|a| a.into_iter().map(|v| v.unwrap_or(f64::NAN)).collect()))
}
