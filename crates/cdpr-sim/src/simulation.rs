//! The control loop of spec section 6, one [`Simulation::step`] per control period:
//! measure, control, distribute, supervise, actuate, integrate.

use crate::SimError;
use crate::faults::FaultInjector;
use crate::plant::{HeldInputs, PlantState, advance_from};
use crate::subject::Subject;
use crate::trajectory::Trajectory;
use cdpr_core::controller::{ControlOutput, Controller, DesiredState, Measurement};
use cdpr_core::math::{Real, Tensions, Wrench};
use cdpr_core::robot::CableRobot;
use cdpr_core::supervisor::{FaultReason, Supervisor, SupervisorInput, SupervisorState};
use cdpr_core::tension::{TensionMethod, distribute, wrench_closure_margin};

/// Settings of the loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopSettings {
    /// Control period (s).
    pub dt: Real,
    /// RK4 steps per period.
    pub substeps: u32,
    /// Tension distribution.
    pub method: TensionMethod,
    /// Feed measured (applied) tensions to the supervisor.
    pub tension_sensing: bool,
}

/// Everything one control period produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepRecord<const N: usize> {
    /// Time of the sample (s).
    pub t: Real,
    /// Desired state (frozen while the supervisor holds).
    pub desired: DesiredState,
    /// True state of the body at `t`.
    pub state: PlantState,
    /// The controller's output (stale when `controlled` is false).
    pub control: ControlOutput,
    /// Whether the controller ran in this period.
    pub controlled: bool,
    /// Tensions sent to the motors (N).
    pub tensions: Tensions<N>,
    /// Tensions the cables really applied (N).
    pub applied: Tensions<N>,
    /// A tension was clamped at `tau_max` (paper method).
    pub saturated: bool,
    /// The subject's wrench (N, N, N m).
    pub subject: Wrench,
    /// Supervisor state after this period.
    pub supervisor: SupervisorState,
    /// The fault that tripped now, if any.
    pub tripped: Option<FaultReason>,
    /// The tension rate limit acted.
    pub rate_limited: bool,
    /// Wrench-closure margin of the true pose (min n / max n; <= 0 outside the workspace).
    pub closure_margin: Real,
}

/// A running simulation. All buffers are allocated by [`Simulation::new`]; a step
/// allocates nothing.
#[derive(Clone, Debug)]
pub struct Simulation<const N: usize> {
    plant: CableRobot<N>,
    model: CableRobot<N>,
    controller: Controller,
    supervisor: Option<Supervisor<N>>,
    trajectory: Trajectory,
    subject: Subject,
    faults: FaultInjector<N>,
    settings: LoopSettings,
    state: PlantState,
    step: u64,
    trajectory_time: Real,
    applied: Option<Tensions<N>>,
    last_command: Option<(Tensions<N>, bool)>,
    output: ControlOutput,
    model_is_plant: bool,
}

impl<const N: usize> Simulation<N> {
    /// A simulation starting on the trajectory: `q(0) = q_d(0)`, `q_dot(0) = q_d_dot(0)`.
    /// `plant` is the true robot, `model` what the controller and supervisor believe.
    pub fn new(
        plant: CableRobot<N>,
        model: CableRobot<N>,
        controller: Controller,
        supervisor: Option<Supervisor<N>>,
        trajectory: Trajectory,
        subject: Subject,
        faults: FaultInjector<N>,
        settings: LoopSettings,
    ) -> Self {
        let d0 = trajectory.sample(0.0);
        let model_is_plant = model == plant;
        let mut supervisor = supervisor;
        if let Some(s) = supervisor.as_mut() {
            s.start(0.0);
        }
        Self {
            plant,
            model,
            controller,
            supervisor,
            trajectory,
            subject,
            faults,
            settings,
            state: PlantState {
                pose: d0.pose,
                velocity: d0.velocity,
            },
            step: 0,
            trajectory_time: 0.0,
            applied: None,
            last_command: None,
            output: ControlOutput::default(),
            model_is_plant,
        }
    }

    /// The controller (weights, state).
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// The supervisor, if enabled.
    pub fn supervisor(&self) -> Option<&Supervisor<N>> {
        self.supervisor.as_ref()
    }

    /// True state of the body.
    pub fn state(&self) -> &PlantState {
        &self.state
    }

    /// Current time (s).
    pub fn time(&self) -> Real {
        self.step as Real * self.settings.dt
    }

    /// One control period.
    pub fn step(&mut self) -> Result<StepRecord<N>, SimError> {
        let dt = self.settings.dt;
        let t = self.time();
        let desired = self.trajectory.sample(self.trajectory_time);
        let measurement = self.faults.measure(&self.state);
        let step_error = |reason: String| SimError::Step { t, reason };
        let mut tensions = Tensions::<N>::zeros();
        // the kinematics of the true pose, when the controller's already are (exact
        // measurement of a robot whose model is exact): one evaluation fewer per period
        let mut shared_kin = None;
        let mut shared_margin = None;
        let mut saturated = false;
        let (state, tripped, rate_limited, controlled);
        match self.supervisor.as_mut() {
            Some(sup) => {
                let (controller, model, output, method) = (
                    &mut self.controller,
                    &self.model,
                    &mut self.output,
                    self.settings.method,
                );
                let sensed = if self.settings.tension_sensing {
                    self.applied.as_ref()
                } else {
                    None
                };
                let input = SupervisorInput {
                    time: t,
                    dt,
                    measurement: measurement.as_ref(),
                    measured_tensions: sensed,
                    desired_pose: &desired.pose,
                };
                let (model_is_plant, truth_pose) = (self.model_is_plant, self.state.pose);
                let report = sup.step(
                    &input,
                    |m: &Measurement, kin| {
                        controller
                            .step(dt, m, &desired, output)
                            .map_err(|_| FaultReason::ControllerError)?;
                        let sol = distribute(
                            kin,
                            &output.tau0,
                            model.tension_min,
                            model.tension_max,
                            method,
                        )
                        .map_err(|_| FaultReason::TensionInfeasible)?;
                        saturated = sol.saturated;
                        if model_is_plant && m.pose == truth_pose {
                            shared_kin = Some(*kin);
                        }
                        Ok(sol.tensions)
                    },
                    &mut tensions,
                );
                state = report.state;
                tripped = report.tripped;
                rate_limited = report.rate_limited;
                controlled = report.controlled;
                shared_margin = report.closure_margin;
            }
            None => {
                state = SupervisorState::Running;
                tripped = None;
                rate_limited = false;
                match measurement {
                    Some(m) => {
                        self.controller
                            .step(dt, &m, &desired, &mut self.output)
                            .map_err(|e| step_error(e.to_string()))?;
                        let kin = self
                            .model
                            .kinematics(&m.pose)
                            .map_err(|e| step_error(e.to_string()))?;
                        let sol = distribute(
                            &kin,
                            &self.output.tau0,
                            self.model.tension_min,
                            self.model.tension_max,
                            self.settings.method,
                        )
                        .map_err(|e| step_error(e.to_string()))?;
                        tensions = sol.tensions;
                        saturated = sol.saturated;
                        self.last_command = Some((tensions, saturated));
                        controlled = true;
                    }
                    None => {
                        let (t_last, s_last) = self
                            .last_command
                            .ok_or_else(|| step_error("no measurement arrived yet".into()))?;
                        tensions = t_last;
                        saturated = s_last;
                        controlled = false;
                    }
                }
            }
        }
        let applied = self.faults.actuate(t, &tensions);
        let truth = Measurement {
            pose: self.state.pose,
            velocity: self.state.velocity,
        };
        let subject = self.subject.wrench(&self.plant, &desired, &truth);
        let inputs = HeldInputs {
            tensions: applied,
            subject,
            disturbance: self.faults.disturbance(t),
        };
        let mut record = StepRecord {
            t,
            desired,
            state: self.state,
            control: self.output,
            controlled,
            tensions,
            applied,
            saturated,
            subject,
            supervisor: state,
            tripped,
            rate_limited,
            closure_margin: 0.0,
        };
        let truth_kin = match shared_kin {
            Some(k) => k,
            None => self
                .plant
                .kinematics(&self.state.pose)
                .map_err(|e| step_error(e.to_string()))?,
        };
        let next = advance_from(
            &self.plant,
            &self.state,
            &truth_kin,
            &inputs,
            dt,
            self.settings.substeps,
        )
        .map_err(|e| step_error(e.to_string()))?;
        if !next
            .pose
            .iter()
            .chain(next.velocity.iter())
            .all(|v| v.is_finite())
        {
            return Err(step_error("the plant state became non-finite".into()));
        }
        record.closure_margin = match (shared_margin, shared_kin.is_some()) {
            (Some(m), true) => m,
            _ => wrench_closure_margin(&truth_kin).unwrap_or(Real::NEG_INFINITY),
        };
        self.state = next;
        self.applied = Some(applied);
        self.step += 1;
        if state != SupervisorState::Holding {
            self.trajectory_time += dt;
        }
        Ok(record)
    }
}
