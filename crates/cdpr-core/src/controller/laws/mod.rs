//! The control laws, one file each (docs/laws.md), and their registry.
//!
//! A law is a type implementing [`Law`]: its step (the command `tau0` from the errors of
//! one period), its command bound, what it needs from the controller ([`Needs`]: the
//! desired path, the model's weight, the paper's network), its memory with save and
//! restore, the meaning of the two logged outputs under it ([`Outputs`]) and its settings,
//! a section `[controller.<law>]` of its own in a scenario file. [`registry!`] turns the
//! list of laws into the [`ControlLaw`] names and the enum the controller dispatches over
//! (no allocation, no trait object): a new law is one file, one line there, a field of
//! [`ControllerConfig`](super::ControllerConfig) for its settings, and its docs.
//!
//! Signs follow the paper: the cables apply `-tau0`, errors are `e = q - q_d`. `G` is the
//! model's gravity wrench ([`super::Controller::set_gravity_wrench`]) and `s` the
//! `weight_support` key (the fraction of `G` the law holds, a per-patient setting).

pub mod path;

pub mod aan;
pub mod adaptive;
pub mod error_learning;
pub mod force_field;
pub mod minimal_aan;
pub mod path_tunnel;
pub mod pd;
pub mod weight_support;

use super::{
    ConfigError, ControlError, ControllerConfig, DesiredState, LawState, Measurement, StateError,
};
use crate::math::{Pose, Real, Twist, Wrench};
use path::ReferencePath;

/// Most cells per axis of the adaptive law's RBF grid, and most bins of error learning.
pub const MAX_CELLS: usize = 1000;

/// What a law needs from the controller beyond the errors.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Needs {
    /// One cycle of the desired path ([`super::Controller::set_path`]).
    pub path: bool,
    /// The model's gravity wrench `G` (its weight support, or its bound).
    pub gravity: bool,
    /// The paper's RBF network and its adaptation (12) (`f_hat` in the command).
    pub network: bool,
}

/// What the two logged outputs `f_hat` and `weight_norm` of [`super::ControlOutput`] are
/// under a law (the time series and the view name them so).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Outputs {
    /// `f_hat`: the law's learned feed-forward inside `tau0`, or zero.
    pub f_hat: &'static str,
    /// `weight_norm`: the size of the law's memory.
    pub weight_norm: &'static str,
}

/// A setting of a law that a tuner may change, with the range it searches (the scenario
/// key, e.g. `controller.path_tunnel.width`; a vector key scales its x and y alike).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FreeParameter {
    /// The scenario key.
    pub key: &'static str,
    /// Least value.
    pub lo: Real,
    /// Largest value.
    pub hi: Real,
    /// Searched on a log scale.
    pub log: bool,
}

/// A free parameter (see [`FreeParameter`]).
pub const fn free(key: &'static str, lo: Real, hi: Real, log: bool) -> FreeParameter {
    FreeParameter { key, lo, hi, log }
}

/// Everything one step of a law reads.
#[derive(Clone, Copy, Debug)]
pub struct StepInput<'a> {
    /// The control period (s), finite and > 0.
    pub dt: Real,
    /// The controller's configuration (the law reads its own section).
    pub config: &'a ControllerConfig,
    /// The measured motion.
    pub measured: &'a Measurement,
    /// The desired motion.
    pub desired: &'a DesiredState,
    /// `e = q - q_d`.
    pub e: Pose,
    /// `e_dot`.
    pub e_dot: Twist,
    /// `e_ddot` (filtered when `accel_filter_time > 0`).
    pub e_ddot: Twist,
    /// `r = e_dot + eta e`.
    pub r: Twist,
    /// The network's `W^T sigma(z)` (zero for a law that does not need the network).
    pub f_hat: Wrench,
    /// The model's gravity wrench `G`.
    pub gravity: Wrench,
    /// The desired path, when set (a law that needs it is only stepped with one).
    pub path: Option<&'a ReferencePath>,
}

impl StepInput<'_> {
    /// The weight support `-s G` of `law`.
    pub fn support(&self) -> Wrench {
        -self.gravity * self.config.support_fraction()
    }

    /// The path, or the error naming `law` (never reached: the controller checks first).
    pub fn path(&self, law: &'static str) -> Result<&ReferencePath, ControlError> {
        self.path.ok_or(ControlError::NoPath(law))
    }
}

/// What one step of a law produces.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Command {
    /// `tau0` (N, N, N m).
    pub tau0: Wrench,
    /// The logged `f_hat` (see [`Outputs`]).
    pub f_hat: Wrench,
    /// The logged `weight_norm` (see [`Outputs`]); ignored for the network laws, whose
    /// controller logs `|W|_F`.
    pub weight_norm: Real,
}

/// A control law. Its step is allocation-free; on error it leaves its memory unchanged.
pub trait Law: Clone + core::fmt::Debug + Sized {
    /// The name in files and on the command line.
    const NAME: &'static str;
    /// What it needs from the controller.
    const NEEDS: Needs;
    /// What `f_hat` and `weight_norm` are under it.
    const OUTPUTS: Outputs;
    /// The fraction `s` of the weight it holds when `weight_support` is not set.
    const DEFAULT_SUPPORT: Real = 0.0;
    /// The settings a fair tuning may change, with their ranges (scalar keys; the default of
    /// each lies inside its range).
    const FREE: &'static [FreeParameter];
    /// Its memory, sized for `config` (allocates; in [`super::Controller::new`]).
    fn new(config: &ControllerConfig) -> Self;
    /// Checks its section of `config` (every law's section is checked whatever the law).
    fn validate(_config: &ControllerConfig) -> Result<(), ConfigError> {
        Ok(())
    }
    /// Told the desired path (allocates; before the loop).
    fn set_path(&mut self, _config: &ControllerConfig, _path: &ReferencePath) {}
    /// One period: the command, and its memory updated.
    fn step(&mut self, x: &StepInput<'_>) -> Result<Command, ControlError>;
    /// The a priori bound on `|tau0_i|`, when it has one; `network` is the paper
    /// network's `W_max max|sigma|_2`.
    fn command_bound(
        _config: &ControllerConfig,
        _gravity: &Wrench,
        _network: Real,
    ) -> Option<Wrench> {
        None
    }
    /// Rows of memory it keeps.
    fn memory_rows(&self) -> usize {
        0
    }
    /// Writes its memory into `into` (allocation-free once sized).
    fn save(&self, into: &mut LawState) {
        into.memory.clear();
        into.bin = None;
        into.visit_error = Wrench::zeros();
        into.visit_steps = 0;
    }
    /// Restores its memory from `state` (empty: start from zero); checks before writing.
    fn restore(&mut self, state: &LawState) -> Result<(), StateError> {
        check_memory(state, self.memory_rows())
    }
    /// Forgets the step in progress (a gap in the measurements).
    fn reset_history(&mut self) {}
}

/// Checks a saved law memory against `rows` and finiteness.
pub(crate) fn check_memory(state: &LawState, rows: usize) -> Result<(), StateError> {
    let memory = &state.memory;
    if !memory.is_empty() && memory.len() != rows {
        return Err(StateError::LawShape {
            found: memory.len(),
            expected: rows,
        });
    }
    let finite = |w: &Wrench| w.iter().all(|v| v.is_finite());
    if !memory.iter().all(finite) || !finite(&state.visit_error) {
        return Err(StateError::NonFinite);
    }
    Ok(())
}

/// Saves `memory` alone into `into`.
pub(crate) fn save_memory(memory: &[Wrench], into: &mut LawState) {
    into.memory.clear();
    into.memory.extend_from_slice(memory);
    into.bin = None;
    into.visit_error = Wrench::zeros();
    into.visit_steps = 0;
}

/// Restores `memory` alone from `state` (checked first; empty: zeros).
pub(crate) fn restore_memory(memory: &mut [Wrench], state: &LawState) -> Result<(), StateError> {
    check_memory(state, memory.len())?;
    if state.memory.is_empty() {
        memory.fill(Wrench::zeros());
    } else {
        memory.copy_from_slice(&state.memory);
    }
    Ok(())
}

/// `Frobenius` norm of a memory.
pub(crate) fn norm(memory: &[Wrench]) -> Real {
    memory.iter().map(|w| w.norm_squared()).sum::<Real>().sqrt()
}

/// A finite wrench, or [`ControlError::Overflow`].
pub(crate) fn finite(w: Wrench) -> Result<Wrench, ControlError> {
    if w.iter().all(|v| v.is_finite()) {
        Ok(w)
    } else {
        Err(ControlError::Overflow)
    }
}

/// A [`ConfigError`] of `[controller.<section>]`.
pub(crate) fn bad(
    section: &'static str,
    field: &'static str,
    value: Real,
    expected: &'static str,
) -> ConfigError {
    ConfigError {
        section,
        field,
        value,
        expected,
    }
}

/// Checks a finite number > 0.
pub(crate) fn positive(
    section: &'static str,
    field: &'static str,
    v: Real,
) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(section, field, v, "a finite number > 0"))
    }
}

/// Checks a finite number >= 0.
pub(crate) fn non_negative(
    section: &'static str,
    field: &'static str,
    v: Real,
) -> Result<(), ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(bad(section, field, v, "a finite number >= 0"))
    }
}

/// The keys of `[controller]` that moved to a law's own section in 0.4: `(old key, law,
/// new key)`.
pub const MOVED_KEYS: &[(&str, &str, &str)] = &[
    ("adaptive_cells", "adaptive", "cells"),
    ("adaptive_width", "adaptive", "width"),
    ("adaptive_gain", "adaptive", "gain"),
    ("adaptive_decay_time", "adaptive", "decay_time"),
    ("learning_forgetting", "error_learning", "forgetting"),
    ("learning_gain", "error_learning", "gain"),
    ("learning_bins", "error_learning", "bins"),
    ("tunnel_width", "path_tunnel", "width"),
    ("tunnel_angle", "path_tunnel", "angle"),
    ("tunnel_stiffness", "path_tunnel", "stiffness"),
    ("tunnel_damping", "path_tunnel", "damping"),
    ("tunnel_support", "path_tunnel", "support"),
    ("tunnel_window", "path_tunnel", "window"),
];

/// One sentence naming the new place of a `[controller]` key that moved to a law's own
/// section (`None`: the key did not move).
pub fn moved_key(key: &str) -> Option<String> {
    MOVED_KEYS
        .iter()
        .find(|(old, _, _)| *old == key)
        .map(|(old, law, new)| {
            format!(
                "`controller.{old}` has moved: write `{new}` in the section [controller.{law}] (docs/laws.md)"
            )
        })
}

/// The registry: the [`ControlLaw`] names and the enum the controller steps, from one list
/// `Variant => module::Type`.
macro_rules! registry {
    ($( $(#[$attr:meta])* $variant:ident => $module:ident :: $ty:ident ),* $(,)?) => {
        /// Which control law [`Controller::step`](super::Controller::step) applies (one
        /// file each in `controller/laws/`, docs/laws.md).
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
        #[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
        #[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
        pub enum ControlLaw {
            $( $(#[$attr])* $variant, )*
        }

        impl ControlLaw {
            /// Every law, the paper's two first.
            pub const ALL: [Self; [$(stringify!($variant)),*].len()] = [$(Self::$variant),*];

            /// Lower-case name as used in files and on the command line.
            pub fn name(self) -> &'static str {
                match self { $(Self::$variant => <$module::$ty as Law>::NAME,)* }
            }

            /// What the law needs from the controller.
            pub fn needs(self) -> Needs {
                match self { $(Self::$variant => <$module::$ty as Law>::NEEDS,)* }
            }

            /// What `f_hat` and `weight_norm` mean under the law.
            pub fn outputs(self) -> Outputs {
                match self { $(Self::$variant => <$module::$ty as Law>::OUTPUTS,)* }
            }

            /// The settings a tuner may change, with their ranges ([`Law::FREE`]).
            pub fn free_parameters(self) -> &'static [FreeParameter] {
                match self { $(Self::$variant => <$module::$ty as Law>::FREE,)* }
            }

            /// The fraction of the weight the law holds when `weight_support` is not set.
            pub fn default_support(self) -> Real {
                match self { $(Self::$variant => <$module::$ty as Law>::DEFAULT_SUPPORT,)* }
            }

            /// The a priori bound of the law's command (see [`Law::command_bound`]).
            pub fn command_bound(self, config: &ControllerConfig, gravity: &Wrench, network: Real) -> Option<Wrench> {
                match self { $(Self::$variant => <$module::$ty as Law>::command_bound(config, gravity, network),)* }
            }
        }

        /// Checks every law's section of `config`.
        pub(crate) fn validate(config: &ControllerConfig) -> Result<(), ConfigError> {
            $( <$module::$ty as Law>::validate(config)?; )*
            Ok(())
        }

        /// The law the controller steps, with its memory.
        #[derive(Clone, Debug)]
        pub(crate) enum Active {
            $( $variant($module::$ty), )*
        }

        impl Active {
            pub(crate) fn new(config: &ControllerConfig) -> Self {
                match config.law { $(ControlLaw::$variant => Self::$variant(<$module::$ty as Law>::new(config)),)* }
            }
            pub(crate) fn set_path(&mut self, config: &ControllerConfig, path: &ReferencePath) {
                match self { $(Self::$variant(l) => l.set_path(config, path),)* }
            }
            pub(crate) fn step(&mut self, x: &StepInput<'_>) -> Result<Command, ControlError> {
                match self { $(Self::$variant(l) => l.step(x),)* }
            }
            pub(crate) fn save(&self, into: &mut LawState) {
                match self { $(Self::$variant(l) => l.save(into),)* }
            }
            pub(crate) fn restore(&mut self, state: &LawState) -> Result<(), StateError> {
                match self { $(Self::$variant(l) => l.restore(state),)* }
            }
            pub(crate) fn reset_history(&mut self) {
                match self { $(Self::$variant(l) => l.reset_history(),)* }
            }
        }
    };
}

registry! {
    /// The bounded assist-as-needed law, eq. (10) (the default).
    #[default]
    Aan => aan::Aan,
    /// The PD-type law, eq. (23) (the paper's `K_d r_dot` read as `K_d r`, docs/scenarios.md section 4).
    Pd => pd::Pd,
    /// After Wolbrecht et al. 2008: a linear PD on `e` and `r` and an RBF model over the
    /// position adapted with a forgetting term; no dead zone, no bound.
    Adaptive => adaptive::Adaptive,
    /// After Emken et al. 2007: a force learned from cycle to cycle by gait phase from the
    /// weighted error, `F_{k+1} = f F_k + g w(e_k)`.
    ErrorLearning => error_learning::ErrorLearning,
    /// After Duschau-Wicke et al. 2010: no corrective force within a tunnel around the
    /// path (timing free), a compliant wall outside, a force along the path.
    PathTunnel => path_tunnel::PathTunnel,
    /// Gravity compensation only, `tau0 = -s G`.
    WeightSupport => weight_support::WeightSupport,
    /// After Banala et al. 2009: a force field of a spring-damper normal to the path and a
    /// guiding force along it (timing free).
    ForceField => force_field::ForceField,
    /// After Pehlivan et al. 2016: feedback whose gain adapts to the least that keeps the
    /// error within a bound.
    MinimalAan => minimal_aan::MinimalAan,
}

impl core::fmt::Display for ControlLaw {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

impl ControlLaw {
    /// The law named `name` (as [`ControlLaw::name`] writes it; also its `Display`).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|l| l.name() == name)
    }

    /// Whether the law's command indexes the desired path of one cycle
    /// ([`super::Controller::set_path`]).
    pub fn needs_path(self) -> bool {
        self.needs().path
    }

    /// Whether the law is one of the paper's (its network and adaptation (12) run).
    pub fn is_paper(self) -> bool {
        self.needs().network
    }
}
