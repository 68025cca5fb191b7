//! The controller's gains and parameters (`[controller]` of a scenario file) and their checks.

use super::*;

/// Most neurons of the network (each has 10 inputs and 3 weights): a bound on what a
/// configuration may allocate.
pub const MAX_NEURONS: usize = 1000;

/// The `e_ddot` low-pass time constant (s) of a scenario file's `[controller]` that does
/// not set `accel_filter_time`. Measured (docs/scenario.md, "Chatter"): on the paper's gait
/// it changes sim1's last-cycle RMS error by 1e-5 m; on two user gaits it removes the chatter
/// (p99 tension rate 8-22 N/ms down to under 1.6 N/ms) and lowers the error by 7-9%. The
/// paper's scenarios, and [`ControllerConfig::paper`], keep 0.
pub const FILE_ACCEL_FILTER_TIME: Real = 0.005;

#[cfg(feature = "serde")]
fn file_accel_filter_time() -> Real {
    FILE_ACCEL_FILTER_TIME
}

/// Gains and parameters of the controller, defaults from the paper's Table 1 and
/// docs/scenarios.md section 4. Units follow from `tau0` in (N, N, N m) and errors in
/// (m, m, rad). With the `serde` feature this is the `[controller]` section of a scenario
/// file, key for key (docs/scenario.md).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
pub struct ControllerConfig {
    /// Control law: `"aan"` (eq. 10), `"pd"` (eq. 23), `"adaptive"`, `"error_learning"`,
    /// `"path_tunnel"`, `"weight_support"`, `"force_field"` or `"minimal_aan"`
    /// (docs/laws.md). Default: [`ControlLaw::Aan`].
    pub law: ControlLaw,
    /// `eta` of the filtered error `r = e_dot + eta e` (1/s). Default 0.4.
    pub eta: Real,
    /// Dead-zone sharpness `gamma` of `tanh(gamma x^3)` (1/m^3 for positions). Default 120.
    pub gamma: Real,
    /// Diagonal of `K_p` (N, N, N m). Default (50, 50, 0.2).
    #[cfg_attr(feature = "serde", serde(with = "crate::math::exact"))]
    pub kp: Vector3,
    /// Diagonal of `K_d` (N, N, N m). Default (150, 150, 1).
    #[cfg_attr(feature = "serde", serde(with = "crate::math::exact"))]
    pub kd: Vector3,
    /// Adaptation gain: `Gamma = adaptation_gain I` (eq. (12)). Default 12.
    pub adaptation_gain: Real,
    /// Forgetting factor `rho` of eq. (12) (dimensionless; `W` decays as `exp(-rho Gamma t)`
    /// when `r = 0`). Default 1e-4 (sim1); sim2 and sim3 use 0.1.
    pub rho: Real,
    /// Number of neurons `L`, their centres evenly spaced in `centre_range`. Default 9.
    pub neurons: usize,
    /// Range the centres are evenly spaced in, the same for all 10 inputs. Default [-7, 7].
    #[cfg_attr(feature = "serde", serde(with = "crate::math::exact"))]
    pub centre_range: [Real; 2],
    /// Explicit centres, one per neuron (overrides `neurons` and `centre_range`).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub centres: Option<Vec<Real>>,
    /// Variance `p` of every neuron's Gaussian, the same for all inputs. Default 50.
    pub width: Real,
    /// Bound `W_max` on `|W|_F` enforced by the projection. Default 150.
    pub w_max: Real,
    /// Projection boundary-layer width `epsilon` in (0, 1]. Default 0.1.
    pub epsilon: Real,
    /// Time constant (s) of a first-order low-pass filter on the backward-difference
    /// `e_ddot` fed to the network; 0 feeds it raw (the paper, docs/scenarios.md section 4).
    /// [`ControllerConfig::paper`] has 0; a file that omits the key gets
    /// [`FILE_ACCEL_FILTER_TIME`]. A real robot with velocity noise wants a few ms: the
    /// difference amplifies noise by `1/dt`.
    #[cfg_attr(feature = "serde", serde(default = "file_accel_filter_time"))]
    pub accel_filter_time: Real,
    /// Fraction `s` of the model's weight `G` that the laws other than `aan` and `pd` hold
    /// (`tau0` includes `-s G`), a per-patient setting. Default: the law's
    /// ([`ControllerConfig::support_fraction`]).
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub weight_support: Option<Real>,
    /// `[controller.adaptive]`: the `adaptive` law's settings (docs/laws.md).
    pub adaptive: AdaptiveSettings,
    /// `[controller.error_learning]`: the `error_learning` law's settings.
    pub error_learning: ErrorLearningSettings,
    /// `[controller.path_tunnel]`: the `path_tunnel` law's settings.
    pub path_tunnel: PathTunnelSettings,
    /// `[controller.force_field]`: the `force_field` law's settings.
    pub force_field: ForceFieldSettings,
    /// `[controller.minimal_aan]`: the `minimal_aan` law's settings.
    pub minimal_aan: MinimalAanSettings,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self::paper()
    }
}

impl ControllerConfig {
    /// The paper's Table 1 with docs/scenarios.md section 4's network (sim1's `rho = 1e-4`).
    pub fn paper() -> Self {
        Self {
            law: ControlLaw::Aan,
            eta: 0.4,
            gamma: 120.0,
            kp: Vector3::new(50.0, 50.0, 0.2),
            kd: Vector3::new(150.0, 150.0, 1.0),
            adaptation_gain: 12.0,
            rho: 1e-4,
            neurons: 9,
            centre_range: [-7.0, 7.0],
            centres: None,
            width: 50.0,
            w_max: 150.0,
            epsilon: 0.1,
            accel_filter_time: 0.0,
            weight_support: None,
            adaptive: AdaptiveSettings::default(),
            error_learning: ErrorLearningSettings::default(),
            path_tunnel: PathTunnelSettings::default(),
            force_field: ForceFieldSettings::default(),
            minimal_aan: MinimalAanSettings::default(),
        }
    }

    /// The centre of each neuron: the explicit `centres`, or `neurons` evenly spaced in
    /// `centre_range`.
    pub fn centres(&self) -> Vec<Real> {
        match &self.centres {
            Some(c) => c.clone(),
            None => even_centres(self.neurons, self.centre_range[0], self.centre_range[1]),
        }
    }

    /// Checks every field; the error names the first bad one and its value.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let positive = |field: &'static str, v: Real| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ConfigError {
                    section: "controller",
                    field,
                    value: v,
                    expected: "a finite number > 0",
                })
            }
        };
        positive("eta", self.eta)?;
        positive("gamma", self.gamma)?;
        for k in 0..3 {
            positive("kp", self.kp[k])?;
            positive("kd", self.kd[k])?;
        }
        positive("adaptation_gain", self.adaptation_gain)?;
        if !(self.rho.is_finite() && self.rho >= 0.0) {
            return Err(ConfigError {
                section: "controller",
                field: "rho",
                value: self.rho,
                expected: "a finite number >= 0",
            });
        }
        let neurons = self.neurons();
        if neurons == 0 || neurons > MAX_NEURONS {
            return Err(ConfigError {
                section: "controller",
                field: if self.centres.is_some() {
                    "centres"
                } else {
                    "neurons"
                },
                value: neurons as Real,
                expected: "at least 1 and at most 1000 neurons",
            });
        }
        for (field, values) in [
            ("centres", self.centres.as_deref().unwrap_or_default()),
            ("centre_range", &self.centre_range[..]),
        ] {
            if let Some(&c) = values.iter().find(|c| !c.is_finite()) {
                return Err(ConfigError {
                    section: "controller",
                    field,
                    value: c,
                    expected: "finite numbers",
                });
            }
        }
        positive("width", self.width)?;
        positive("w_max", self.w_max)?;
        if !(self.accel_filter_time.is_finite() && self.accel_filter_time >= 0.0) {
            return Err(ConfigError {
                section: "controller",
                field: "accel_filter_time",
                value: self.accel_filter_time,
                expected: "a finite time >= 0 s",
            });
        }
        if !(self.epsilon > 0.0 && self.epsilon <= 1.0) {
            return Err(ConfigError {
                section: "controller",
                field: "epsilon",
                value: self.epsilon,
                expected: "a number in (0, 1]",
            });
        }
        if let Some(v) = self.weight_support
            && !(v.is_finite() && v >= 0.0)
        {
            return Err(ConfigError {
                section: "controller",
                field: "weight_support",
                value: v,
                expected: "a finite number >= 0",
            });
        }
        laws::validate(self)
    }

    /// The rules that tie the gains to the control period `dt` (s), checked by whoever
    /// knows `dt`:
    /// - `rho * adaptation_gain * dt < 2`: the forgetting term of eq. (12) integrated by
    ///   explicit Euler multiplies `W` by `1 - rho Gamma dt` each period, which must stay in
    ///   (-1, 1) or the weights oscillate with growing amplitude;
    /// - `eta * dt <= 1`: `r = e_dot + eta e` asks the error to decay at rate `eta`; faster
    ///   than one period is meaningless in discrete time, and a huge `eta` overflows `r`.
    pub fn check_period(&self, dt: Real) -> Result<(), ConfigError> {
        if !(self.rho * self.adaptation_gain * dt < 2.0) {
            return Err(ConfigError {
                section: "controller",
                field: "rho",
                value: self.rho,
                expected: "rho * adaptation_gain * dt < 2 (stable explicit Euler for eq. (12))",
            });
        }
        if !(self.eta * dt <= 1.0) {
            return Err(ConfigError {
                section: "controller",
                field: "eta",
                value: self.eta,
                expected: "eta * dt <= 1 (an error decay rate the control period can realise)",
            });
        }
        if self.law == ControlLaw::Adaptive && !(dt < 2.0 * self.adaptive.decay_time) {
            return Err(ConfigError {
                section: "controller.adaptive",
                field: "decay_time",
                value: self.adaptive.decay_time,
                expected: "dt < 2 decay_time (stable explicit Euler for the forgetting term)",
            });
        }
        Ok(())
    }

    /// The fraction `s` of the weight the law holds: `weight_support` when set (a
    /// per-patient setting: what a therapist gives this patient), else the law's default
    /// ([`ControlLaw::default_support`]): 1 for `weight_support`, 0 for every other law
    /// (the paper's do not use it; the others as their sources: docs/laws.md).
    pub fn support_fraction(&self) -> Real {
        self.weight_support
            .unwrap_or_else(|| self.law.default_support())
    }

    /// Number of neurons `L` (of the explicit centres, when given).
    pub fn neurons(&self) -> usize {
        self.centres.as_ref().map_or(self.neurons, Vec::len)
    }
}

/// `count` centres evenly spaced in `[lo, hi]` (docs/scenarios.md section 4: `mu_i = -7 + 14 (i-1)/8`).
pub fn even_centres(count: usize, lo: Real, hi: Real) -> Vec<Real> {
    match count {
        0 => Vec::new(),
        1 => vec![0.5 * (lo + hi)],
        _ => (0..count)
            .map(|i| lo + (hi - lo) * i as Real / (count - 1) as Real)
            .collect(),
    }
}
