//! `minimal_aan`, after Pehlivan et al. 2016 (mAAN): feedback on the errors whose gain
//! adapts to the least that keeps the error within an allowable bound (their bound
//! modification), `tau0 = -s G + lambda (K_p e + K_d r)` with per period
//! `lambda <- clamp(lambda exp(dt (|e| - b) / (b tau)), lambda_min, lambda_max)`: the gain
//! grows while the error is outside the bound `b` and decays, with time constant `tau` at
//! zero error, while it is inside. `|e|` is the position error `|(e_x, e_y)|` for x and y,
//! `|e_phi|` against `angle_bound` for phi. Their sensorless estimate of the subject's
//! force (a Kalman filter) is not implemented. Settings: `[controller.minimal_aan]`.

use super::{Command, FreeParameter, Law, Needs, Outputs, StepInput, bad, finite, free, positive};
use crate::controller::{ConfigError, ControlError, ControllerConfig, LawState, StateError};
use crate::math::{Real, Wrench};

const SECTION: &str = "controller.minimal_aan";

/// `[controller.minimal_aan]`.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
pub struct MinimalAanSettings {
    /// The allowable position error `b` (m). Default 0.05 (the dead zone's).
    pub bound: Real,
    /// The allowable `phi` error (rad). Default 0.1.
    pub angle_bound: Real,
    /// Time constant `tau` of the gain's adaptation (s). Default 0.5.
    pub adaptation_time: Real,
    /// The gain `lambda` from nothing learned. Default 1 (the paper's `K_p`, `K_d`).
    pub initial_gain: Real,
    /// Least gain `lambda_min`. Default 0.01.
    pub min_gain: Real,
    /// Largest gain `lambda_max`. Default 20.
    pub max_gain: Real,
}

impl Default for MinimalAanSettings {
    fn default() -> Self {
        Self {
            bound: 0.05,
            angle_bound: 0.1,
            adaptation_time: 0.5,
            initial_gain: 1.0,
            min_gain: 0.01,
            max_gain: 20.0,
        }
    }
}

/// The adapted gains `(lambda_xy, lambda_xy, lambda_phi)`.
#[derive(Clone, Debug)]
pub struct MinimalAan {
    gain: [Wrench; 1],
    initial: Real,
}

impl Law for MinimalAan {
    const NAME: &'static str = "minimal_aan";
    const NEEDS: Needs = Needs {
        path: false,
        gravity: true,
        network: false,
    };
    const OUTPUTS: Outputs = Outputs {
        f_hat: "zero (nothing is learned as a force)",
        weight_norm: "the position gain lambda_xy",
    };
    const FREE: &'static [FreeParameter] = &[
        free("controller.minimal_aan.bound", 0.005, 0.1, true),
        free("controller.minimal_aan.adaptation_time", 0.05, 5.0, true),
        free("controller.weight_support", 0.0, 1.0, false),
    ];
    const DEFAULT_SUPPORT: Real = 0.0;

    fn new(config: &ControllerConfig) -> Self {
        let g = config.minimal_aan.initial_gain;
        Self {
            gain: [Wrench::repeat(g)],
            initial: g,
        }
    }

    fn validate(c: &ControllerConfig) -> Result<(), ConfigError> {
        let m = &c.minimal_aan;
        positive(SECTION, "bound", m.bound)?;
        positive(SECTION, "angle_bound", m.angle_bound)?;
        positive(SECTION, "adaptation_time", m.adaptation_time)?;
        positive(SECTION, "min_gain", m.min_gain)?;
        positive(SECTION, "max_gain", m.max_gain)?;
        if m.max_gain < m.min_gain {
            return Err(bad(SECTION, "max_gain", m.max_gain, "max_gain >= min_gain"));
        }
        if !(m.initial_gain >= m.min_gain && m.initial_gain <= m.max_gain) {
            return Err(bad(
                SECTION,
                "initial_gain",
                m.initial_gain,
                "a gain in [min_gain, max_gain]",
            ));
        }
        Ok(())
    }

    fn step(&mut self, x: &StepInput<'_>) -> Result<Command, ControlError> {
        let c = x.config;
        let m = &c.minimal_aan;
        let lambda = self.gain[0];
        let feedback = c.kp.component_mul(&x.e) + c.kd.component_mul(&x.r);
        let tau0 = finite(x.support() + feedback.component_mul(&lambda))?;
        let e_xy = (x.e.x * x.e.x + x.e.y * x.e.y).sqrt();
        let rate = |err: Real, bound: Real| x.dt * (err - bound) / (bound * m.adaptation_time);
        let grow = |l: Real, r: Real| (l * r.exp()).clamp(m.min_gain, m.max_gain);
        let xy = grow(lambda.x, rate(e_xy, m.bound));
        let phi = grow(lambda.z, rate(x.e.z.abs(), m.angle_bound));
        let next = finite(Wrench::new(xy, xy, phi))?;
        self.gain[0] = next;
        Ok(Command {
            tau0,
            f_hat: Wrench::zeros(),
            weight_norm: lambda.x,
        })
    }

    fn memory_rows(&self) -> usize {
        1
    }

    fn save(&self, into: &mut LawState) {
        super::save_memory(&self.gain, into);
    }

    fn restore(&mut self, state: &LawState) -> Result<(), StateError> {
        super::restore_memory(&mut self.gain, state)?;
        if state.memory.is_empty() {
            self.gain = [Wrench::repeat(self.initial)];
        }
        Ok(())
    }
}
