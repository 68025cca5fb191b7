//! `aan`: the paper's bounded assist-as-needed law (10),
//! `tau0 = K_p Tanh(gamma e^3) + K_d Tanh(gamma r^3) + W^T sigma(z)`, with the network
//! adapted by eq. (12) in the controller (Jabbari Asl & Yoon). Its settings are the
//! `[controller]` keys themselves (`kp`, `kd`, `gamma`, the network's).

use super::{Command, FreeParameter, Law, Needs, Outputs, StepInput, free};
use crate::controller::{ControlError, ControllerConfig, dead_zone_vec};
use crate::math::{Real, Wrench};

/// The bounded AAN law (no memory of its own: the network is the controller's).
#[derive(Clone, Debug, Default)]
pub struct Aan;

impl Law for Aan {
    const NAME: &'static str = "aan";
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
        free("controller.gamma", 10.0, 1000.0, true),
        free("controller.adaptation_gain", 1.0, 100.0, true),
        free("controller.rho", 1e-5, 1.0, true),
    ];

    fn new(_: &ControllerConfig) -> Self {
        Self
    }

    fn step(&mut self, x: &StepInput<'_>) -> Result<Command, ControlError> {
        let c = x.config;
        let tau0 = c.kp.component_mul(&dead_zone_vec(&x.e, c.gamma))
            + c.kd.component_mul(&dead_zone_vec(&x.r, c.gamma))
            + x.f_hat;
        Ok(Command {
            tau0,
            f_hat: x.f_hat,
            weight_norm: 0.0,
        })
    }

    /// Remark 5: `K_p,i + K_d,i + W_max max|sigma|_2`, since `|Tanh| <= 1`,
    /// `|W_{:,i}| <= |W|_F <= W_max` and `|f_hat_i| <= |W_{:,i}| |sigma|`.
    fn command_bound(c: &ControllerConfig, _: &Wrench, network: Real) -> Option<Wrench> {
        Some(c.kp + c.kd + Wrench::repeat(network))
    }
}
