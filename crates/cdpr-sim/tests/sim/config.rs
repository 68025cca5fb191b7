//! Scenario and robot files: defaults, unknown keys with their line, validation naming the
//! field, and refusals before any work.

use cdpr_sim::robot_file::{RobotFile, RobotFileExt};
use cdpr_sim::{RunOptions, Scenario, SimError, run};
use std::path::Path;

fn parse(text: &str) -> Result<Scenario, SimError> {
    Scenario::from_toml(text, "test.toml", Path::new("."))
}

#[test]
fn the_issue_example_parses_and_every_key_has_a_default() {
    let s = parse(
        r#"
name = "my-run"
cycles = 5
[trajectory]
kind = "gait"
period = 3.0
[controller]
law = "aan"
rho = 0.1
initial_weights = "zero"
[subject]
kind = "able"
ability = 0.9
[simulation]
dt = 0.001
"#,
    )
    .unwrap();
    assert_eq!(s.name, "my-run");
    assert_eq!(parse("").unwrap().cycles, 5);
    for name in ["sim1", "sim2", "sim3"] {
        let b = Scenario::builtin(name).unwrap();
        let again = parse(&b.to_toml()).unwrap();
        assert_eq!(
            again.controller, b.controller,
            "{name} round-trips through TOML"
        );
    }
}

#[test]
fn unknown_key_is_named_with_its_line() {
    let err = parse("name = \"x\"\n[controller]\nrho = 0.1\ngama = 3\n")
        .unwrap_err()
        .to_string();
    assert!(err.contains("gama") && err.contains("line 4"), "{err}");
    let err = parse("cycles = \"five\"\n").unwrap_err().to_string();
    assert!(err.contains("cycles") || err.contains("line 1"), "{err}");
}

/// Each law's settings live in its own section `[controller.<law>]`; a key of the old flat
/// `[controller]` is refused with one sentence naming its new place, and its line.
#[test]
fn law_settings_have_their_own_section_and_old_keys_name_it() {
    let s = parse(
        "[controller]\nlaw = \"path_tunnel\"\n[controller.path_tunnel]\nwidth = 0.03\nsupport = 2.0\n[controller.minimal_aan]\nbound = 0.04\n",
    )
    .unwrap();
    assert_eq!(s.controller.path_tunnel.width, 0.03);
    assert_eq!(s.controller.path_tunnel.support, 2.0);
    assert_eq!(s.controller.minimal_aan.bound, 0.04);
    assert_eq!(parse(&s.to_toml()).unwrap().controller, s.controller);
    let err = parse("name = \"x\"\n[controller]\ntunnel_width = 0.05\n")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("line 3")
            && err.contains("[controller.path_tunnel]")
            && err.contains("`width`"),
        "{err}"
    );
    for (old, law, new) in cdpr_sim::cdpr_core::controller::MOVED_KEYS {
        let err = parse(&format!("[controller]\n{old} = 1\n"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains(&format!("[controller.{law}]")) && err.contains(new),
            "{err}"
        );
    }
    // a section's own keys are checked as strictly, and bad values name section and key
    let err = parse("[controller.path_tunnel]\nwidht = 0.05\n")
        .unwrap_err()
        .to_string();
    assert!(err.contains("widht") && err.contains("line 2"), "{err}");
    let err = parse("[controller.error_learning]\nforgetting = 2.0\n")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("controller.error_learning") && err.contains("forgetting"),
        "{err}"
    );
}

#[test]
fn validation_names_the_field() {
    let cases = [
        ("[simulation]\ndt = 0.0\n", "simulation.dt"),
        ("[simulation]\ndt = -1e-3\n", "simulation.dt"),
        ("[trajectory]\nperiod = 0.0\n", "trajectory.period"),
        ("[controller]\ngamma = -1.0\n", "controller.gamma"),
        ("[controller]\nepsilon = 2.0\n", "controller.epsilon"),
        ("[controller]\nrho = -0.5\n", "controller.rho"),
        ("[controller]\nneurons = 0\n", "controller.neurons"),
        ("[controller]\nw_max = 0.0\n", "controller.w_max"),
        (
            "[controller]\naccel_filter_time = -0.01\n",
            "controller.accel_filter_time",
        ),
        ("cycles = 0\n", "cycles"),
        ("[trajectory]\nkind = \"csv\"\n", "trajectory.path"),
        (
            "[faults]\ndrop_probability = 1.5\n",
            "faults.drop_probability",
        ),
        ("[supervisor]\nmax_speed = 0.0\n", "supervisor.max_speed"),
    ];
    for (text, field) in cases {
        let err = parse(text).unwrap_err().to_string();
        assert!(err.contains(field), "`{text}` gave `{err}`");
    }
}

#[test]
fn refusals_before_running() {
    let dir = std::env::temp_dir().join(format!("cdpr-aan-config-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // a weights file of the wrong shape
    std::fs::write(dir.join("w.csv"), "w_x,w_y,w_phi\n1,2,3\n").unwrap();
    let s = Scenario::from_toml(
        "[controller]\ninitial_weights = \"w.csv\"\n",
        "s.toml",
        &dir,
    )
    .unwrap();
    let err = run(&s, &RunOptions::default(), &mut ())
        .unwrap_err()
        .to_string();
    assert!(err.contains("1 rows") && err.contains("9 neurons"), "{err}");
    // a trajectory that leaves the wrench-closure workspace: the hip far above the frame
    let s = Scenario::from_toml("[trajectory]\nhip = [0.0, 2.5]\n", "s.toml", &dir).unwrap();
    let err = run(&s, &RunOptions::default(), &mut ())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("leaves the wrench-closure workspace at t = 0.000 s"),
        "{err}"
    );
    // a missing CSV
    let s = Scenario::from_toml(
        "[trajectory]\nkind = \"csv\"\npath = \"nope.csv\"\n",
        "s.toml",
        &dir,
    )
    .unwrap();
    assert!(
        run(&s, &RunOptions::default(), &mut ())
            .unwrap_err()
            .to_string()
            .contains("nope.csv")
    );
    // dt too long for the cycle
    let s = Scenario::from_toml("[simulation]\ndt = 1.0\n", "s.toml", &dir).unwrap();
    assert!(
        run(&s, &RunOptions::default(), &mut ())
            .unwrap_err()
            .to_string()
            .contains("simulation.dt")
    );
    // a CSV trajectory relative to the scenario file runs
    let gait = cdpr_sim::trajectory::Trajectory::Gait(Default::default());
    std::fs::write(dir.join("walk.csv"), gait.to_csv(200)).unwrap();
    let s = Scenario::from_toml(
        "cycles = 1\n[trajectory]\nkind = \"csv\"\npath = \"walk.csv\"\n",
        "s.toml",
        &dir,
    )
    .unwrap();
    assert!(run(&s, &RunOptions::default(), &mut ()).unwrap().complete);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn robot_file_round_trips_and_refuses_nonsense() {
    let text = RobotFile::default().to_commented_toml();
    let back = RobotFile::from_toml(&text, "robot.toml").unwrap();
    assert_eq!(back, RobotFile::default());
    assert_eq!(
        back.build::<4>().unwrap(),
        cdpr_core::robot::CableRobot::paper()
    );
    let err = RobotFile::from_toml("mas = 3\n", "r.toml")
        .unwrap_err()
        .to_string();
    assert!(err.contains("mas") && err.contains("line 1"), "{err}");
    // a value the robot refuses is refused on reading, with the file, line and key
    let mass_line = text.lines().position(|l| l.starts_with("mass =")).unwrap() + 1;
    let err = RobotFile::from_toml(&text.replace("mass = 6.0", "mass = -6.0"), "r.toml")
        .unwrap_err()
        .to_string();
    assert!(
        err.starts_with(&format!(
            "r.toml: line {mass_line}, key `mass`: -6 is invalid"
        )),
        "{err}"
    );
    let three = "[[cables]]\nanchor = [0.0, 1.0]\nattachment = [0.0, 0.0]\n".repeat(3);
    assert!(
        RobotFile::from_toml(&three, "r.toml")
            .unwrap_err()
            .to_string()
            .contains("3 cables")
    );
}

#[test]
fn with_value_sets_dotted_keys() {
    let s = Scenario::builtin("sim2").unwrap();
    assert_eq!(
        s.with_value("subject.ability", 0.3)
            .unwrap()
            .subject
            .ability,
        0.3
    );
    assert_eq!(
        s.with_value("controller.rho", 0.5).unwrap().controller.rho,
        0.5
    );
    assert_eq!(s.with_value("cycles", 2.0).unwrap().cycles, 2);
    assert_eq!(
        s.with_value("trajectory.period", 4.0)
            .unwrap()
            .trajectory
            .period,
        Some(4.0)
    );
    assert!(
        s.with_value("subject.abilty", 0.3)
            .unwrap_err()
            .to_string()
            .contains("abilty")
    );
    assert!(
        s.with_value("simulation.dt", -1.0)
            .unwrap_err()
            .to_string()
            .contains("simulation.dt")
    );
    assert!(s.with_value("cycles", 2.5).is_err());
}

/// `examples/six-cable-robot.toml` describes exactly `CableRobot::six_cable_example()` (the
/// robot the core's tests and benchmarks use), so the file and the code cannot drift.
#[test]
fn six_cable_example_file_matches_the_code() {
    let path = format!(
        "{}/../../examples/six-cable-robot.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let file = RobotFile::load(std::path::Path::new(&path)).unwrap();
    let robot = file.build::<6>().unwrap();
    assert_eq!(robot, cdpr_core::robot::CableRobot::six_cable_example());
}

/// A weights file whose first line is `NaN,1,2` is a bad weight, not a header to skip; a
/// byte-order mark before a real header is accepted.
#[test]
fn weights_nan_first_row_is_refused_and_bom_accepted() {
    let e = cdpr_sim::weights::parse("NaN,1,2\n1,2,3\n", "w.csv", 2).unwrap_err();
    assert!(e.to_string().contains("w.csv"), "{e}");
    let ok = cdpr_sim::weights::parse("\u{feff}w_x,w_y,w_phi\n1,2,3\n4,5,6\n", "w.csv", 2).unwrap();
    assert_eq!(ok.len(), 2);
}

/// Files of v0.1 load unchanged and mean the same, but for the one key v0.3 removed:
/// every key of a scenario as v0.1 wrote it (`scenario show sim2`, uncommented) is sim2
/// exactly, and v0.1's printed robot file is the paper's robot. The configurations come
/// from the core's own (de)serialisation, so this pins the file format across that change.
/// `[link] watchdog_periods` silently replaced the supervisor's watchdog in serve (v0.2);
/// it is now refused with a sentence that names the key to use instead.
#[test]
fn v0_1_files_load_unchanged() {
    let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/sim/v0.1"));
    let original = dir.join("every-key.toml").display().to_string();
    let e = Scenario::resolve(&original).unwrap_err().to_string();
    assert!(
        e.contains("link.watchdog_periods") && e.contains("supervisor.watchdog_periods"),
        "{e}"
    );
    let text = std::fs::read_to_string(&original)
        .unwrap()
        .replace("watchdog_periods = 20\n", "");
    let scratch = std::env::temp_dir().join(format!("cdpr-v01-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).unwrap();
    let file = scratch.join("every-key.toml");
    std::fs::write(&file, text).unwrap();
    let every = Scenario::resolve(&file.display().to_string()).unwrap();
    let sim2 = Scenario::builtin("sim2").unwrap();
    assert_eq!(every.controller, sim2.controller);
    assert_eq!(every.supervisor, sim2.supervisor);
    assert_eq!(every.faults, sim2.faults);
    assert_eq!(every.subject, sim2.subject);
    assert_eq!(every.simulation, sim2.simulation);
    assert_eq!(every.to_toml(), sim2.to_toml());
    let robot = RobotFile::load(&dir.join("robot.toml")).unwrap();
    assert_eq!(robot, RobotFile::default());
}

/// Every scenario and robot file in the repository loads and passes the checks made before
/// a run: the examples and the built-in scenarios.
#[test]
fn every_file_in_the_repository_loads() {
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
    let mut files: Vec<_> = ["examples", "crates/cdpr-sim/scenarios"]
        .iter()
        .flat_map(|d| std::fs::read_dir(root.join(d)).unwrap())
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 8, "{files:?}");
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        if text.contains("[[cables]]") {
            RobotFile::load(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        } else {
            let s = Scenario::resolve(&f.display().to_string())
                .unwrap_or_else(|e| panic!("{}: {e}", f.display()));
            cdpr_sim::run::preflight(&s).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        }
    }
}

/// Every law declares the settings a fair tuning may change, with ranges: each is a real
/// scalar key of a scenario, both ends of its range are valid settings, and the law's
/// default lies inside it (weight support: when absent, the law's default fraction).
#[test]
fn every_law_declares_its_free_parameters_with_valid_ranges() {
    use cdpr_sim::cdpr_core::controller::ControlLaw;
    for law in ControlLaw::ALL {
        let free = law.free_parameters();
        assert!(!free.is_empty(), "{law}");
        let base = Scenario::resolve("sim2")
            .unwrap()
            .with_values(&[(
                "controller.law".into(),
                toml::Value::String(law.name().into()),
            )])
            .unwrap();
        let doc = toml::Table::try_from(&base).unwrap();
        for p in free {
            assert!(p.lo < p.hi && (!p.log || p.lo > 0.0), "{law} {p:?}");
            for v in [p.lo, p.hi] {
                let s = base.with_values(&[(p.key.to_string(), toml::Value::Float(v))]);
                assert!(s.is_ok(), "{law} {} = {v}: {:?}", p.key, s.err());
            }
            let mut at: Option<&toml::Value> = None;
            let mut table = &doc;
            for part in p.key.split('.') {
                at = table.get(part);
                if let Some(toml::Value::Table(t)) = at {
                    table = t;
                }
            }
            let default = match at {
                Some(v) => v
                    .as_float()
                    .unwrap_or_else(|| panic!("{law} {} is not a number", p.key)),
                None if p.key == "controller.weight_support" => law.default_support(),
                None => panic!("{law}: {} is not a key", p.key),
            };
            assert!(
                default >= p.lo && default <= p.hi,
                "{law} {}: {default} outside",
                p.key
            );
        }
    }
}
