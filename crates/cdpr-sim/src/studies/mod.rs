//! Studies: many runs on every core, and what they conclude.
//!
//! - [`paper`]: the paper's scenarios and its claims; [`batch`]: runs in parallel;
//! - [`sweep`]: parameter grids; [`workspace`]: maps of the workspace;
//! - [`robustness`]: the fault catalogue and Monte Carlo trials;
//! - [`benchmark`]: the assistance laws side by side, [`need`]: their need-matching;
//!   [`calibration`]: a robot from a session (with a pose sensor), [`self_calibration`]: from
//!   the encoders alone and one known pose, [`calibration_checks`]: bounds, held-out periods
//!   and misfit, [`calibration_model`]: the cable model both fit.

pub mod batch;
pub mod benchmark;
pub mod calibration;
pub mod calibration_checks;
pub mod calibration_model;
pub mod need;
pub mod paper;
pub mod robustness;
pub mod self_calibration;
pub mod sweep;
pub mod workspace;
