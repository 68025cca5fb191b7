//! `error_learning`, after Emken et al. 2007: `tau0 = -s G + K_p e + K_d r + F_k(phase)`,
//! the force at each phase bin learned from cycle to cycle,
//! `F_{k+1}(b) = f F_k(b) + g w(mean of e over cycle k's visit of b)`, with the error
//! weighting `w` that disregards errors within the natural variability `v`:
//! `w(e) = e (1 - exp(-e^2 / (2 v^2)))` per axis. Settings: `[controller.error_learning]`.

use super::{
    Command, FreeParameter, Law, Needs, Outputs, StepInput, bad, finite, free, non_negative,
};
use crate::controller::{ConfigError, ControlError, ControllerConfig, LawState, StateError};
use crate::math::{Real, Vector3, Wrench};

const SECTION: &str = "controller.error_learning";

/// `[controller.error_learning]`.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
pub struct ErrorLearningSettings {
    /// Forgetting factor `f` in [0, 1] per cycle. Default 0.9.
    pub forgetting: Real,
    /// Learning gain `g` per cycle (N/m, N/m, N m/rad). Default (300, 300, 2).
    #[cfg_attr(feature = "serde", serde(with = "crate::math::exact"))]
    pub gain: Vector3,
    /// Phase bins of one cycle (2 to 1000). Default 100.
    pub bins: usize,
    /// The natural variability `v` of the error the weighting disregards (m, m, rad); 0
    /// learns from every error (`w(e) = e`). Default (0.005, 0.005, 0.02).
    #[cfg_attr(feature = "serde", serde(with = "crate::math::exact"))]
    pub variability: Vector3,
}

impl Default for ErrorLearningSettings {
    fn default() -> Self {
        Self {
            forgetting: 0.9,
            gain: Vector3::new(300.0, 300.0, 2.0),
            bins: 100,
            variability: Vector3::new(0.005, 0.005, 0.02),
        }
    }
}

/// Emken et al.'s error weighting, per axis: `e (1 - exp(-e^2 / (2 v^2)))`, `e` for `v = 0`.
/// Below `v` it is under `0.4 e` (and falls as `e^3 / (2 v^2)`); above `3 v` within 1.2 % of `e`.
pub fn weighted_error(e: &Vector3, variability: &Vector3) -> Vector3 {
    Vector3::from_fn(|i, _| {
        let (x, v) = (e[i], variability[i]);
        if v > 0.0 {
            x * (1.0 - (-x * x / (2.0 * v * v)).exp())
        } else {
            x
        }
    })
}

/// The force by phase bin and the visit in progress.
#[derive(Clone, Debug)]
pub struct ErrorLearning {
    memory: Vec<Wrench>,
    bin: Option<usize>,
    visit_error: Wrench,
    visit_steps: u32,
}

impl Law for ErrorLearning {
    const NAME: &'static str = "error_learning";
    const NEEDS: Needs = Needs {
        path: true,
        gravity: true,
        network: false,
    };
    const OUTPUTS: Outputs = Outputs {
        f_hat: "the learned force F_k(phase)",
        weight_norm: "|F|_F over the phase bins",
    };
    const FREE: &'static [FreeParameter] = &[
        free("controller.error_learning.forgetting", 0.5, 1.0, false),
        free("controller.weight_support", 0.0, 1.0, false),
    ];
    /// Emken et al.'s robot held nothing but what it learned.
    const DEFAULT_SUPPORT: Real = 0.0;

    fn new(config: &ControllerConfig) -> Self {
        Self {
            memory: vec![Wrench::zeros(); config.error_learning.bins],
            bin: None,
            visit_error: Wrench::zeros(),
            visit_steps: 0,
        }
    }

    fn validate(c: &ControllerConfig) -> Result<(), ConfigError> {
        let l = &c.error_learning;
        if !(l.forgetting.is_finite() && (0.0..=1.0).contains(&l.forgetting)) {
            return Err(bad(
                SECTION,
                "forgetting",
                l.forgetting,
                "a number in [0, 1]",
            ));
        }
        for k in 0..3 {
            non_negative(SECTION, "gain", l.gain[k])?;
            non_negative(SECTION, "variability", l.variability[k])?;
        }
        if l.bins < 2 || l.bins > super::MAX_CELLS {
            return Err(bad(
                SECTION,
                "bins",
                l.bins as Real,
                "2 to 1000 bins a cycle",
            ));
        }
        Ok(())
    }

    fn step(&mut self, x: &StepInput<'_>) -> Result<Command, ControlError> {
        let c = x.config;
        let l = &c.error_learning;
        let path = x.path(Self::NAME)?;
        let norm = super::norm(&self.memory);
        let bins = self.memory.len();
        let index = path.nearest(&x.desired.pose);
        let bin = (index * bins / path.len()).min(bins - 1);
        // F read between the bins' centres (linear, periodic): no steps
        let u = (index as Real + 0.5) / path.len() as Real * bins as Real - 0.5;
        let b0 = u.floor().rem_euclid(bins as Real) as usize % bins;
        let t = u - u.floor();
        let mut update = None;
        if let Some(prev) = self.bin
            && prev != bin
            && self.visit_steps > 0
        {
            // F_{k+1}(b) = f F_k(b) + g w(e_k(b)), e_k(b) the visit's mean error
            let mean = self.visit_error / self.visit_steps as Real;
            let next = self.memory[prev] * l.forgetting
                + l.gain.component_mul(&weighted_error(&mean, &l.variability));
            update = Some((prev, finite(next)?));
        }
        let visit = if update.is_some() || self.bin != Some(bin) {
            (x.e, 1)
        } else {
            (self.visit_error + x.e, self.visit_steps + 1)
        };
        finite(visit.0)?;
        let feedback = c.kp.component_mul(&x.e) + c.kd.component_mul(&x.r);
        let read = |m: &[Wrench], at: Option<(usize, Wrench)>| {
            let get = |b: usize| match at {
                Some((p, w)) if p == b => w,
                _ => m[b],
            };
            get(b0) * (1.0 - t) + get((b0 + 1) % bins) * t
        };
        let f = read(&self.memory, update);
        let tau0 = finite(x.support() + feedback + f)?;
        if let Some((prev, next)) = update {
            self.memory[prev] = next;
        }
        self.bin = Some(bin);
        (self.visit_error, self.visit_steps) = visit;
        Ok(Command {
            tau0,
            f_hat: f,
            weight_norm: norm,
        })
    }

    fn memory_rows(&self) -> usize {
        self.memory.len()
    }

    fn save(&self, into: &mut LawState) {
        super::save_memory(&self.memory, into);
        into.bin = self.bin;
        into.visit_error = self.visit_error;
        into.visit_steps = self.visit_steps;
    }

    fn restore(&mut self, state: &LawState) -> Result<(), StateError> {
        super::restore_memory(&mut self.memory, state)?;
        let rows = self.memory.len();
        self.bin = state.bin.filter(|&b| b < rows);
        self.visit_error = state.visit_error;
        self.visit_steps = state.visit_steps;
        Ok(())
    }

    fn reset_history(&mut self) {
        // error learning does not learn from the gap: the visit in progress is dropped
        self.bin = None;
        self.visit_error = Wrench::zeros();
        self.visit_steps = 0;
    }
}
