//! `[supervisor]`: the settings of the core [`Supervisor`](cdpr_core::supervisor::Supervisor)
//! in a scenario file.

use crate::SimError;
use cdpr_core::math::{Real, Vector3};
use cdpr_core::supervisor::SupervisorConfig;
use serde::{Deserialize, Serialize};

/// `[supervisor]`, defaults from [`SupervisorConfig::default`].
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisorSection {
    /// Run the supervisor between controller and motors. Default true.
    pub enabled: bool,
    /// The robot measures its cable tensions (load cells): enables the measured-tension
    /// checks. Default true.
    pub tension_sensing: bool,
    /// Largest body speed (m/s). Default 1.5.
    pub max_speed: Real,
    /// Largest angular speed (rad/s). Default 8.
    pub max_angular_speed: Real,
    /// Noise allowance of the jump check (m, rad). Default 0.02.
    pub jump_allowance: Real,
    /// Smallest wrench-closure margin. Default 0.02.
    pub min_closure_margin: Real,
    /// Largest position tracking error (m). Default 0.4.
    pub max_position_error: Real,
    /// Tolerance on measured tensions (N). Default 15.
    pub tension_tolerance: Real,
    /// Measured tension below which a cable counts as slack or snapped (N). Default 2.5.
    pub slack_tension: Real,
    /// Tension rate limit (N/s). Default 50000.
    pub max_tension_rate: Real,
    /// Control periods without a fresh measurement before the watchdog trips. Default 5.
    pub watchdog_periods: u32,
    /// A measurement older than this counts as missing (s). Default 0.1.
    pub max_measurement_age: Real,
    /// Ramp time to the hold (s). Default 0.05.
    pub hold_ramp_time: Real,
    /// Hold stiffness (N/m, N/m, N m/rad). Default [1000, 1000, 10].
    #[serde(deserialize_with = "crate::input::exact")]
    pub hold_stiffness: [Real; 3],
    /// Hold damping (N s/m, N s/m, N m s/rad). Default [150, 150, 1.5].
    #[serde(deserialize_with = "crate::input::exact")]
    pub hold_damping: [Real; 3],
    /// Hold integral gain (N/(m s), N/(m s), N m/(rad s)). Default [5000, 5000, 30].
    #[serde(deserialize_with = "crate::input::exact")]
    pub hold_integral: [Real; 3],
}

impl Default for SupervisorSection {
    fn default() -> Self {
        let c = SupervisorConfig::default();
        Self {
            enabled: true,
            tension_sensing: true,
            max_speed: c.max_speed,
            max_angular_speed: c.max_angular_speed,
            jump_allowance: c.jump_allowance,
            min_closure_margin: c.min_closure_margin,
            max_position_error: c.max_position_error,
            tension_tolerance: c.tension_tolerance,
            slack_tension: c.slack_tension,
            max_tension_rate: c.max_tension_rate,
            watchdog_periods: c.watchdog_periods,
            max_measurement_age: c.max_measurement_age,
            hold_ramp_time: c.hold_ramp_time,
            hold_stiffness: c.hold_stiffness.into(),
            hold_damping: c.hold_damping.into(),
            hold_integral: c.hold_integral.into(),
        }
    }
}

impl SupervisorSection {
    /// The core configuration.
    pub fn config(&self) -> SupervisorConfig {
        SupervisorConfig {
            max_speed: self.max_speed,
            max_angular_speed: self.max_angular_speed,
            jump_allowance: self.jump_allowance,
            min_closure_margin: self.min_closure_margin,
            max_position_error: self.max_position_error,
            tension_tolerance: self.tension_tolerance,
            slack_tension: self.slack_tension,
            max_tension_rate: self.max_tension_rate,
            watchdog_periods: self.watchdog_periods,
            max_measurement_age: self.max_measurement_age,
            hold_ramp_time: self.hold_ramp_time,
            hold_stiffness: Vector3::from(self.hold_stiffness),
            hold_damping: Vector3::from(self.hold_damping),
            hold_integral: Vector3::from(self.hold_integral),
        }
    }

    /// Checks every limit; the error names the field.
    pub fn validate(&self) -> Result<(), SimError> {
        self.config().validate().map_err(|e| SimError::Config {
            field: format!("supervisor.{}", e.field),
            message: format!(
                "{} is invalid: expected {}",
                cdpr_core::math::Short(e.value),
                e.expected
            ),
        })
    }
}
