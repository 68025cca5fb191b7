//! The sections of a scenario file: `[link]`, `[limits]`, `[trajectory]`, `[controller]`,
//! `[subject]`, `[simulation]`, and the calibration excitation.

#[allow(clippy::wildcard_imports)]
use super::*;

/// `[link]`: the robot link of `cdpr-aan serve`. Its one key of v0.1 and v0.2,
/// `watchdog_periods`, is no longer read: the supervisor's `watchdog_periods` watches the
/// link in every state (one definition), and a file that still sets it is refused with a
/// sentence saying so rather than silently ignored.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct LinkSection {
    /// Removed in v0.3 (see the type's documentation); `None` in every valid file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub watchdog_periods: Option<u32>,
}

/// `[limits]`: a therapist's limits that the control loop enforces (the session store's
/// other limits, the gait period and the dead-zone width, set `trajectory.period` and
/// `controller.gamma`).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct LimitsSection {
    /// Cap (N) on the norm of the assistance wrench beyond weight support
    /// (`cdpr_core::control_loop::cap_assistance`). Default: none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub assistance_cap: Option<Real>,
}

impl LimitsSection {
    /// Whether no limit is set.
    pub fn is_none(&self) -> bool {
        self.assistance_cap.is_none()
    }
}

/// Which desired trajectory.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum TrajectoryKind {
    /// The built-in gait of docs/scenarios.md section 2.
    #[default]
    Gait,
    /// One cycle from a CSV file `t,x,y,phi`.
    Csv,
    /// The excitation of a calibration session (docs/calibration.md): a 3:2 Lissajous
    /// figure about `center` with `amplitude` in x, y and phi (phi at the x frequency).
    Excitation,
}

/// Centre (m) of the default excitation: inside the paper robot's workspace.
pub const EXCITATION_CENTER: [Real; 2] = [-0.05, 0.55];

/// Amplitudes (m, m, rad) of the default excitation.
pub const EXCITATION_AMPLITUDE: [Real; 3] = [0.3, 0.3, 0.3];

/// Default period of the excitation (s): peak speeds of about 0.3 m/s.
pub const EXCITATION_PERIOD: Real = 20.0;

/// `[trajectory]`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectorySection {
    /// `"gait"` (default) or `"csv"`.
    pub kind: TrajectoryKind,
    /// Cycle period (s). Gait default 3 s; for CSV, stretches the file's cycle to this period
    /// (default: the file's own, last time minus first).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub period: Option<Real>,
    /// Hip position (m), gait only. Default [0, 0.94].
    #[serde(with = "cdpr_core::math::exact")]
    pub hip: [Real; 2],
    /// Thigh length `L_T` (m), gait only. Default 0.43.
    pub thigh_length: Real,
    /// Knee to shank centre of mass `d_c` (m), gait only. Default 0.186.
    pub shank_com_distance: Real,
    /// CSV file, relative to the scenario file (csv only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub path: Option<String>,
    /// Excitation only: the centre of the figure (m). Default [-0.05, 0.55].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub center: Option<[Real; 2]>,
    /// Excitation only: amplitudes in x, y (m) and phi (rad). Default [0.3, 0.3, 0.3] (the body turned by 0.3 rad tells its attachment points from the encoders' offsets).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub amplitude: Option<[Real; 3]>,
}

impl Default for TrajectorySection {
    fn default() -> Self {
        let g = Gait::default();
        Self {
            kind: TrajectoryKind::Gait,
            period: None,
            hip: g.hip,
            thigh_length: g.thigh_length,
            shank_com_distance: g.shank_com_distance,
            path: None,
            center: None,
            amplitude: None,
        }
    }
}

/// `[controller]`: the core's [`ControllerConfig`] key for key (its names, its defaults:
/// the paper's Table 1 and docs/scenarios.md section 4, with the file default of
/// `accel_filter_time`), plus where the initial weights come from. Reads and writes as one
/// flat table; derefs to the configuration.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct ControllerSection {
    /// Gains, law and network.
    #[serde(flatten)]
    pub config: ControllerConfig,
    /// Initial weights: `"zero"` (default), a path to a `weights.csv` of an earlier run
    /// (relative to the scenario file), or `"scenario:NAME"` to first run scenario NAME
    /// (built-in or file) and start from its final weights.
    pub initial_weights: String,
}

impl Default for ControllerSection {
    fn default() -> Self {
        Self {
            config: ControllerConfig {
                accel_filter_time: FILE_ACCEL_FILTER_TIME,
                ..ControllerConfig::paper()
            },
            initial_weights: "zero".into(),
        }
    }
}

crate::config_section!(ControllerSection => ControllerConfig);

impl crate::input::Section for ControllerSection {
    type Config = ControllerConfig;
    const EXPECTING: &'static str = "a [controller] table";
    const OWN: &'static [(&'static str, crate::input::Own)] =
        &[("initial_weights", crate::input::Own::String)];
    fn moved(key: &str) -> Option<String> {
        cdpr_core::controller::moved_key(key)
    }
    fn set_own<E: serde::de::Error>(&mut self, key: &str, value: toml::Value) -> Result<(), E> {
        self.initial_weights = crate::input::own_value(key, value)?;
        Ok(())
    }
}

impl ControllerSection {
    /// The core configuration this section describes.
    pub fn config(&self) -> ControllerConfig {
        self.config.clone()
    }
}

/// Subject kinds in files.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum SubjectKind {
    /// `tau_s = 0`.
    Passive,
    /// Opposes a fraction of the desired wrench.
    Resisting,
    /// Produces `ability` times a computed-torque wrench.
    #[default]
    Able,
    /// Replays `ability` times a recorded wrench (a CSV file `t,fx,fy,mz`) by gait phase.
    Recorded,
}

/// `[subject]` (docs/scenarios.md section 5). Keys that do not belong to `kind` are ignored.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SubjectSection {
    /// `"passive"`, `"resisting"`, `"able"` (default) or `"recorded"`.
    pub kind: SubjectKind,
    /// Resisting: fraction of the desired wrench opposed. Default 0.1.
    pub fraction: Real,
    /// Able: ability `beta` (0 passive, 1 walks alone). Recorded: the scale on the
    /// recording (1 replays it as recorded). Default 0.9.
    pub ability: Real,
    /// Recorded: the CSV file of one cycle of the subject's wrench, columns `t,fx,fy,mz`
    /// (s, N, N, N m), relative to the scenario file; stretched to the gait period.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub path: Option<String>,
    /// Able: natural frequency `w_n` (rad/s). Default 10.
    pub natural_frequency: Real,
    /// Able: damping ratio `zeta`. Default 1.
    pub damping_ratio: Real,
}

impl Default for SubjectSection {
    fn default() -> Self {
        Self {
            kind: SubjectKind::Able,
            fraction: 0.1,
            ability: 0.9,
            path: None,
            natural_frequency: 10.0,
            damping_ratio: 1.0,
        }
    }
}

/// `[simulation]` (docs/scenarios.md section 6).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationSection {
    /// Control period `dt` (s), zero-order hold. Default 0.001.
    pub dt: Real,
    /// RK4 steps per control period. Default 1.
    pub rk4_substeps: u32,
    /// `"paper"` or `"bounded"`. Default: chosen by the robot, `"paper"` for 4 cables
    /// and `"bounded"` for 5 to 8 (the paper's eq. (9) needs exactly 4).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tension_method: Option<TensionMethod>,
}

impl Default for SimulationSection {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            rk4_substeps: 1,
            tension_method: None,
        }
    }
}

impl SimulationSection {
    /// The core tension method for a robot with `cables` cables; an explicit `"paper"`
    /// with other than 4 cables is refused with a sentence saying why.
    pub fn method(&self, cables: usize) -> Result<TensionMethod, SimError> {
        match self.tension_method {
            None => Ok(TensionMethod::for_cables(cables)),
            Some(TensionMethod::Bounded) => Ok(TensionMethod::Bounded),
            Some(TensionMethod::Paper) if cables == 4 => Ok(TensionMethod::Paper),
            Some(TensionMethod::Paper) => Err(field_error(
                "simulation.tension_method",
                format!(
                    "\"paper\" needs exactly 4 cables (eq. (9) has a single null vector), but the robot has {cables}: use \"bounded\" or remove the key"
                ),
            )),
        }
    }
}

/// The excitation of a calibration session: `x = c_x + a_x sin(3 w t)`,
/// `y = c_y + a_y sin(2 w t)`, `phi = a_phi sin(3 w t)`, `w = 2 pi / period`, as a periodic
/// spline through 600 points of the cycle.
pub fn excitation(
    center: [Real; 2],
    amplitude: [Real; 3],
    period: Real,
) -> Result<SplineTrajectory, SimError> {
    let n = 600;
    let w = 2.0 * std::f64::consts::PI / period;
    let times: Vec<Real> = (0..=n).map(|i| period * i as Real / n as Real).collect();
    let poses: Vec<[Real; 3]> = times
        .iter()
        .map(|&t| {
            [
                center[0] + amplitude[0] * (3.0 * w * t).sin(),
                center[1] + amplitude[1] * (2.0 * w * t).sin(),
                amplitude[2] * (3.0 * w * t).sin(),
            ]
        })
        .collect();
    SplineTrajectory::from_samples(&times, &poses, "the excitation")
}
