//! The robot description file (TOML): what `cdpr-aan robot` prints and `--robot FILE` reads.

use crate::SimError;
use cdpr_core::math::{Real, Vector2, Wrench};
use cdpr_core::robot::{Cable, CableRobot};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Most cables a robot file may describe (the simulator is compiled for 4 to 8).
pub const MAX_CABLES: usize = 8;

/// One cable in a robot file.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CableFile {
    /// Anchor `A_i` on the frame, base coordinates (m).
    #[serde(deserialize_with = "crate::input::exact")]
    pub anchor: [Real; 2],
    /// Attachment `b_i` on the body, body coordinates (m).
    #[serde(deserialize_with = "crate::input::exact")]
    pub attachment: [Real; 2],
}

/// A planar CDPR as a file. Every key has a default (the paper's robot, docs/scenarios.md section 1).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RobotFile {
    /// A name for reports.
    pub name: String,
    /// Body mass `m` (kg). Default 6.
    pub mass: Real,
    /// Body moment of inertia `I` (kg m^2). Default 0.05.
    pub inertia: Real,
    /// Gravity `g` along -y (m/s^2). Default 9.81.
    pub gravity: Real,
    /// Diagonal of viscous friction `F_d` (N s/m, N s/m, N m s/rad). Default [0.5, 0.5, 0.5].
    #[serde(deserialize_with = "crate::input::exact")]
    pub viscous_friction: [Real; 3],
    /// Coulomb friction magnitudes `F_s` (N, N, N m). Default [0, 0, 0].
    #[serde(deserialize_with = "crate::input::exact")]
    pub coulomb_friction: [Real; 3],
    /// Lowest tension `tau_min` (N). Default 5.
    pub tension_min: Real,
    /// Highest tension `tau_max` (N). Default 400.
    pub tension_max: Real,
    /// The cables, 4 to 8 of them, in tension-vector order.
    pub cables: Vec<CableFile>,
}

impl Default for RobotFile {
    fn default() -> Self {
        Self::from_robot("paper", &CableRobot::paper())
    }
}

impl RobotFile {
    /// The file describing `robot`.
    pub fn from_robot<const N: usize>(name: &str, robot: &CableRobot<N>) -> Self {
        Self {
            name: name.to_string(),
            mass: robot.mass,
            inertia: robot.inertia,
            gravity: robot.gravity,
            viscous_friction: robot.viscous_friction.into(),
            coulomb_friction: robot.coulomb_friction.into(),
            tension_min: robot.tension_min,
            tension_max: robot.tension_max,
            cables: robot
                .cables
                .iter()
                .map(|c| CableFile {
                    anchor: c.anchor.into(),
                    attachment: c.attachment.into(),
                })
                .collect(),
        }
    }

    /// Parses TOML text; `source` names it in errors (unknown keys are refused, with line).
    pub fn from_toml(text: &str, source: &str) -> Result<Self, SimError> {
        let file: Self = crate::input::parse_toml(text, source)?;
        file.validate_count()?;
        Ok(file)
    }

    /// Reads and parses a robot file.
    pub fn load(path: &Path) -> Result<Self, SimError> {
        let text = crate::read_input(path, "robot file")?;
        Self::from_toml(&text, &path.display().to_string())
    }

    fn validate_count(&self) -> Result<(), SimError> {
        let n = self.cables.len();
        if !(4..=MAX_CABLES).contains(&n) {
            return Err(SimError::CableCount(n));
        }
        Ok(())
    }

    /// The robot with `N` cables; `N` must equal `cables.len()` (see [`crate::with_cables`]).
    pub fn build<const N: usize>(&self) -> Result<CableRobot<N>, SimError> {
        if self.cables.len() != N {
            return Err(SimError::CableCount(self.cables.len()));
        }
        let robot = CableRobot::<N> {
            cables: core::array::from_fn(|i| Cable {
                anchor: Vector2::from(self.cables[i].anchor),
                attachment: Vector2::from(self.cables[i].attachment),
            }),
            mass: self.mass,
            inertia: self.inertia,
            gravity: self.gravity,
            viscous_friction: Wrench::from(self.viscous_friction),
            coulomb_friction: Wrench::from(self.coulomb_friction),
            tension_min: self.tension_min,
            tension_max: self.tension_max,
        };
        robot.validate()?;
        Ok(robot)
    }

    /// The file as TOML with a comment on every key (units, defaults).
    pub fn to_commented_toml(&self) -> String {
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
            "# Every key is optional; a missing key takes the value shown (the paper's robot).\n\n",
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
            arr(&self.viscous_friction)
        ));
        s.push_str(&format!(
            "coulomb_friction = {}   # F_s magnitudes: N, N, N m\n",
            arr(&self.coulomb_friction)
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
        for (i, c) in self.cables.iter().enumerate() {
            s.push_str(&format!(
                "\n[[cables]]   # cable {}\nanchor = {}\nattachment = {}\n",
                i + 1,
                arr(&c.anchor),
                arr(&c.attachment)
            ));
        }
        s
    }
}

/// Runs `$body` with the const `$n` bound to the cable count of a robot file (4 to 8).
///
/// ```
/// # use cdpr_sim::{robot_file::RobotFile, with_cables, SimError};
/// let file = RobotFile::default();
/// let count: Result<usize, SimError> = with_cables!(file.cables.len(), N => file.build::<N>().map(|r| r.cables.len()));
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
