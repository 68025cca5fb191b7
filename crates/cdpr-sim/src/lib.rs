//! # cdpr-sim
//!
//! The simulator around the [`cdpr_core`] controller: it plays the robot (eq. (1) by RK4)
//! and the patient (subject models), feeds the very controller, tension distribution and
//! supervisor a real robot would run, and measures what happens.
//!
//! - [`trajectory`]: the built-in gait (docs/scenarios.md section 2) and CSV cycles by periodic spline;
//! - [`subject`]: passive, resisting and able subjects (docs/scenarios.md section 5);
//! - [`plant`]: RK4 with zero-order hold and the Jacobian per stage (docs/scenarios.md section 6);
//! - [`scenario`]: TOML scenarios, the built-in `sim1`, `sim2`, `sim3` (docs/scenarios.md section 7);
//! - [`simulation`]: the control loop and [`run`](crate::run::run) with per-cycle metrics;
//! - [`faults`] and [`supervision`]: fault injection and the supervisor's settings;
//! - [`batch`], [`sweep`], [`workspace`], [`robustness`]: many runs on every core.
//!
//! The rooms: [`engine`] (the robot, the patient and the measurements), [`formats`] (the
//! files a user writes and reads), [`studies`] (many runs and their conclusions), and
//! [`run`], which resolves a scenario into an engine and runs it.

pub mod engine;
pub mod formats;
pub mod run;
pub mod studies;

// every module keeps its short path (`cdpr_sim::plant`, `cdpr_sim::scenario`, ...)
pub use engine::{
    actuators, emulator, faults, metrics, plant, rng, sensors, simulation, subject, trajectory,
};
pub use formats::{input, robot_file, scenario, supervision, timeseries, weights};
pub use studies::{
    batch, benchmark, calibration, calibration_checks, calibration_model, need, paper, robustness,
    self_calibration, sweep, workspace,
};

pub use cdpr_core;
pub use run::{RunOptions, run};
pub use scenario::Scenario;

use cdpr_core::math::Short;
use thiserror::Error;

/// Largest input file (scenario, robot, trajectory CSV, weights) read, in bytes: far above
/// any real one, and a bound on what a wrong path (`/dev/zero`, a disk image) can cost.
pub const MAX_INPUT_BYTES: u64 = 256 * 1024 * 1024;

/// Reads an input file as text: it must be a regular file of at most [`MAX_INPUT_BYTES`]; a
/// UTF-8 byte-order mark is dropped. `what` names it in errors ("robot file").
pub fn read_input(path: &std::path::Path, what: &str) -> Result<String, SimError> {
    use std::io::Read;
    let shown = path.display().to_string();
    let fail = |message: String| SimError::File {
        path: shown.clone(),
        message,
    };
    let meta = std::fs::metadata(path).map_err(|e| fail(format!("cannot read the {what}: {e}")))?;
    if !meta.is_file() {
        return Err(fail(format!("the {what} is not a regular file")));
    }
    if meta.len() > MAX_INPUT_BYTES {
        return Err(fail(format!(
            "the {what} has {} bytes, more than the {} MB limit",
            meta.len(),
            MAX_INPUT_BYTES / (1024 * 1024)
        )));
    }
    let file =
        std::fs::File::open(path).map_err(|e| fail(format!("cannot read the {what}: {e}")))?;
    let mut bytes = Vec::new();
    file.take(MAX_INPUT_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| fail(format!("cannot read the {what}: {e}")))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        fail(format!(
            "the {what} is not UTF-8 text (byte {})",
            e.utf8_error().valid_up_to()
        ))
    })?;
    Ok(text
        .strip_prefix('\u{feff}')
        .map(str::to_string)
        .unwrap_or(text))
}

impl From<cdpr_core::ConfigError> for SimError {
    /// A core configuration's bad field as a scenario field: `controller.rho` `1000 is
    /// invalid: expected ...` (the one format of a bad value).
    fn from(e: cdpr_core::ConfigError) -> Self {
        SimError::Config {
            field: format!("{}.{}", e.section, e.field),
            message: format!("{} is invalid: expected {}", Short(e.value), e.expected),
        }
    }
}

/// Everything that can go wrong in a simulation, with a message naming the culprit.
#[derive(Debug, Error)]
pub enum SimError {
    /// A file could not be read or parsed (the message carries the line for TOML).
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// A configuration field with a bad value.
    #[error("scenario field `{field}` {message}")]
    Config {
        /// Dotted field name.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// The robot is not physical.
    #[error(transparent)]
    Model(#[from] cdpr_core::ModelError),
    /// The robot file has an unsupported number of cables.
    #[error("the robot has {0} cables; 4 to 8 are supported")]
    CableCount(usize),
    /// A bad trajectory (file, samples).
    #[error("{0}")]
    Trajectory(String),
    /// A bad recorded subject (file, samples).
    #[error("{0}")]
    Subject(String),
    /// The desired trajectory leaves the wrench-closure workspace.
    #[error("the desired trajectory leaves the wrench-closure workspace at t = {t:.3} s, pose ({} m, {} m, {} rad)", Short(.pose[0]), Short(.pose[1]), Short(.pose[2]))]
    OutsideWorkspace {
        /// First time outside (s).
        t: f64,
        /// The pose there.
        pose: [f64; 3],
    },
    /// A bad weights file.
    #[error("{0}")]
    Weights(String),
    /// Initial weights that do not fit the controller (another number of neurons).
    #[error("initial weights: {source}")]
    InitialWeights {
        /// Why the controller refused them.
        #[source]
        source: cdpr_core::controller::StateError,
    },
    /// Neither a built-in scenario nor a file.
    #[error("unknown scenario `{0}`: not a built-in (sim1, sim2, sim3) and no such file")]
    UnknownScenario(String),
    /// A control period failed midway (unsupervised runs stop on it).
    #[error("the simulation failed at t = {t:.3} s: {source}")]
    Period {
        /// Time (s).
        t: f64,
        /// Why.
        #[source]
        source: cdpr_core::control_loop::PeriodError,
    },
    /// The plant state became NaN or infinite.
    #[error("the simulation diverged at t = {t:.3} s (pose before: {} m, {} m, {} rad; the state became non-finite or left the 1 km frame bound): try a smaller `simulation.dt`, gentler gains (`controller.kp`, `controller.kd`, `controller.adaptation_gain`) or a smaller subject or disturbance wrench", Short(.pose[0]), Short(.pose[1]), Short(.pose[2]))]
    Diverged {
        /// Time (s).
        t: f64,
        /// The last finite pose.
        pose: [f64; 3],
    },
    /// A scenario or option that cannot work with this robot.
    #[error("{0}")]
    Loop(#[from] cdpr_core::control_loop::LoopError),
    /// An output could not be written.
    #[error("{0}")]
    Output(String),
}
