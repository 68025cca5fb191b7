//! The robot description file (TOML): what `cdpr-aan robot` prints and `--robot FILE` reads.

use crate::SimError;
use cdpr_core::math::Real;
pub use cdpr_core::robot::RobotDescription;
use std::path::Path;

/// Most cables a robot file may describe (the simulator is compiled for 4 to 8).
pub use cdpr_core::robot::MAX_CABLES;

/// A robot file is the core's [`RobotDescription`], key for key.
pub type RobotFile = RobotDescription;

/// Reading and writing robot files (TOML): what `cdpr-aan robot` prints and `--robot FILE`
/// reads. Bring it into scope to call `RobotFile::load(path)`.
pub trait RobotFileExt: Sized {
    /// Parses TOML text; `source` names it in errors (unknown keys are refused, with line).
    fn from_toml(text: &str, source: &str) -> Result<Self, SimError>;
    /// Reads and parses a robot file.
    fn load(path: &Path) -> Result<Self, SimError>;
    /// The file as TOML with a comment on every key (units, defaults).
    fn to_commented_toml(&self) -> String;
}

/// Whether the TOML `text` has a top-level `cables` key (`[[cables]]` or `cables = [...]`).
fn has_cables_key(text: &str) -> bool {
    text.parse::<toml::Table>()
        .is_ok_and(|t| t.contains_key("cables"))
}

/// The 1-based line of the top-level `key = ...` in a robot file's text, if it is set there.
fn key_line(text: &str, key: &str) -> Option<usize> {
    text.lines()
        .take_while(|l| !l.trim_start().starts_with('['))
        .position(|l| l.split_once('=').is_some_and(|(k, _)| k.trim() == key))
        .map(|i| i + 1)
}

/// The 1-based line of the `[[cables]]` header of cable `k` (1-based), if there is one.
fn cable_line(text: &str, k: usize) -> Option<usize> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| l.trim_start().starts_with("[[cables]]"))
        .nth(k.checked_sub(1)?)
        .map(|(i, _)| i + 1)
}

/// Checks the values of a parsed robot file as building the robot will; an error names the
/// file, the line and the key (for a pair of keys, both, with the one the user set first).
fn check_values(file: &RobotDescription, text: &str, source: &str) -> Result<(), SimError> {
    use cdpr_core::ModelError;
    let fail = |message: String| SimError::File {
        path: source.to_string(),
        message,
    };
    let at = |line: Option<usize>| {
        line.map_or_else(|| "unset, default".to_string(), |l| format!("line {l}"))
    };
    let short = |v: Real| cdpr_core::math::Short(v).to_string();
    if file.tension_max.is_finite()
        && file.tension_min.is_finite()
        && file.tension_min >= 0.0
        && file.tension_max > 0.0
        && file.tension_max <= file.tension_min
    {
        let (min_at, max_at) = (key_line(text, "tension_min"), key_line(text, "tension_max"));
        // the key the file sets is the one to change; both set: the floor, named first
        let (key, value, line, other, other_value, other_line) =
            if min_at.is_some() || max_at.is_none() {
                (
                    "tension_min",
                    file.tension_min,
                    min_at,
                    "tension_max",
                    file.tension_max,
                    max_at,
                )
            } else {
                (
                    "tension_max",
                    file.tension_max,
                    max_at,
                    "tension_min",
                    file.tension_min,
                    min_at,
                )
            };
        let relation = if key == "tension_min" {
            "below"
        } else {
            "above"
        };
        return Err(fail(format!(
            "{}, key `{key}`: {} N is invalid: it must be {relation} `{other}` = {} N ({})",
            at(line),
            short(value),
            short(other_value),
            at(other_line)
        )));
    }
    let built = crate::with_cables!(file.cables.len(), N => {
        file.build::<N>().map(|_| ()).map_err(SimError::from)
    });
    match built {
        Err(SimError::Model(ModelError::Parameter {
            name,
            value,
            expected,
        })) => Err(fail(format!(
            "{}, key `{name}`: {} is invalid: expected {expected}",
            at(key_line(text, name)),
            short(value)
        ))),
        Err(SimError::Model(ModelError::CoincidentAnchors { first, second })) => {
            Err(fail(format!(
                "{}, cable {second} (`anchor`): its anchor coincides with that of cable {first} ({})",
                at(cable_line(text, second)),
                at(cable_line(text, first))
            )))
        }
        Err(SimError::Model(ModelError::GeometryOutOfRange { cable })) => Err(fail(format!(
            "{}, cable {cable}: `anchor` or `attachment` is not a finite number within {} m of the origin",
            at(cable_line(text, cable)),
            cdpr_core::robot::MAX_COORDINATE
        ))),
        Err(other) => Err(fail(other.to_string())),
        Ok(()) => Ok(()),
    }
}

impl RobotFileExt for RobotDescription {
    fn from_toml(text: &str, source: &str) -> Result<Self, SimError> {
        let file: Self = crate::input::parse_toml(text, source)?;
        // every other key has the paper's value as its default; the cables do not: a file
        // without them would silently be the paper's robot
        if !has_cables_key(text) {
            let lines = text.lines().count().max(1);
            return Err(SimError::File {
                path: source.to_string(),
                message: format!(
                    "line {lines}: the robot file ends without any [[cables]] table: list its 4 to 8 cables (`cdpr-aan robot` prints a file to edit)"
                ),
            });
        }
        let n = file.cables.len();
        if !(4..=MAX_CABLES).contains(&n) {
            return Err(SimError::CableCount(n));
        }
        check_values(&file, text, source)?;
        Ok(file)
    }

    fn load(path: &Path) -> Result<Self, SimError> {
        let text = crate::read_input(path, "robot file")?;
        Self::from_toml(&text, &path.display().to_string())
    }

    fn to_commented_toml(&self) -> String {
        let arr = |v: &[Real]| {
            format!(
                "[{}]",
                v.iter()
                    .map(|x| format!("{x:?}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        };
        let mut s = String::new();
        s.push_str("# A planar cable-driven parallel robot for cdpr-aan (SI units).\n");
        s.push_str(
            "# Every key but the [[cables]] is optional; a missing key takes the value shown (the paper's robot).\n\n",
        );
        s.push_str(&format!("name = {:?}\n", self.name));
        s.push_str(&format!(
            "mass = {:?}               # body mass m, kg\n",
            self.mass
        ));
        s.push_str(&format!(
            "inertia = {:?}           # body moment of inertia I, kg m^2\n",
            self.inertia
        ));
        s.push_str(&format!(
            "gravity = {:?}           # g along -y, m/s^2\n",
            self.gravity
        ));
        s.push_str(&format!(
            "viscous_friction = {}   # diag F_d: N s/m, N s/m, N m s/rad\n",
            arr(self.viscous_friction.as_slice())
        ));
        s.push_str(&format!(
            "coulomb_friction = {}   # F_s magnitudes: N, N, N m\n",
            arr(self.coulomb_friction.as_slice())
        ));
        s.push_str(&format!(
            "tension_min = {:?}       # lowest cable tension, N\n",
            self.tension_min
        ));
        s.push_str(&format!(
            "tension_max = {:?}     # highest cable tension, N\n",
            self.tension_max
        ));
        s.push_str("\n# 4 to 8 cables, in tension-vector order.\n");
        s.push_str(
            "# anchor: where the cable leaves the frame, base frame, m (x forward, y up).\n",
        );
        s.push_str("# attachment: where it is tied to the body, body frame, m.\n");
        s.push_str(
            "# pulley_radius (optional, m): the cable leaves over a pulley in the plane centred at\n# the anchor; > 0 when it runs counterclockwise round it toward the body, < 0 clockwise.\n",
        );
        for (i, c) in self.cables.iter().enumerate() {
            s.push_str(&format!(
                "\n[[cables]]   # cable {}\nanchor = {}\nattachment = {}\n",
                i + 1,
                arr(c.anchor.as_slice()),
                arr(c.attachment.as_slice())
            ));
            if c.pulley_radius != 0.0 {
                s.push_str(&format!("pulley_radius = {:?}\n", c.pulley_radius));
            }
        }
        s
    }
}

/// Runs `$body` with the const `$n` bound to the cable count of a robot file (4 to 8).
///
/// ```
/// # use cdpr_sim::{robot_file::RobotFile, with_cables, SimError};
/// let file = RobotFile::default();
/// let count: Result<usize, SimError> = with_cables!(file.cables.len(), N => {
///     file.build::<N>().map(|r| r.cables.len()).map_err(SimError::from)
/// });
/// assert_eq!(count.unwrap(), 4);
/// ```
#[macro_export]
macro_rules! with_cables {
    ($count:expr, $n:ident => $body:expr) => {
        match $count {
            4 => {
                const $n: usize = 4;
                $body
            }
            5 => {
                const $n: usize = 5;
                $body
            }
            6 => {
                const $n: usize = 6;
                $body
            }
            7 => {
                const $n: usize = 7;
                $body
            }
            8 => {
                const $n: usize = 8;
                $body
            }
            other => Err($crate::SimError::CableCount(other)),
        }
    };
}
