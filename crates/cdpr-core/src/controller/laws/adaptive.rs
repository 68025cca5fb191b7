//! `adaptive`, after Wolbrecht et al. 2008: `tau0 = -s G + K_p e + K_d r + A^T phi(q)`, an
//! RBF model over the position of the force the subject lacks, adapted by
//! `A_dot = Gamma_a phi r^T - A / tau_a` (no dead zone, no bound). Settings:
//! `[controller.adaptive]`.

use super::path::ReferencePath;
use super::{
    Command, FreeParameter, Law, Needs, Outputs, StepInput, bad, finite, free, non_negative,
    positive,
};
use crate::controller::{ControlError, ControllerConfig, LawState, StateError};
use crate::math::{Real, Vector2, Wrench};

const SECTION: &str = "controller.adaptive";

/// `[controller.adaptive]`.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
pub struct AdaptiveSettings {
    /// Cells per axis of the RBF grid over the path's bounding box (1 to 100). Default 5.
    pub cells: usize,
    /// Standard deviation `sigma_a` of each Gaussian (m). Default 0.08.
    pub width: Real,
    /// Adaptation gain `Gamma_a` (N per m/s per s). Default 300.
    pub gain: Real,
    /// Time constant `tau_a` (s) of the forgetting term; `dt < 2 tau_a`. Default 1.
    pub decay_time: Real,
}

impl Default for AdaptiveSettings {
    fn default() -> Self {
        Self {
            cells: 5,
            width: 0.08,
            gain: 300.0,
            decay_time: 1.0,
        }
    }
}

/// The adaptive law's memory: the weights `A` (one row a cell) and the cells' centres.
#[derive(Clone, Debug)]
pub struct Adaptive {
    memory: Vec<Wrench>,
    centres: Vec<Vector2>,
}

/// Centres of the `cells x cells` grid over the path's bounding box (m).
pub fn grid_centres(path: &ReferencePath, cells: usize) -> Vec<Vector2> {
    let (x0, x1, y0, y1) = path.bounds();
    let at = |lo: Real, hi: Real, i: usize| {
        if cells == 1 {
            0.5 * (lo + hi)
        } else {
            lo + (hi - lo) * i as Real / (cells - 1) as Real
        }
    };
    (0..cells)
        .flat_map(|i| (0..cells).map(move |j| Vector2::new(at(x0, x1, i), at(y0, y1, j))))
        .collect()
}

impl Law for Adaptive {
    const NAME: &'static str = "adaptive";
    const NEEDS: Needs = Needs {
        path: true,
        gravity: true,
        network: false,
    };
    const OUTPUTS: Outputs = Outputs {
        f_hat: "the RBF model A^T phi(q)",
        weight_norm: "|A|_F of the RBF model's weights",
    };
    const FREE: &'static [FreeParameter] = &[
        free("controller.adaptive.gain", 10.0, 3000.0, true),
        free("controller.adaptive.decay_time", 0.1, 10.0, true),
        free("controller.weight_support", 0.0, 1.0, false),
    ];
    /// Its RBF model learns all the subject lacks, the limb's weight included.
    const DEFAULT_SUPPORT: Real = 0.0;

    fn new(config: &ControllerConfig) -> Self {
        let n = config.adaptive.cells * config.adaptive.cells;
        Self {
            memory: vec![Wrench::zeros(); n],
            centres: Vec::new(),
        }
    }

    fn validate(c: &ControllerConfig) -> Result<(), ConfigError> {
        let a = &c.adaptive;
        if a.cells == 0 || a.cells > 100 {
            return Err(bad(
                SECTION,
                "cells",
                a.cells as Real,
                "1 to 100 cells per axis",
            ));
        }
        positive(SECTION, "width", a.width)?;
        non_negative(SECTION, "gain", a.gain)?;
        positive(SECTION, "decay_time", a.decay_time)
    }

    fn set_path(&mut self, config: &ControllerConfig, path: &ReferencePath) {
        self.centres = grid_centres(path, config.adaptive.cells);
    }

    fn step(&mut self, x: &StepInput<'_>) -> Result<Command, ControlError> {
        let c = x.config;
        let a = &c.adaptive;
        if self.centres.len() != self.memory.len() {
            return Err(ControlError::NoPath(Self::NAME));
        }
        let q = &x.measured.pose;
        let k = 1.0 / (2.0 * a.width * a.width);
        let p = Vector2::new(q.x, q.y);
        let activation = |centre: &Vector2| (-(p - centre).norm_squared() * k).exp();
        let mut f = Wrench::zeros();
        let mut next_sq = 0.0;
        let decay = x.dt / a.decay_time;
        let norm = super::norm(&self.memory);
        for (w, centre) in self.memory.iter().zip(&self.centres) {
            let phi = activation(centre);
            f += w * phi;
            next_sq += (w + (x.r * (a.gain * phi) - w / a.decay_time) * x.dt).norm_squared();
        }
        let tau0 = finite(x.support() + c.kp.component_mul(&x.e) + c.kd.component_mul(&x.r) + f)?;
        if !next_sq.is_finite() {
            return Err(ControlError::Overflow);
        }
        // A_{k+1} = A_k + dt (Gamma_a phi r^T - A_k / tau_a)
        for (w, centre) in self.memory.iter_mut().zip(&self.centres) {
            let phi = activation(centre);
            *w = *w * (1.0 - decay) + x.r * (a.gain * phi * x.dt);
        }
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
    }

    fn restore(&mut self, state: &LawState) -> Result<(), StateError> {
        super::restore_memory(&mut self.memory, state)
    }
}

use crate::controller::ConfigError;
