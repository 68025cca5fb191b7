//! `cdpr-aan`: the command-line tool of the cdpr-aan toolkit.
//!
//! Kinematics and tensions of a planar cable robot, simulation of the assist-as-needed
//! controller, reproduction of Jabbari Asl & Yoon's simulations, and design tools.
//! SI units everywhere: m, rad, kg, N, N m, s.

mod commands;
mod figures;
mod manifest;
mod output;
mod paper_rows;
mod plot;
mod record;
mod report;
mod tables;
mod view;

use clap::{Parser, Subcommand};

/// Cable-driven parallel robots for rehabilitation: model, bounded assist-as-needed
/// controller, simulator and design tools. SI units everywhere (m, rad, kg, N, N m, s).
#[derive(Parser)]
#[command(name = "cdpr-aan", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the built-in robot (or --robot FILE) as a commented TOML file to copy and edit.
    Robot(commands::model::RobotArgs),
    /// Cable lengths (m), Jacobian, null vector of J^T and wrench closure at one pose.
    Kinematics(commands::model::KinematicsArgs),
    /// Cable tensions (N) that apply a wrench to the body at one pose: solves -J^T tau = w.
    Tensions(commands::model::TensionsArgs),
    /// List the built-in scenarios or print one as TOML.
    Scenario {
        #[command(subcommand)]
        action: commands::scenario::ScenarioAction,
    },
    /// Simulate one or more scenarios (built-in names or TOML files); several run in parallel.
    Simulate(commands::sim::SimulateArgs),
    /// Reproduce the paper: sim1, then sim2 and sim3 from sim1's weights, figures and report.
    Reproduce(commands::reproduce::ReproduceArgs),
    /// Wrench-closure and controller-feasible workspace maps, with the gait path on them.
    Workspace(commands::design::WorkspaceArgs),
    /// Sweep scenario keys over a grid (in parallel) and plot last-cycle metrics.
    Sweep(commands::design::SweepArgs),
    /// Run a catalogue of single faults and Monte Carlo trials; report what the supervisor catches.
    Robustness(commands::safety::RobustnessArgs),
    /// Watch a run in the browser: animation to scale and time series, from a results folder
    /// (served on 127.0.0.1), or as one self-contained HTML file with --html.
    View(view::ViewArgs),
    /// A patient's course in the browser, read only, on 127.0.0.1: the store's patients,
    /// each one's sessions (date, law, limits, assistance, error, trips, how to replay it)
    /// and progress figures; JSON at /patients.json and /patient/ID.json.
    Clinic(view::clinic::ClinicArgs),
    /// Emulate a robot over UDP (protocol v1, or v2 with --key) for hardware-in-the-loop
    /// tests of `serve`.
    Plant(commands::hardware::PlantArgs),
    /// Estimate the anchors, attachments, encoder offsets and mass of the robot as built from
    /// a recorded session (serve's session.mcap, or a sensors.csv), with periods held out to
    /// check it: the calibrated robot.toml and a report (docs/calibration.md).
    Calibrate(commands::calibrate::CalibrateArgs),
    /// Run the controller on a robot over UDP (protocol v1, or v2 with --key): session.mcap,
    /// summary.json, weights.csv, and the scenario.toml and robot.toml that made them. Exit
    /// codes: 0 done, 1 refused or failed before the robot moved, 2 held by the supervisor,
    /// 3 robot silent (watchdog), 4 robot ended early, 5 a fault (clock, link, approach),
    /// 6 logging failed, 7 no pose explained the robot's cable lengths (estimation_failed),
    /// 130 interrupted.
    Serve(commands::hardware::ServeArgs),
    /// Write a new random pre-shared key for protocol v2 (`serve --key`, `plant --key`).
    Keygen(commands::key::KeygenArgs),
    /// Patients of the session store (pseudonymous IDs): add, list, show, limits, export, delete.
    Patients {
        #[command(subcommand)]
        action: commands::patients::PatientsAction,
    },
    /// A patient's progress across sessions: progress.csv, figures with trends, progress.md.
    Progress(commands::progress::ProgressArgs),
    /// Every assistance law on the same robot, subject and metrics over an ability sweep:
    /// leaderboard.csv, leaderboard.md and figures (docs/laws.md).
    Benchmark(commands::benchmark::BenchmarkArgs),
    /// Studies across sessions: `recovery`, a simulated patient recovering over weeks.
    Study {
        #[command(subcommand)]
        kind: commands::study::StudyKind,
    },
}

fn main() {
    std::panic::set_hook(Box::new(|info| {
        let payload = info.payload();
        let msg = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.contains("Broken pipe") {
            // the reader of our output went away (`| head`): not an error
            std::process::exit(0);
        }
        if msg.contains("failed printing to stdout") {
            // a full disk or /dev/full behind stdout
            eprintln!(
                "error: cannot write to standard output: {}",
                msg.rsplit(": ").next().unwrap_or(msg)
            );
            std::process::exit(1);
        }
        eprintln!("internal error, this is a bug in cdpr-aan (please report it): {info}");
        if std::thread::current().name() == Some("cdpr-view") {
            // the view's server: its failure ends its request, never the run it shows
            return;
        }
        std::process::exit(101);
    }));
    let cli = Cli::parse();
    // Ctrl-C and SIGTERM: long work stops at the next sample and removes what it staged.
    // Work that does not look (a map, a sweep point) is given 2 s, then the process removes
    // its staging folders and exits 130. `serve` is never cut short: it holds the body first.
    let serve = matches!(cli.command, Command::Serve(_));
    let _ = ctrlc::set_handler(move || {
        output::INTERRUPTED.store(true, std::sync::atomic::Ordering::Relaxed);
        if !serve {
            std::thread::sleep(std::time::Duration::from_secs(2));
            output::abandon();
            eprintln!("error: interrupted; the previous results are unchanged");
            std::process::exit(130);
        }
    });
    let result = match cli.command {
        Command::Robot(a) => commands::model::robot(a),
        Command::Kinematics(a) => commands::model::kinematics(a),
        Command::Tensions(a) => commands::model::tensions(a),
        Command::Scenario { action } => commands::scenario::scenario(action),
        Command::Simulate(a) => commands::sim::simulate(a),
        Command::Reproduce(a) => commands::reproduce::reproduce(a),
        Command::Workspace(a) => commands::design::workspace(a),
        Command::Sweep(a) => commands::design::sweep(a),
        Command::Robustness(a) => commands::safety::robustness(a),
        Command::View(a) => view::view(a),
        Command::Clinic(a) => view::clinic::clinic(a),
        Command::Plant(a) => commands::hardware::plant(a),
        Command::Calibrate(a) => commands::calibrate::run(a),
        Command::Keygen(a) => commands::key::keygen(a),
        Command::Patients { action } => commands::patients::patients(action),
        Command::Progress(a) => commands::progress::progress(a),
        Command::Study { kind } => commands::study::study(kind),
        Command::Benchmark(a) => commands::benchmark::benchmark(a),
        Command::Serve(a) => match commands::hardware::serve(a) {
            Ok(code) => std::process::exit(code),
            Err(e) => Err(e),
        },
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
