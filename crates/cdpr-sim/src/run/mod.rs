//! Running a [`Scenario`]: checks before any work, the loop, per-cycle metrics, and an
//! [`Observer`] that sees every sample (to write files or draw a progress bar).

use crate::emulator::Emulator;
use crate::faults::FaultInjector;
use crate::metrics::{Chatter, Convergence, CycleAccumulator, CycleMetrics, MetricSample};
use crate::plant::PlantState;
use crate::robot_file::{RobotFile, RobotFileExt};
use crate::scenario::Scenario;
use crate::simulation::{Simulation, SimulationParts};
use crate::subject::Subject;
use crate::trajectory::Trajectory;
use crate::{SimError, weights, with_cables};
use cdpr_core::control_loop::{ControlLoop, LoopConfig};
use cdpr_core::controller::{ControlLaw, ControlOutput, Controller, ControllerState, DesiredState};
use cdpr_core::math::{Real, Vector2, Wrench};
use cdpr_core::robot::CableRobot;
use cdpr_core::supervisor::{FaultReason, SupervisorState};
use cdpr_core::tension::is_wrench_closure;
use serde::{Deserialize, Serialize};

mod report;
#[allow(clippy::wildcard_imports)]
pub use report::*;

/// The nominal robot of a scenario (its `robot` file or the paper's).
pub fn robot_file(scenario: &Scenario) -> Result<RobotFile, SimError> {
    match &scenario.robot {
        None => Ok(RobotFile::default()),
        Some(p) => RobotFile::load(&scenario.path(p)),
    }
}

/// The robot as built of a scenario (`[faults] true_robot`), read, if it names one.
pub fn true_robot_file(scenario: &Scenario) -> Result<Option<RobotFile>, SimError> {
    match scenario.faults.true_robot.as_deref() {
        None => Ok(None),
        Some(p) => RobotFile::load(&scenario.path(p)).map(Some),
    }
}

/// Checks that the robot as built `truth` has the cables of the robot as drawn `drawn`.
pub fn check_true_robot(drawn: &RobotFile, truth: &RobotFile) -> Result<(), SimError> {
    if drawn.cables.len() != truth.cables.len() {
        return Err(SimError::Config {
            field: "faults.true_robot".into(),
            message: format!(
                "the robot as built has {} cables, the robot as drawn {}: a true robot is the same robot, built a few millimetres off",
                truth.cables.len(),
                drawn.cables.len()
            ),
        });
    }
    Ok(())
}

fn true_robot_error(scenario: &Scenario, e: cdpr_core::ModelError) -> SimError {
    SimError::Config {
        field: "faults.true_robot".into(),
        message: format!(
            "`{}` is not a valid robot: {e}",
            scenario
                .faults
                .true_robot
                .as_deref()
                .unwrap_or("--true-robot")
        ),
    }
}

/// Initial weights as the scenario asks (`zero`, a file, or another scenario's result).
pub fn initial_weights(
    scenario: &Scenario,
    neurons: usize,
    depth: u32,
) -> Result<Vec<Wrench>, SimError> {
    let spec = scenario.controller.initial_weights.trim();
    if spec == "zero" {
        return Ok(vec![Wrench::zeros(); neurons]);
    }
    if let Some(name) = spec.strip_prefix("scenario:") {
        if depth > 4 {
            return Err(SimError::Config {
                field: "controller.initial_weights".into(),
                message: format!("`{spec}` chains too many scenarios (a cycle?)"),
            });
        }
        let base = if Scenario::builtin_text(name).is_some() {
            Scenario::resolve(name)?
        } else {
            Scenario::resolve(&scenario.path(name).display().to_string())?
        };
        let w0 = initial_weights(&base, base.controller.config().neurons(), depth + 1)?;
        let summary = run(
            &base,
            &RunOptions {
                cycles: None,
                initial_weights: Some(w0),
            },
            &mut (),
        )?;
        if !summary.complete {
            return Err(SimError::Config {
                field: "controller.initial_weights".into(),
                message: format!(
                    "scenario `{name}` did not complete: {}",
                    summary.error.unwrap_or_default()
                ),
            });
        }
        if summary.final_weights.len() != neurons {
            return Err(SimError::Weights(format!(
                "scenario `{name}` has {} neurons, this one {neurons}",
                summary.final_weights.len()
            )));
        }
        return Ok(summary.final_weights);
    }
    weights::load(&scenario.path(spec), neurons)
}

/// Checks that the desired trajectory stays wrench-closure for `robot`, at `period / dt`
/// evenly spaced times (16 to 200 000 of them)
/// over one cycle; names the first time and pose that does not.
pub fn check_trajectory<const N: usize>(
    robot: &CableRobot<N>,
    trajectory: &Trajectory,
    dt: Real,
) -> Result<(), SimError> {
    let period = trajectory.period();
    let n = ((period / dt).round() as usize).clamp(16, 200_000);
    for i in 0..n {
        let t = period * i as Real / n as Real;
        let q = trajectory.sample(t).pose;
        let ok = robot
            .kinematics(&q)
            .map(|k| is_wrench_closure(&k))
            .unwrap_or(false);
        if !ok {
            return Err(SimError::OutsideWorkspace {
                t,
                pose: [q.x, q.y, q.z],
            });
        }
    }
    Ok(())
}

/// Every check [`run`] makes before its first step, without running: the scenario's values,
/// the robot file, the method against the cable count, cable indices, the trajectory inside
/// the workspace. Call it before touching any output file.
pub fn preflight(scenario: &Scenario) -> Result<(), SimError> {
    scenario.validate()?;
    let file = robot_file(scenario)?;
    with_cables!(file.cables.len(), N => {
        let robot = file.build::<N>()?;
        scenario.simulation.method(N)?;
        scenario.faults.validate_for(N)?;
        scenario.actuators.validate_for(N)?;
        scenario.sensors.validate_for(N)?;
        if let Some(t) = true_robot_file(scenario)? {
            t.build::<N>().map_err(|e| true_robot_error(scenario, e))?;
        }
        // the controller's model and the true plant, as the faults make them
        scenario.faults.model(&robot).validate()?;
        scenario.faults.plant(&robot).validate()?;
        let trajectory = scenario.trajectory()?;
        scenario.subject(trajectory.period())?;
        check_trajectory(&robot, &trajectory, scenario.simulation.dt)
    })
}

/// Runs a scenario: [`Resolved::load`], [`build`], then the loop. Errors before the first
/// step (bad configuration, trajectory outside the workspace, unreadable files) are `Err`;
/// a failure midway is a summary with `complete = false` and the reason, keeping the cycles
/// run so far.
pub fn run(
    scenario: &Scenario,
    options: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<RunSummary, SimError> {
    let resolved = Resolved::load(scenario, options.initial_weights.clone())?;
    run_resolved(&resolved, options.cycles, observer)
}

/// Runs a loaded scenario for `cycles` (the scenario's own when `None`): [`build`], then
/// the loop. No file is read.
pub fn run_resolved(
    resolved: &Resolved,
    cycles: Option<u32>,
    observer: &mut dyn Observer,
) -> Result<RunSummary, SimError> {
    with_cables!(resolved.robot.cables.len(), N => {
        let nominal = resolved.robot.build::<N>()?;
        run_with::<N>(resolved, &nominal, cycles, observer)
    })
}

/// Stage one of a run, **load**: everything a run needs from outside the program, read and
/// checked once, as numbers: the scenario (validated), its robot, the desired trajectory
/// (a CSV gait read), the subject (a recording read) and the initial weights (a file read,
/// or `scenario:NAME` run). Every file a run reads is read here and nowhere else; building
/// and running from it do no I/O.
#[derive(Clone, Debug)]
pub struct Resolved {
    /// The scenario as given.
    pub scenario: Scenario,
    /// Its robot (the robot file's, or the paper's).
    pub robot: RobotFile,
    /// The desired trajectory.
    pub trajectory: Trajectory,
    /// The subject model.
    pub subject: Subject,
    /// `W` at the start.
    pub initial_weights: Vec<Wrench>,
    /// The robot as built, when it is not the one drawn (`[faults] true_robot`, or
    /// `plant --true-robot`): what the emulator simulates, while the controller keeps
    /// `robot`. Same number of cables.
    pub true_robot: Option<RobotFile>,
}

impl Resolved {
    /// Loads `scenario`, with `initial_weights` instead of its own when given (a batch
    /// resolves `scenario:NAME` once and passes the weights to every run).
    pub fn load(
        scenario: &Scenario,
        initial_weights: Option<Vec<Wrench>>,
    ) -> Result<Self, SimError> {
        scenario.validate()?;
        let robot = robot_file(scenario)?;
        let trajectory = scenario.trajectory()?;
        let subject = scenario.subject(trajectory.period())?;
        let true_robot = true_robot_file(scenario)?;
        if let Some(t) = &true_robot {
            check_true_robot(&robot, t)?;
        }
        let initial_weights = match initial_weights {
            Some(w) => w,
            None => self::initial_weights(scenario, scenario.controller.neurons(), 0)?,
        };
        Ok(Self {
            scenario: scenario.clone(),
            robot,
            trajectory,
            subject,
            initial_weights,
            true_robot,
        })
    }
}

/// The control loop of a loaded scenario on `nominal` (the robot of its file): its
/// controller from the initial weights, its supervisor and distribution method, on the model
/// the controller believes in (the nominal robot with the scenario's model errors). What
/// `simulate` and `serve` both run. No I/O.
pub fn control_loop<const N: usize>(
    resolved: &Resolved,
    nominal: &CableRobot<N>,
) -> Result<ControlLoop<N>, SimError> {
    let scenario = &resolved.scenario;
    let method = scenario.simulation.method(N)?;
    let mut controller = Controller::new(scenario.controller.config())?;
    controller
        .restore(&ControllerState {
            weights: resolved.initial_weights.clone(),
            previous_error_rate: None,
            filtered_error_accel: Default::default(),
            law: Default::default(),
        })
        .map_err(|source| SimError::InitialWeights { source })?;
    if scenario.controller.law.needs_path() {
        controller.set_path(&path_samples(&resolved.trajectory))?;
    }
    let loop_config = LoopConfig {
        method,
        supervisor: scenario
            .supervisor
            .enabled
            .then(|| scenario.supervisor_config()),
    };
    let mut control = ControlLoop::new(scenario.faults.model(nominal), controller, loop_config)
        .map_err(|e| match e {
            cdpr_core::control_loop::LoopError::Supervisor(e) => SimError::from(e),
            other => SimError::Loop(other),
        })?;
    control.set_assistance_cap(scenario.limits.assistance_cap);
    // the body rests at the trajectory's start when a session begins (the emulator puts it
    // there): until a pose is measured, a hold carries its weight there
    control.set_start_pose(resolved.trajectory.sample(0.0).pose);
    Ok(control)
}

/// One cycle of `trajectory`'s poses at [`PATH_SAMPLES`](cdpr_core::controller::PATH_SAMPLES)
/// evenly spaced times: the desired path the path-indexed laws are given.
pub fn path_samples(trajectory: &Trajectory) -> Vec<cdpr_core::math::Pose> {
    let n = cdpr_core::controller::PATH_SAMPLES;
    let period = trajectory.period();
    (0..n)
        .map(|i| trajectory.sample(period * i as Real / n as Real).pose)
        .collect()
}

/// The emulated robot of a loaded scenario on `nominal`: the true plant with the scenario's
/// faults and subject, starting on the trajectory (which the subject follows). No I/O.
pub fn emulator<const N: usize>(
    resolved: &Resolved,
    nominal: &CableRobot<N>,
) -> Result<Emulator<N>, SimError> {
    let scenario = &resolved.scenario;
    scenario.faults.validate_for(N)?;
    scenario.actuators.validate_for(N)?;
    scenario.sensors.validate_for(N)?;
    let s = &scenario.simulation;
    check_trajectory(nominal, &resolved.trajectory, s.dt)?;
    let d0 = resolved.trajectory.sample(0.0);
    let initial = PlantState {
        pose: d0.pose,
        velocity: d0.velocity,
    };
    let built = match &resolved.true_robot {
        Some(file) => file
            .build::<N>()
            .map_err(|e| true_robot_error(scenario, e))?,
        None => nominal.clone(),
    };
    Ok(Emulator::new(
        scenario.faults.plant(&built),
        resolved.subject.clone(),
        FaultInjector::new(&scenario.faults),
        s.dt,
        s.rk4_substeps,
        initial,
    )
    .with_hardware(
        scenario.actuators.drives(),
        scenario.sensors.sensors(scenario.faults.seed),
    ))
}

/// Stage two, **build**: the simulation of a loaded scenario on `nominal` (the robot of
/// its file), the control loop around the emulated robot. No run, no I/O.
pub fn build<const N: usize>(
    resolved: &Resolved,
    nominal: &CableRobot<N>,
) -> Result<Simulation<N>, SimError> {
    let robot = emulator(resolved, nominal)?;
    let control = control_loop(resolved, nominal)?;
    let scenario = &resolved.scenario;
    Ok(Simulation::new(SimulationParts {
        robot,
        control,
        trajectory: resolved.trajectory.clone(),
        dt: scenario.simulation.dt,
        tension_sensing: scenario.supervisor.tension_sensing,
        start: true,
    }))
}

/// Stage three, **run**: the loop, the metrics, the observer.
fn run_with<const N: usize>(
    resolved: &Resolved,
    nominal: &CableRobot<N>,
    cycles: Option<u32>,
    observer: &mut dyn Observer,
) -> Result<RunSummary, SimError> {
    let scenario = &resolved.scenario;
    let cycles = cycles.unwrap_or(scenario.cycles);
    if cycles == 0 {
        return Err(SimError::Config {
            field: "cycles".into(),
            message: "0 is invalid: expected at least 1 gait cycle".into(),
        });
    }
    let mut sim = build(resolved, nominal)?;
    let s = &scenario.simulation;
    let period = sim.trajectory_period();
    let steps = cycles as Real * period / s.dt;
    if !(steps <= crate::scenario::MAX_SAMPLES_PER_RUN) {
        return Err(SimError::Config {
            field: "cycles".into(),
            message: format!(
                "{cycles} cycles of {} s at dt = {} s are {steps:.3e} control periods, more than the {:e} allowed",
                cdpr_core::math::Short(period),
                cdpr_core::math::Short(s.dt),
                crate::scenario::MAX_SAMPLES_PER_RUN
            ),
        });
    }
    let total = steps.round() as u64;
    let info = RunInfo {
        name: scenario.name.clone(),
        cables: N,
        total_steps: total,
        dt: s.dt,
        period,
        cycles,
    };
    observer.begin(&info)?;

    let mut summary = RunSummary {
        scenario: scenario.name.clone(),
        description: scenario.description.clone(),
        complete: false,
        error: None,
        law: scenario.controller.law,
        subject: sim.subject().name().into(),
        cables: N,
        ..Default::default()
    };
    let cycle_of = |k: u64| crate::metrics::cycle_of(k as Real * s.dt, period);
    let mut acc = CycleAccumulator::new(1);
    let gravity = nominal.gravity_wrench();
    let plant = scenario.faults.plant(nominal);
    let mut rate_limited = 0u64;
    let mut trip_position: Option<Vector2> = None;
    let mut drift: Real = 0.0;
    let mut hold_feasible = true;
    for k in 0..total {
        let rec = match sim.step() {
            Ok(r) => r,
            Err(e) => {
                summary.error = Some(e.to_string());
                break;
            }
        };
        let cycle = cycle_of(k);
        if trip_position.is_none() && rec.report.tripped.is_some() {
            trip_position = Some(rec.state.pose.xy());
        }
        if let Some(p) = trip_position {
            drift = drift.max((rec.state.pose.xy() - p).norm());
            hold_feasible &= rec.report.hold_feasible;
        }
        let e = rec.state.pose - rec.desired.pose;
        let (tau0, f_hat) = if rec.report.controlled {
            (rec.control.tau0, rec.control.f_hat)
        } else {
            // held (or a repeated command): the effort is what the cables did, J^T tau of
            // the applied tensions at the true pose on the true plant
            let did = plant
                .kinematics(&rec.state.pose)
                .map_or(Wrench::zeros(), |k| -k.cable_wrench(&rec.applied));
            (did, Wrench::zeros())
        };
        acc.add_in(
            &MetricSample {
                dt: s.dt,
                error: &e,
                tau0: &tau0,
                f_hat: &f_hat,
                subject: &rec.subject,
                gravity: &gravity,
                tensions: rec.tensions.as_slice(),
                saturated: rec.report.saturated,
            },
            rec.report.state,
        );
        acc.add_margin(rec.closure_margin);
        rate_limited += rec.report.rate_limited as u64;
        let view = SampleView {
            cycle,
            t: rec.t,
            desired: &rec.desired,
            state: &rec.state,
            control: &rec.control,
            controlled: rec.report.controlled,
            tensions: rec.tensions.as_slice(),
            applied: rec.applied.as_slice(),
            saturated: rec.report.saturated,
            subject: &rec.subject,
            supervisor: rec.report.state,
            tripped: rec.report.tripped,
            closure_margin: rec.closure_margin,
        };
        if let Err(e) = observer.sample(&view) {
            summary.error = Some(e.to_string());
            break;
        }
        if k + 1 == total || cycle_of(k + 1) != cycle {
            let done = acc.close(sim.control().controller().weight_norm(), cycle + 1);
            observer.cycle_done(&done);
            summary.cycles.push(done);
        }
    }
    if let Some(p) = trip_position {
        // the state after the last period counts too
        let end = sim.state().pose.xy();
        drift = drift.max((end - p).norm());
        if !drift.is_finite() {
            drift = Real::INFINITY;
        }
    }
    if summary.error.is_none() {
        summary.complete = true;
    } else if !acc.is_empty() {
        summary
            .cycles
            .push(acc.finish(sim.control().controller().weight_norm()));
    }
    summary.convergence = Convergence::of(&summary.cycles);
    summary.chatter = Chatter::of(
        &summary.cycles,
        scenario.controller.config().accel_filter_time,
    );
    let controller = sim.control().controller();
    summary.final_weights = controller.network().weights().to_vec();
    summary.final_state = controller.state();
    if let Some(sup) = sim.control().supervisor() {
        let first = sup.first_fault();
        summary.supervisor = SupervisorSummary {
            enabled: true,
            final_state: Some(sup.state()),
            tripped_at_s: first.map(|f| f.0),
            reason: first.map(|f| f.1),
            rate_limited_samples: rate_limited,
            failed_cables: sup.failed_cables().numbers().collect(),
            drift_after_trip_m: trip_position.map(|_| drift),
            hold_feasible,
        };
    } else {
        summary.supervisor.final_state = None;
        summary.supervisor.hold_feasible = true;
    }
    Ok(summary)
}
