//! `pd`: the paper's PD-type law (23), `tau0 = K_p e + K_d r + W^T sigma(z)`, with the same
//! network and adaptation (12) as `aan`. Unbounded.

use super::{Command, FreeParameter, Law, Needs, Outputs, StepInput, free};
use crate::controller::{ControlError, ControllerConfig};

/// The PD-type law (no memory of its own).
#[derive(Clone, Debug, Default)]
pub struct Pd;

impl Law for Pd {
    const NAME: &'static str = "pd";
    const NEEDS: Needs = Needs {
        path: false,
        gravity: false,
        network: true,
    };
    const OUTPUTS: Outputs = Outputs {
        f_hat: "the network's W^T sigma(z), eq. (7)",
        weight_norm: "|W|_F of the network's weights",
    };
    const FREE: &'static [FreeParameter] = &[
        free("controller.adaptation_gain", 1.0, 100.0, true),
        free("controller.rho", 1e-5, 1.0, true),
    ];

    fn new(_: &ControllerConfig) -> Self {
        Self
    }

    fn step(&mut self, x: &StepInput<'_>) -> Result<Command, ControlError> {
        let c = x.config;
        let tau0 = c.kp.component_mul(&x.e) + c.kd.component_mul(&x.r) + x.f_hat;
        Ok(Command {
            tau0,
            f_hat: x.f_hat,
            weight_norm: 0.0,
        })
    }
}
