//! `weight_support`: gravity compensation only, `tau0 = -s G` (`s = 1` unless
//! `weight_support` says otherwise): what every law is measured from.

use super::{Command, FreeParameter, Law, Needs, Outputs, StepInput, free};
use crate::controller::{ControlError, ControllerConfig};
use crate::math::{Real, Wrench};

/// Gravity compensation (no memory).
#[derive(Clone, Debug, Default)]
pub struct WeightSupport;

impl Law for WeightSupport {
    const NAME: &'static str = "weight_support";
    const NEEDS: Needs = Needs {
        path: false,
        gravity: true,
        network: false,
    };
    const OUTPUTS: Outputs = Outputs {
        f_hat: "zero (nothing is learned)",
        weight_norm: "zero (no memory)",
    };
    const FREE: &'static [FreeParameter] = &[free("controller.weight_support", 0.0, 1.0, false)];
    const DEFAULT_SUPPORT: Real = 1.0;

    fn new(_: &ControllerConfig) -> Self {
        Self
    }

    fn step(&mut self, x: &StepInput<'_>) -> Result<Command, ControlError> {
        Ok(Command {
            tau0: x.support(),
            ..Command::default()
        })
    }

    /// `s |G|`.
    fn command_bound(c: &ControllerConfig, gravity: &Wrench, _: Real) -> Option<Wrench> {
        Some((gravity * c.support_fraction()).abs())
    }
}
