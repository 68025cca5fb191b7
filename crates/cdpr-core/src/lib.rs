//! # cdpr-core
//!
//! The real-time core of **cdpr-aan**: the model of a planar cable-driven parallel robot
//! (CDPR), the distribution of a commanded wrench over positive cable tensions, the bounded
//! assist-as-needed (AAN) controller with its adaptive RBF network of Jabbari Asl & Yoon,
//! and the supervisor that stands between controller and motors.
//!
//! The robot obeys the paper's eq. (1),
//!
//! ```text
//! M q_ddot + G + F_d q_dot + F_s(q_dot) + T_d = tau_s - J(q)^T tau,
//! ```
//!
//! and the controller commands `tau0` (eq. (10)), realised by tensions
//! `tau = (J^T)^+ tau0 + alpha n` (eq. (9)), `tau_min <= tau <= tau_max`.
//!
//! Promises of this crate: no I/O, no clock (time comes in as an argument), no allocation
//! on the per-step path (every buffer is allocated at construction), fixed-size nalgebra
//! types, typed errors, and state that can be saved and restored.
//!
//! ```
//! use cdpr_core::prelude::*;
//! let robot = CableRobot::paper();
//! let kin = robot.kinematics(&Pose::new(0.0, 0.5, 0.0)).unwrap();
//! // hold the 6 kg body still: the cables must apply +G, i.e. tau0 = -G.
//! let sol = distribute(&kin, &(-robot.gravity_wrench()), 5.0, 400.0, TensionMethod::Bounded).unwrap();
//! assert!((kin.cable_wrench(&sol.tensions) - robot.gravity_wrench()).norm() < 1e-9);
//! ```

pub mod closure;

/// A configuration field with a bad value: the one error every core configuration's
/// `validate` returns. Displayed as ``section.field = value is invalid: expected ...``.
#[derive(Clone, Debug, thiserror::Error, PartialEq)]
#[error("`{section}.{field}` = {} is invalid: expected {expected}", crate::math::Short(*.value))]
pub struct ConfigError {
    /// The configuration (`controller`, `supervisor`, `robot`), as in the files' sections.
    pub section: &'static str,
    /// The field's name, as in the files.
    pub field: &'static str,
    /// The offending value.
    pub value: math::Real,
    /// What the field must be.
    pub expected: &'static str,
}
pub mod control_loop;
pub mod controller;
pub mod estimate;
pub mod math;
pub mod robot;
pub mod supervisor;
pub mod tension;

use thiserror::Error;

/// A robot description that is not physical.
#[derive(Clone, Copy, Debug, Error, PartialEq)]
pub enum ModelError {
    /// The robot needs at least 4 cables to control x, y and phi with positive tensions.
    #[error("a planar robot needs at least 4 cables, this one has {0}")]
    TooFewCables(usize),
    /// A description with another number of cables than the robot built from it.
    #[error("the robot describes {described} cables but was built for {built}")]
    CableCount {
        /// Cables in the description.
        described: usize,
        /// Cables of the robot type.
        built: usize,
    },
    /// A parameter outside its range.
    #[error("robot parameter `{name}` = {} is invalid: expected {expected}", math::Short(*.value))]
    Parameter {
        /// Field name.
        name: &'static str,
        /// Offending value.
        value: f64,
        /// What it must be.
        expected: &'static str,
    },
    /// Two anchors at the same place.
    #[error("anchors of cables {first} and {second} coincide")]
    CoincidentAnchors {
        /// First cable (1-based).
        first: usize,
        /// Second cable (1-based).
        second: usize,
    },
    /// An anchor or attachment coordinate is NaN, infinite or beyond
    /// [`robot::MAX_COORDINATE`].
    #[error(
        "cable {cable} has an anchor or attachment coordinate that is not a finite number within 1000 m of the origin"
    )]
    GeometryOutOfRange {
        /// Cable (1-based).
        cable: usize,
    },
    /// A pose with a NaN or infinite coordinate: whatever computed it diverged.
    #[error("the pose is not finite (NaN or infinite): the computation that produced it diverged")]
    NonFinitePose,
    /// A cable of zero length at some pose.
    #[error("cable {cable} has zero length at pose ({:.6}, {:.6}, {:.6})", .pose[0], .pose[1], .pose[2])]
    ZeroLengthCable {
        /// Cable (1-based).
        cable: usize,
        /// The pose (m, m, rad).
        pose: [f64; 3],
    },
}

/// The names most users need.
pub mod prelude {
    pub use crate::ModelError;
    pub use crate::closure::{CableSet, TensionFactor, tension_factor};
    pub use crate::control_loop::{
        ControlLoop, LoopConfig, PeriodError, PeriodInput, PeriodOutput, PeriodReport,
        TimedMeasurement,
    };
    pub use crate::controller::{
        ControlLaw, ControlOutput, Controller, ControllerConfig, ControllerState, DesiredState,
        Measurement,
    };
    pub use crate::estimate::{EstimateError, EstimatorConfig, LengthEstimator};
    pub use crate::math::*;
    pub use crate::robot::{Cable, CableRobot, Kinematics};
    pub use crate::supervisor::{FaultReason, Supervisor, SupervisorConfig, SupervisorState};
    pub use crate::tension::{
        TensionMethod, TensionSolution, distribute, distribute_excluding, is_wrench_closure,
        null_vector,
    };
}

/// The README's Rust example, compiled and run as a doctest so it cannot drift.
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
pub struct ReadmeDoctests;
