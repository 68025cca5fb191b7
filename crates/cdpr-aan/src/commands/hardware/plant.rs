//! `plant`: the robot emulator, the simulator's `Emulator` served over UDP.

use super::*;

/// What the emulated robot measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Sends {
    /// Pose and twist (a camera or motion-capture system).
    Pose,
    /// Cable lengths and length rates (winch encoders); the controller estimates the pose.
    Lengths,
    /// Both (a pose sensor beside the encoders): the controller uses the pose and logs the
    /// lengths beside it, which is what a calibration with a pose sensor reads.
    Both,
}

/// Arguments of `plant`.
#[derive(Args)]
pub struct PlantArgs {
    /// Scenario (built-in name or TOML file): robot, subject, faults and period to emulate.
    scenario: String,
    /// Address to listen on, e.g. 127.0.0.1:9000 (port 0 picks a free one; the line
    /// `plant listening on ADDR` on stdout says which).
    #[arg(long, value_name = "ADDR")]
    listen: String,
    /// What the robot measures.
    #[arg(long, value_enum, default_value = "pose")]
    sends: Sends,
    /// Gait cycles to run (default: the scenario's).
    #[arg(long, value_name = "N")]
    cycles: Option<u32>,
    /// Go silent at this time (s), like a crashed robot or a pulled network cable.
    #[arg(long, value_name = "SECONDS")]
    drop_after: Option<f64>,
    /// Probability that a measurement datagram is lost on the way, in [0, 1).
    #[arg(long, default_value_t = 0.0, value_name = "P")]
    loss: f64,
    /// Seed of the loss draws (and of the scenario's random faults).
    #[arg(long, default_value_t = 1, value_name = "S")]
    seed: u64,
    /// Seconds to wait for a controller's hello.
    #[arg(long, default_value_t = 60.0, value_name = "SECONDS")]
    wait: f64,
    /// The robot as built (a robot file): what is emulated, while the controller's scenario
    /// keeps the robot as drawn. Same number of cables. Default: the scenario's
    /// `[faults] true_robot`, else the robot as drawn.
    #[arg(long, value_name = "FILE")]
    true_robot: Option<PathBuf>,
    /// Write what the sensors reported every period (pose sensor, encoders, load cells) to
    /// this CSV file (`sensors.csv`, what `cdpr-aan calibrate` reads), written beside it as
    /// FILE.partial and renamed when the session ends.
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
    /// Pre-shared key file (64 hexadecimal digits, mode 600, from `cdpr-aan keygen`): speak
    /// protocol v2, where every datagram carries a keyed tag and datagrams without it are
    /// dropped. Without a key: protocol v1, no authentication (warned unless on loopback).
    #[arg(long, value_name = "FILE")]
    key: Option<PathBuf>,
}

/// `cdpr-aan plant`: the robot emulator.
pub fn plant(args: PlantArgs) -> Result<()> {
    let (scenario, cycles) = load(&args.scenario, args.cycles)?;
    let listen = parse_addr(&args.listen, "--listen")?;
    if !(args.loss >= 0.0 && args.loss < 1.0) {
        bail!(
            "--loss {} is invalid: expected a probability in [0, 1)",
            args.loss
        );
    }
    if let Some(t) = args.drop_after {
        if !(t.is_finite() && t >= 0.0) {
            bail!("--drop-after {t} is invalid: expected a time >= 0 s");
        }
    }
    let mut scenario = scenario;
    scenario.faults.seed = args.seed;
    let mut resolved = Resolved::load(&scenario, None)?;
    if let Some(path) = &args.true_robot {
        use cdpr_sim::robot_file::{RobotFile, RobotFileExt};
        let truth = RobotFile::load(path).context("--true-robot")?;
        cdpr_sim::run::check_true_robot(&resolved.robot, &truth).context("--true-robot")?;
        resolved.true_robot = Some(truth);
    }
    if let Some(path) = &args.record {
        if path.is_dir() {
            bail!(
                "--record {} is a folder: expected the CSV file to write",
                path.display()
            );
        }
    }
    let n = resolved.robot.cables.len();
    with_cables!(n, N => Ok::<_, cdpr_sim::SimError>(resolved.robot.build::<N>()?).map(|robot| plant_n::<N>(&resolved, &robot, cycles, &args, listen)))?
}

pub(super) fn plant_n<const N: usize>(
    resolved: &Resolved,
    nominal: &cdpr_core::robot::CableRobot<N>,
    cycles: u32,
    args: &PlantArgs,
    listen: SocketAddr,
) -> Result<()> {
    let scenario = &resolved.scenario;
    let dt = scenario.simulation.dt;
    let total = (cycles as Real * resolved.trajectory.period() / dt).round() as u64;
    let framing =
        crate::commands::key::framing(args.key.as_deref(), listen, false, &mut std::io::stderr())?;
    let mut server = PlantServer::bind(listen, framing, dt, N as u8)?;
    let recorder = match &args.record {
        Some(path) => Some(SensorRecorder::create(path, N)?),
        None => None,
    };
    let mut robot = EmulatedRobot {
        emulator: emulator(resolved, nominal)?,
        trajectory: &resolved.trajectory,
        sends: args.sends,
        recorder,
        loss: args.loss,
        rng: Rng::new(args.seed ^ 0x5EED_1055),
        command: Tensions::<N>::repeat(nominal.tension_min),
        running: false,
        trajectory_time: 0.0,
        dt,
    };
    println!("plant listening on {}", server.local_addr()?);
    let _ = std::io::Write::flush(&mut std::io::stdout());
    let controller = server.wait_for_controller(Duration::from_secs_f64(args.wait))?;
    eprintln!("plant: controller at {controller}; {total} periods of {dt} s");
    // the emulator is a test tool: real-time if allowed, silently otherwise
    let _ = enter_realtime(70);
    let served = server.serve(&mut robot, total, args.drop_after)?;
    if let Some(r) = robot.recorder {
        r.finish()?;
    }
    if served.went_silent {
        eprintln!(
            "plant: went silent at t = {} s (--drop-after)",
            served.periods as Real * dt
        );
        return Ok(());
    }
    let (malformed, unauthenticated) = server.refused();
    eprintln!(
        "plant: done; {} measurements dropped (--loss), {} late commands (periods run on the previous command), {malformed} bad datagrams, {unauthenticated} unauthenticated",
        served.unsent, served.late
    );
    Ok(())
}

/// The simulator's emulator as the robot side of a served session: its sensors make the
/// measurement, the command drives its motors, and its trajectory advances while the law
/// is in the loop (as in the simulator).
struct EmulatedRobot<'a, const N: usize> {
    emulator: cdpr_sim::emulator::Emulator<N>,
    trajectory: &'a Trajectory,
    sends: Sends,
    recorder: Option<SensorRecorder>,
    loss: f64,
    rng: Rng,
    command: Tensions<N>,
    running: bool,
    trajectory_time: Real,
    dt: Real,
}

impl<const N: usize> RobotSide for EmulatedRobot<'_, N> {
    type Error = anyhow::Error;

    fn measure(&mut self, _k: u64, t: f64, m: &mut MeasurementPacket) -> Result<bool> {
        // the pose sensor is read when it is sent, or recorded beside the lengths
        let measured = (self.sends != Sends::Lengths || self.recorder.is_some())
            .then(|| self.emulator.measure(t))
            .flatten();
        if self.sends != Sends::Lengths {
            if let Some(measured) = measured {
                m.flags |= FLAG_POSE;
                m.pose = measured.measurement.pose.into();
                m.twist = measured.measurement.velocity.into();
                m.robot_time_ns = (measured.valid_at * 1e9).round() as u64;
            }
        }
        if self.sends != Sends::Pose {
            let (l, rates) = self.emulator.lengths()?;
            m.flags |= FLAG_LENGTHS;
            m.lengths[..N].copy_from_slice(l.as_slice());
            m.length_rates[..N].copy_from_slice(rates.as_slice());
        }
        let load_cells = self.emulator.load_cells();
        if let Some(tensions) = load_cells {
            m.flags |= FLAG_TENSIONS;
            m.tensions[..N].copy_from_slice(tensions.as_slice());
        }
        if let Some(r) = self.recorder.as_mut() {
            let (lengths, _) = self.emulator.lengths()?;
            r.row(&cdpr_sim::calibration::SensorSample {
                t,
                pose: measured.map(|m| (m.measurement.pose, m.measurement.velocity)),
                lengths: lengths.as_slice().to_vec(),
                tensions: load_cells.map(|l| l.as_slice().to_vec()),
            })?;
        }
        Ok(!(self.loss > 0.0 && self.rng.uniform() < self.loss))
    }

    fn advance(&mut self, _k: u64, t: f64, command: Option<&CommandPacket>) -> Result<()> {
        if let Some(c) = command {
            self.command = Tensions::<N>::from_fn(|i, _| c.tensions[i]);
            // the trajectory advances while the law is in the loop, as in the simulator
            self.running = cdpr_io::runtime::mode_state(c.mode)
                .is_some_and(cdpr_core::supervisor::SupervisorState::is_controlling);
        }
        let desired = self.trajectory.sample(self.trajectory_time);
        self.emulator
            .advance(t, &desired, &self.command, None, None)?;
        if self.running {
            self.trajectory_time += self.dt;
        }
        Ok(())
    }
}

/// `plant --record`: `sensors.csv` streamed to `FILE.partial`, renamed to `FILE` at the end.
pub(super) struct SensorRecorder {
    out: BufWriter<std::fs::File>,
    partial: PathBuf,
    path: PathBuf,
    cables: usize,
}

impl SensorRecorder {
    pub(super) fn create(path: &Path, cables: usize) -> Result<Self> {
        use std::io::Write;
        let mut partial = path.as_os_str().to_owned();
        partial.push(".partial");
        let partial = PathBuf::from(partial);
        let file = std::fs::File::create(&partial)
            .with_context(|| format!("--record: cannot create {}", partial.display()))?;
        let mut out = BufWriter::new(file);
        writeln!(out, "{}", cdpr_sim::calibration::csv_header(cables))
            .with_context(|| format!("cannot write {}", partial.display()))?;
        Ok(Self {
            out,
            partial,
            path: path.to_path_buf(),
            cables,
        })
    }

    pub(super) fn row(&mut self, s: &cdpr_sim::calibration::SensorSample) -> Result<()> {
        use std::io::Write;
        writeln!(
            self.out,
            "{}",
            cdpr_sim::calibration::csv_row(s, self.cables)
        )
        .with_context(|| format!("cannot write {}", self.partial.display()))
    }

    pub(super) fn finish(mut self) -> Result<()> {
        use std::io::Write;
        self.out
            .flush()
            .with_context(|| format!("cannot write {}", self.partial.display()))?;
        std::fs::rename(&self.partial, &self.path).with_context(|| {
            format!(
                "cannot move {} to {}",
                self.partial.display(),
                self.path.display()
            )
        })
    }
}
