//! `serve`: the controller on a robot reached over UDP, its control thread and the
//! logging side that never stops it.

use super::*;

/// Arguments of `serve`.
#[derive(Args)]
pub struct ServeArgs {
    /// Scenario (built-in name or TOML file): controller, supervisor, trajectory, robot model.
    scenario: String,
    /// The robot's address, e.g. 127.0.0.1:9000.
    #[arg(long, value_name = "ADDR")]
    robot: String,
    /// Output folder (session.mcap, summary.json, weights.csv, and the scenario.toml and
    /// robot.toml that made them); published only when the session ends.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Gait cycles to run (default: the scenario's).
    #[arg(long, value_name = "N")]
    cycles: Option<u32>,
    /// Who sets the period: the robot's measurements (`robot`, default) or cdpr-aan's own
    /// monotonic clock (`own`, for robots that only accept commands).
    #[arg(long, value_enum, default_value = "robot")]
    clock: Clock,
    /// SCHED_FIFO priority of the control thread (1-99); 0 runs it as a normal thread.
    #[arg(long, default_value_t = 80, value_name = "P")]
    priority: u8,
    /// Seconds to wait for the robot's first measurement.
    #[arg(long, default_value_t = 10.0, value_name = "SECONDS")]
    wait: f64,
    /// Show the session live in the browser at http://127.0.0.1:PORT/?live (fed from the
    /// logging thread at 40 Hz, never from the control thread).
    #[arg(long, value_name = "PORT")]
    view: Option<u16>,
    /// Record the session as one of this patient's in the session store (their therapist
    /// limits applied first); see docs/sessions.md.
    #[arg(long, value_name = "ID")]
    patient: Option<String>,
    /// Start from the final weights of the patient's last completed session (same robot
    /// and law, weights within W_max), with --patient.
    #[arg(long, requires = "patient")]
    resume: bool,
    #[command(flatten)]
    db: crate::commands::db::DbArgs,
    /// Pre-shared key file (64 hexadecimal digits, mode 600, from `cdpr-aan keygen`): speak
    /// protocol v2, where every datagram carries a keyed tag and datagrams without it are
    /// dropped. Without a key: protocol v1, no authentication (warned unless on loopback).
    #[arg(long, value_name = "FILE")]
    key: Option<PathBuf>,
    /// Largest RMS length residual (m) a robot that sends cable lengths may leave before its
    /// pose estimate fails (`estimation_failed`). Default 0.001, above encoder noise and
    /// below a slipped cable. A robot not yet calibrated (anchors millimetres off the
    /// drawings) needs more for its calibration session, e.g. 0.01 (docs/calibration.md).
    #[arg(long, default_value_t = 1e-3, value_name = "M")]
    max_length_residual: f64,
    /// Where the body rests when the session begins, X,Y,PHI (m, m, rad): until a pose is
    /// measured or estimated, the hold carries the body's weight there (and a robot that
    /// sends lengths has its first estimate started from it). Default: the trajectory's
    /// start, where `plant` places the body.
    #[arg(long, value_name = "X,Y,PHI", allow_hyphen_values = true)]
    start_pose: Option<String>,
}

/// Who sets the period.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Clock {
    /// The robot's measurements.
    Robot,
    /// cdpr-aan's monotonic clock.
    Own,
}

/// The trajectory as the control thread samples it.
pub(super) struct Desired(Trajectory);

impl Reference for Desired {
    fn desired(&self, t: Real) -> DesiredState {
        self.0.sample(t)
    }
}

/// `cdpr-aan serve`: the controller, on a robot reached over UDP. Exit codes: 0 the session
/// ran its cycles and ended running, 2 it ran its cycles but ended holding or degraded
/// (summary.json says why), 3 the robot went silent (watchdog, in any state), 4 the robot
/// ended the session early, 5 a fault ended it (clock, link, approach), 6 the session log
/// could not be written (control held and ended), 7 the robot sent cable lengths that no
/// pose explained within the residual limit for longer than the watchdog (before the
/// first pose: the session never left Ready), 130 interrupted (Ctrl-C or `stop`).
/// Every ending after the robot answered goes through the hold ramp and END.
pub fn serve(args: ServeArgs) -> Result<i32> {
    let (scenario, cycles) = load(&args.scenario, args.cycles)?;
    let robot_addr = parse_addr(&args.robot, "--robot")?;
    if !(args.wait.is_finite() && args.wait > 0.0 && args.wait <= 3600.0) {
        bail!(
            "--wait {} is invalid: expected a time in (0, 3600] s",
            args.wait
        );
    }
    if !(args.max_length_residual.is_finite() && (1e-5..=0.05).contains(&args.max_length_residual))
    {
        bail!(
            "--max-length-residual {} is invalid: expected 1e-5 to 0.05 m",
            args.max_length_residual
        );
    }
    let start_pose = args
        .start_pose
        .as_deref()
        .map(|text| {
            crate::commands::parse_triple(text, "--start-pose")
                .map(|[x, y, phi]| cdpr_core::math::Pose::new(x, y, phi))
        })
        .transpose()?;
    // a user's folder or file, or a bad key, is refused before anything is done
    crate::output::check_target(&args.out)?;
    let framing = crate::commands::key::framing(
        args.key.as_deref(),
        robot_addr,
        true,
        &mut std::io::stderr(),
    )?;
    // a patient's session: the store, the patient, their limits and --resume, all checked
    // before the robot is contacted
    let patient = match &args.patient {
        Some(id) => {
            cdpr_store::check_patient_id(id)?;
            let store = args.db.open_existing()?;
            let today = cdpr_store::Date::today();
            let prepared =
                crate::commands::patients::prepare(&store, id, &scenario, args.resume, today)?;
            if let Some(note) = &prepared.fresh_start {
                eprintln!("note: {note}");
            }
            preflight(&prepared.scenario)
                .with_context(|| format!("scenario `{}`", prepared.scenario.name))?;
            Some((id.as_str(), store, prepared))
        }
        None => None,
    };
    let (scenario, weights) = match &patient {
        Some((_, _, p)) => (p.scenario.clone(), p.initial_weights.clone()),
        None => (scenario, None),
    };
    let resolved = Resolved::load(&scenario, weights)?;
    let n = resolved.robot.cables.len();
    let (code, summary) = with_cables!(n, N => Ok::<_, cdpr_sim::SimError>(resolved.robot.build::<N>()?).map(|robot| serve_n::<N>(&resolved, &robot, cycles, &args, robot_addr, framing, start_pose)))??;
    if let Some((id, mut store, prepared)) = patient {
        let recording = crate::commands::patients::Recording {
            patient: id,
            date: cdpr_store::Date::today(),
            source: "serve",
            dt: scenario.simulation.dt,
            dead_zone: None,
            limits: prepared.limits.as_ref(),
            in_force: &prepared.in_force,
        };
        if !store.still_at_path() {
            // the file opened was moved or replaced during the session: writing into it
            // would put the session where nobody looks, writing into the new one would put
            // it into another store; neither is recorded
            eprintln!(
                "error: the session store {} was moved or replaced during the session, so the session in {} is not recorded for patient {id} (in neither file)",
                store.path().display(),
                args.out.display()
            );
            return Ok(6);
        }
        match crate::commands::patients::record_folder(&mut store, &recording, &summary, &args.out)
        {
            Ok(sid) => println!(
                "session {sid} of patient {id} recorded in {}{}",
                store.path().display(),
                prepared
                    .resumed_from
                    .map(|(r, d)| format!(", resumed from session {r} of {d}"))
                    .unwrap_or_default()
            ),
            Err(e) => {
                // the session ran and its folder is published; only the store lacks it
                eprintln!(
                    "error: the session in {} could not be recorded for patient {id}: {e:#}",
                    args.out.display()
                );
                return Ok(6);
            }
        }
    }
    Ok(code)
}

/// Prints a line on stdout; a closed stdout (`serve | head -1`) is not a reason to stop
/// controlling, so the error is remembered and printing stops.
pub(super) struct Console {
    closed: bool,
}

impl Console {
    pub(super) fn line(&mut self, text: std::fmt::Arguments<'_>) {
        use std::io::Write;
        if !self.closed {
            let mut out = std::io::stdout().lock();
            self.closed = writeln!(out, "{text}").and_then(|()| out.flush()).is_err();
        }
    }
}

/// Operator commands on stdin, one word a line; bytes that are not UTF-8 or lines too
/// long are reported and skipped, and stdin closing ends only this reader.
pub(super) fn read_operator(mut operator_tx: rtrb::Producer<Operator>) {
    use std::io::Read;
    let stdin = std::io::stdin();
    let mut lock = stdin.lock();
    let mut buf = Vec::with_capacity(256);
    loop {
        buf.clear();
        match (&mut lock).take(256).read_until(b'\n', &mut buf) {
            Ok(0) | Err(_) => break,
            Ok(_) => {}
        }
        let line = String::from_utf8_lossy(&buf);
        let op = match line.trim() {
            "hold" => Operator::Hold,
            "resume" => Operator::Resume,
            "reset" => Operator::Reset,
            "stop" => Operator::Stop,
            "" => continue,
            other => {
                let shown: String = other.chars().take(40).collect();
                eprintln!("serve: unknown command `{shown}` (hold, resume, reset, stop)");
                continue;
            }
        };
        if operator_tx.push(op).is_err() {
            eprintln!(
                "serve: too many commands at once; `{}` ignored",
                line.trim()
            );
        }
    }
}

pub(super) fn serve_n<const N: usize>(
    resolved: &Resolved,
    nominal: &cdpr_core::robot::CableRobot<N>,
    cycles: u32,
    args: &ServeArgs,
    robot_addr: SocketAddr,
    framing: cdpr_io::protocol::auth::Framing,
    start_pose: Option<cdpr_core::math::Pose>,
) -> Result<(i32, cdpr_sim::run::RunSummary)> {
    let scenario = &resolved.scenario;
    let w0 = resolved.initial_weights.clone();
    let control: ControlLoop<N> = control_loop(resolved, nominal)?;
    let trajectory = resolved.trajectory.clone();
    let period = trajectory.period();
    let dt = scenario.simulation.dt;
    let started = Started::now();
    let mut config = RuntimeConfig::new(
        dt,
        cycles as Real * period,
        match args.clock {
            Clock::Robot => ClockMode::Robot,
            Clock::Own => ClockMode::Own,
        },
    );
    config.stop_hold_time = scenario.supervisor.hold_ramp_time;
    let start = start_pose.unwrap_or(trajectory.sample(0.0).pose);
    // before the first pose the hold carries the weight there: a start pose where no
    // tensions can (outside the frame, or a typo) is refused before the robot is contacted
    let holdable = nominal.kinematics(&start).ok().and_then(|kin| {
        cdpr_core::tension::distribute(
            &kin,
            &(-nominal.gravity_wrench()),
            nominal.tension_min,
            nominal.tension_max,
            cdpr_core::tension::TensionMethod::Bounded,
        )
        .ok()
    });
    if holdable.is_none() {
        bail!(
            "the start pose ({}, {}, {}) is outside what the robot's cables can hold: no tensions within [{}, {}] N carry the body's weight there (--start-pose, or the trajectory's start)",
            start.x,
            start.y,
            start.z,
            nominal.tension_min,
            nominal.tension_max
        );
    }
    config.start_pose = Some(start);
    // everything that can be refused is checked before the robot is contacted: the view's
    // port, the output folder, the socket
    let live = match args.view {
        Some(port) => Some(crate::view::start_live(
            port,
            &scenario.name,
            &cdpr_sim::robot_file::RobotFile::from_robot(&scenario.name, nominal),
        )?),
        None => None,
    };
    let folder = OutputFolder::begin(&args.out)?;
    let staging = folder.path().to_path_buf();
    let mut log = SessionLog::create(&staging.join("session.mcap"))?;
    let protocol_version = framing.version();
    let link = UdpLink::connect(
        robot_addr,
        LinkLimits {
            cables: N as u8,
            sequence_window: config.sequence_window,
        },
        framing,
    )?;
    let (mut records_tx, mut records_rx) = rtrb::RingBuffer::<PeriodRecord<N>>::new(1 << 14);
    let (operator_tx, mut operator_rx) = rtrb::RingBuffer::<Operator>::new(64);
    let sensing = Sensing::Lengths(LengthEstimator::new(
        scenario.faults.model(nominal),
        EstimatorConfig {
            max_residual: args.max_length_residual,
            ..EstimatorConfig::default()
        },
    ));
    let priority = args.priority;
    let wait = Duration::from_secs_f64(args.wait);
    let reference = Desired(trajectory);
    // the session's stop: Ctrl-C, or a failure on this (logging) side
    let session_stop: &'static AtomicBool = Box::leak(Box::new(AtomicBool::new(false)));
    let (hello_tx, hello_rx) = std::sync::mpsc::channel::<u32>();
    let worker = std::thread::Builder::new()
        .name("cdpr-control".into())
        .spawn(move || {
            // real time first: locking memory takes milliseconds, not to be spent mid-session
            let status = (priority > 0).then(|| enter_realtime(priority));
            // everything a period needs is allocated before the robot's first measurement
            let mut runtime = match Runtime::new(control, link, MonotonicClock, sensing, config) {
                Ok(r) => r,
                Err(e) => return (Err(e), status),
            };
            let first = match runtime.link_mut().wait_for_robot(wait) {
                Ok(f) => f,
                Err(e) => return (Err(e), status),
            };
            runtime.begin(first);
            let _ = hello_tx.send(first.flags);
            let outcome = run(
                runtime,
                &reference,
                Channels {
                    records: &mut records_tx,
                    operator: &mut operator_rx,
                    stop: session_stop,
                },
            );
            (Ok(outcome), status)
        })
        .context("cannot start the control thread")?;
    let sends = match hello_rx.recv() {
        Ok(flags) if flags & FLAG_POSE != 0 && flags & FLAG_LENGTHS != 0 => "pose_and_lengths",
        Ok(flags) if flags & FLAG_POSE != 0 => "pose",
        Ok(flags) if flags & FLAG_LENGTHS != 0 => "lengths",
        Ok(_) => "nothing",
        Err(_) => {
            let (outcome, _) = worker
                .join()
                .map_err(|_| anyhow::anyhow!("the control thread panicked"))?;
            drop(folder);
            outcome?;
            bail!("the control thread ended before the session started");
        }
    };
    let plural = if cycles == 1 { "" } else { "s" };
    eprintln!("serve: robot at {robot_addr} sends {sends}; {cycles} cycle{plural} of {period} s");
    std::thread::spawn(move || read_operator(operator_tx));
    let mut console = Console { closed: false };
    let mut metrics = Metrics::new(dt, period, nominal.gravity_wrench());
    let live_every = ((1.0 / (40.0 * dt)).round() as u64).max(1);
    let mut logged = 0u64;
    let mut log_error: Option<anyhow::Error> = None;
    loop {
        if crate::output::interrupted() {
            session_stop.store(true, std::sync::atomic::Ordering::Relaxed);
        }
        let mut any = false;
        while let Ok(r) = records_rx.pop() {
            any = true;
            // a log that cannot be written stops the session through the hold, never at once
            if log_error.is_none() {
                if let Err(e) = log.write(&r) {
                    eprintln!("serve: {e}; holding and ending the session");
                    log_error = Some(e.into());
                    session_stop.store(true, std::sync::atomic::Ordering::Relaxed);
                }
            }
            if let Some(live) = &live
                && logged % live_every == 0
            {
                let row = crate::view::session_row(&SessionPeriod::of(&r), period);
                live.send("sample", &serde_json::Value::Object(row));
            }
            logged += 1;
            if let Some(done) = metrics.add(&r, nominal) {
                print_cycle(&mut console, &done);
            }
        }
        if worker.is_finished() && records_rx.is_empty() {
            break;
        }
        if !any {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    let (outcome, status) = worker
        .join()
        .map_err(|_| anyhow::anyhow!("the control thread panicked"))?;
    let outcome = outcome?;
    if let Some(status) = &status {
        for w in status.warnings() {
            eprintln!("{w}");
        }
    }
    let cycles_done = metrics.finish(&outcome.control);
    if let Some(last) = cycles_done.last() {
        print_cycle(&mut console, last);
    }
    if log_error.is_none() {
        if let Err(e) = log.finish() {
            eprintln!("serve: {e}");
            log_error = Some(e.into());
        }
    }
    let mut summary = summary_json(scenario, sends, &outcome, &cycles_done, status.as_ref());
    if let Some(sup) = summary["supervisor"].as_object_mut()
        && let serde_json::Value::Object(extra) = metrics.supervision()
    {
        sup.extend(extra);
    }
    summary["link"]["protocol_version"] = json!(protocol_version);
    let weights = cdpr_sim::weights::to_csv(outcome.control.controller().network().weights());
    let written = write_atomic(
        &staging.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )
    // the final weights, to start the next session from (`initial_weights = "weights.csv"`)
    .and_then(|()| write_atomic(&staging.join("weights.csv"), weights.as_bytes()))
    .and_then(|()| {
        manifest::write_study_of(
            &staging,
            &started,
            scenario,
            cycles,
            Some(&w0),
            &[("robot_address", serde_json::json!(robot_addr.to_string()))],
        )
    });
    if let Some(live) = live {
        live.finish(&summary);
    }
    // whatever was logged is published, even after a logging failure
    let published = written.and_then(|()| folder.publish());
    let state = outcome.control.state();
    let (code, what) = match outcome.ending {
        _ if log_error.is_some() => (6, "the session log could not be written: held and ended"),
        Ending::Completed if state == cdpr_core::supervisor::SupervisorState::Running => {
            (0, "completed")
        }
        Ending::Completed => (2, "completed, but the supervisor is not running"),
        Ending::Watchdog => (3, "the robot went silent: watchdog"),
        Ending::RobotEnded => (4, "the robot ended the session early"),
        Ending::Fault(_) => (5, "a fault ended the session after the hold"),
        Ending::EstimationFailed => (
            7,
            "no pose explained the robot's cable lengths: held and ended",
        ),
        Ending::Interrupted => (130, "interrupted after a hold"),
    };
    let reason = outcome
        .control
        .supervisor()
        .and_then(|s| s.first_fault())
        .map(|(t, r)| format!(" (first fault: {} at t = {t:.3} s)", r.name()))
        .unwrap_or_default();
    console.line(format_args!(
        "serve: {what} at t = {:.3} s, supervisor {}{reason}; {} measurements, {} lost, {} out of order; commands late by serve's compute {}, applied late by the robot's echoes {}; files in {}",
        outcome.last_time,
        state.name(),
        outcome.link.received,
        outcome.link.lost,
        outcome.link.out_of_order,
        outcome.link.late,
        outcome.timing.late_by_echo,
        args.out.display()
    ));
    for line in period_accounts(&outcome, args.max_length_residual) {
        eprintln!("serve: {line}");
    }
    published?;
    let run = metrics.run_summary(scenario, &outcome, cycles_done);
    Ok((code, run))
}

pub(super) fn print_cycle(console: &mut Console, c: &CycleMetrics) {
    console.line(format_args!(
        "cycle {:>3}  rms e {:.5} m  max e {:.5} m  effort {:.2} N s  |W| {:.3}",
        c.cycle,
        c.rms_position_error_m,
        c.max_position_error_m,
        c.effort_integral,
        c.final_w_hat_norm
    ));
}

/// The periods that ran without a pose, one sentence for each cause: the robot's
/// measurement never came (missing), datagrams refused (malformed, unauthenticated, another
/// cable count), lengths that no pose explained (unestimated, with the residual and the
/// way on).
pub(super) fn period_accounts<const N: usize>(o: &Outcome<N>, limit: f64) -> Vec<String> {
    let mut lines = Vec::new();
    let l = &o.link;
    if l.missing > 0 {
        lines.push(format!(
            "{} periods ran without a measurement: none arrived in time (missing)",
            l.missing
        ));
    }
    let refused = l.malformed + l.unauthenticated + l.wrong_cables;
    if refused > 0 {
        lines.push(format!(
            "{refused} datagrams from the robot were refused: {} malformed, {} unauthenticated, {} of another cable count",
            l.malformed, l.unauthenticated, l.wrong_cables
        ));
    }
    let e = &o.estimation;
    if e.unestimated > 0 {
        let why = match e.last_error {
            Some(cdpr_core::estimate::EstimateError::Inconsistent { residual, limit }) => format!(
                "the drawn geometry leaves an RMS length residual of {:.2} mm against the limit of {:.2} mm",
                residual * 1e3,
                limit * 1e3
            ),
            Some(other) => other.to_string(),
            None => format!("limit {:.2} mm", limit * 1e3),
        };
        let first = if e.estimated == 0 {
            "no pose was ever estimated, so the law never started; "
        } else {
            ""
        };
        lines.push(format!(
            "{} measurements had cable lengths that no pose explained (unestimated): {why}; {first}calibrate the robot (docs/calibration.md) and serve with the calibrated robot file, or, for a calibration session only, raise --max-length-residual (e.g. 0.01)",
            e.unestimated
        ));
    }
    lines
}
