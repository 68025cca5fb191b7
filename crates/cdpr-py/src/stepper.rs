//! `Stepper`: a simulation advanced a few control periods at a time, with an assistance
//! wrench from outside (what `cdpr_aan.gym.GaitAssistEnv` drives).

use crate::scenario::{Scenario, resolve};
use crate::{Kind, error, sim_error};
use cdpr_core::math::{Real, Wrench};
use cdpr_sim::run::{Resolved, build, preflight};
use cdpr_sim::simulation::Simulation;
use cdpr_sim::{SimError, with_cables};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// What an outer loop sees after some periods.
#[derive(Clone, Copy, Debug, Default)]
struct Observed {
    t: Real,
    error: [Real; 3],
    error_rate: [Real; 3],
    tau0: [Real; 3],
    effort: Real,
    error_integral: Real,
    holding: bool,
}

trait Steps: Send + Sync {
    fn advance(&mut self, periods: u32, assist: Wrench) -> Result<Observed, SimError>;
    fn command_bound(&self) -> Option<Wrench>;
    fn period(&self) -> Real;
}

impl<const N: usize> Steps for (Simulation<N>, Real) {
    fn advance(&mut self, periods: u32, assist: Wrench) -> Result<Observed, SimError> {
        let (sim, dt) = self;
        sim.set_assist(assist);
        let mut seen = Observed::default();
        for _ in 0..periods {
            let r = sim.step()?;
            let e = r.state.pose - r.desired.pose;
            let tau0 = if r.controlled {
                r.control.tau0
            } else {
                Wrench::zeros()
            };
            seen.t = r.t + *dt;
            seen.error = e.into();
            seen.error_rate = (r.state.velocity - r.desired.velocity).into();
            seen.tau0 = tau0.into();
            seen.effort += tau0.norm() * *dt;
            seen.error_integral += e.xy().norm() * *dt;
            seen.holding = !r.supervisor.is_controlling();
        }
        Ok(seen)
    }

    fn command_bound(&self) -> Option<Wrench> {
        self.0.control().controller().command_bound()
    }

    fn period(&self) -> Real {
        self.0.trajectory_period()
    }
}

/// A simulation of a scenario, advanced `periods` control periods per `advance`.
#[pyclass(module = "cdpr_aan")]
pub struct Stepper {
    sim: Box<dyn Steps>,
    dt: Real,
}

#[pymethods]
impl Stepper {
    /// Builds the simulation of `scenario` from `initial_weights` (`(L, 3)`; the scenario's
    /// own when `None`). Nothing runs yet.
    #[new]
    #[pyo3(signature = (scenario, initial_weights = None))]
    fn new(
        scenario: &Scenario,
        initial_weights: Option<numpy::PyReadonlyArray2<'_, f64>>,
    ) -> PyResult<Self> {
        let s = scenario.inner.clone();
        preflight(&s).map_err(sim_error)?;
        let w: Vec<Wrench> = match initial_weights {
            Some(a) => crate::robot::rows3(&a, "initial_weights")?
                .into_iter()
                .map(Wrench::from)
                .collect(),
            None => resolve(&s).map_err(sim_error)?,
        };
        let resolved = Resolved::load(&s, Some(w)).map_err(sim_error)?;
        let dt = s.simulation.dt;
        let sim: Box<dyn Steps> = with_cables!(resolved.robot.cables.len(), N => {
            resolved.robot.build::<N>()
                .map_err(cdpr_sim::SimError::from)
                .and_then(|robot| build::<N>(&resolved, &robot))
                .map(|sim| Box::new((sim, dt)) as Box<dyn Steps>)
        })
        .map_err(sim_error)?;
        Ok(Self { sim, dt })
    }

    /// Advances `periods` control periods with the assistance wrench `assist` (N, N, N m)
    /// added to the law's command (clipped to the Remark 5 bound). Returns a dict: `t` (s),
    /// `error` and `error_rate` (e, e_dot at the last period), `tau0` (last command),
    /// `effort` (sum of |tau0| dt over the periods, N s), `error_integral` (sum of the
    /// position error |e_xy| dt, m s) and `holding` (the supervisor stopped the law).
    fn advance<'py>(
        &mut self,
        py: Python<'py>,
        periods: u32,
        assist: [f64; 3],
    ) -> PyResult<Bound<'py, PyDict>> {
        if periods == 0 {
            return Err(error(
                Kind::Config,
                "periods = 0 is invalid: expected at least 1",
            ));
        }
        let sim = &mut self.sim;
        let seen = py
            .detach(|| sim.advance(periods, Wrench::from(assist)))
            .map_err(sim_error)?;
        let d = PyDict::new(py);
        d.set_item("t", seen.t)?;
        d.set_item("error", seen.error)?;
        d.set_item("error_rate", seen.error_rate)?;
        d.set_item("tau0", seen.tau0)?;
        d.set_item("effort", seen.effort)?;
        d.set_item("error_integral", seen.error_integral)?;
        d.set_item("holding", seen.holding)?;
        Ok(d)
    }

    /// The Remark 5 bound on `|tau0_i|` (N, N, N m); `None` for the PD-type law.
    #[getter]
    fn command_bound(&self) -> Option<[f64; 3]> {
        self.sim.command_bound().map(Into::into)
    }

    /// The gait-cycle period (s).
    #[getter]
    fn period(&self) -> f64 {
        self.sim.period()
    }

    /// The control period (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.dt
    }
}
