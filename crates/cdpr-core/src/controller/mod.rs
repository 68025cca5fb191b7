//! The bounded assist-as-needed controller (paper eqs. (3), (7), (10), (12)) and the PD-type
//! law it is compared against (eq. (23)).
//!
//! One call of [`Controller::step`] per control period turns the measured and desired
//! motion into the command `tau0`, the wrench with `J^T tau = tau0` that
//! [`crate::tension::distribute`] turns into cable tensions:
//!
//! - errors: `e = q - q_d`, `e_dot = q_dot - q_d_dot`, `r = e_dot + eta e` (eq. (3));
//! - AAN law (10): `tau0 = K_p Tanh(gamma e^3) + K_d Tanh(gamma r^3) + f_hat`;
//! - PD-type law (23): `tau0 = K_p e + K_d r + f_hat`;
//! - network (7): `f_hat = W^T sigma(z)`, `z = [1, e, e_dot, e_ddot]`;
//! - adaptation (12): `W_dot = Proj(Gamma sigma r^T - rho Gamma W)`, integrated by one
//!   explicit Euler step per period with the safety net `|W|_F <= W_max`.
//!
//! Each law is a type in its own file under [`laws`] (the paper's two and the laws they
//! are benchmarked against, docs/laws.md); the controller keeps the errors, the `e_ddot`
//! filter and the paper's network, and dispatches the command to the law.
//!
//! The controller never reads a clock: the caller passes the period `dt`.

pub mod dead_zone;
pub mod laws;
pub mod rbf;

mod config;
pub use config::{ControllerConfig, FILE_ACCEL_FILTER_TIME, MAX_NEURONS, even_centres};

use crate::math::{Pose, Real, Twist, Vector3, Wrench};
pub use dead_zone::{dead_zone, dead_zone_vec, scaled_dead_zone};
pub use laws::adaptive::AdaptiveSettings;
pub use laws::error_learning::ErrorLearningSettings;
pub use laws::force_field::ForceFieldSettings;
pub use laws::minimal_aan::MinimalAanSettings;
pub use laws::path::{PATH_SAMPLES, ReferencePath};
pub use laws::path_tunnel::PathTunnelSettings;
pub use laws::{ControlLaw, FreeParameter, Law, MOVED_KEYS, Needs, Outputs, moved_key};
pub use rbf::{INPUTS, NetworkInput, RbfNetwork};
use thiserror::Error;

pub use crate::ConfigError;

/// Why a control step was refused. The controller's state is unchanged.
#[derive(Clone, Copy, Debug, Error, PartialEq)]
pub enum ControlError {
    /// A measured or desired value is NaN or infinite.
    #[error("non-finite input to the controller: {0}")]
    NonFiniteInput(&'static str),
    /// The control period is not a finite positive number.
    #[error("control period dt = {0} s is not a finite number > 0")]
    BadPeriod(Real),
    /// An intermediate result overflowed (inputs too large for the PD-type law).
    #[error("the command overflowed: inputs too large")]
    Overflow,
    /// A law that indexes the desired path has not been given one.
    #[error(
        "the {0} law needs the desired path of one cycle (Controller::set_path), and none was given"
    )]
    NoPath(&'static str),
}

/// A state restore that does not fit this controller.
#[derive(Clone, Copy, Debug, Error, PartialEq)]
pub enum StateError {
    /// The state holds another number of neurons.
    #[error("state has {found} weight rows, the controller has {expected} neurons")]
    Shape {
        /// Rows in the state.
        found: usize,
        /// Neurons in the controller.
        expected: usize,
    },
    /// A weight is NaN or infinite.
    #[error("state holds a non-finite weight")]
    NonFinite,
    /// The state's law memory has another size than this controller's law keeps.
    #[error("state has {found} rows of law memory, the controller's law keeps {expected}")]
    LawShape {
        /// Rows in the state.
        found: usize,
        /// Rows the law keeps.
        expected: usize,
    },
}

/// The desired motion at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DesiredState {
    /// `q_d` (m, m, rad).
    pub pose: Pose,
    /// `q_d_dot` (m/s, m/s, rad/s).
    pub velocity: Twist,
    /// `q_d_ddot` (m/s^2, m/s^2, rad/s^2).
    pub acceleration: Twist,
}

/// The measured motion at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Measurement {
    /// `q` (m, m, rad).
    pub pose: Pose,
    /// `q_dot` (m/s, m/s, rad/s).
    pub velocity: Twist,
}

/// What one control step produces: the command and what a log needs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControlOutput {
    /// The command `tau0` (N, N, N m), eq. (10) or (23).
    pub tau0: Wrench,
    /// The network term `f_hat = W^T sigma(z)` inside `tau0` (N, N, N m), eq. (7).
    pub f_hat: Wrench,
    /// `e = q - q_d` (m, m, rad).
    pub error: Pose,
    /// `e_dot` (m/s, m/s, rad/s).
    pub error_rate: Twist,
    /// `e_ddot` fed to the network: backward difference, low-pass filtered when
    /// `accel_filter_time > 0` (m/s^2, m/s^2, rad/s^2; 0 at the first step).
    pub error_accel: Twist,
    /// `r = e_dot + eta e` (m/s, m/s, rad/s), eq. (3).
    pub filtered_error: Twist,
    /// `|W|_F` of the weights that made `f_hat` (before this step's update).
    pub weight_norm: Real,
    /// Whether the projection of eq. (12) was active in this step's update.
    pub projected: bool,
}

/// Everything the controller remembers between steps; save and restore it to resume a
/// session or replay a run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ControllerState {
    /// Weight rows of `W` (L rows of 3).
    pub weights: Vec<Wrench>,
    /// `e_dot` of the previous step, for the backward difference of `e_ddot`.
    pub previous_error_rate: Option<Twist>,
    /// The low-pass filtered `e_ddot` (used when `accel_filter_time > 0`).
    pub filtered_error_accel: Twist,
    /// What the laws other than `aan` and `pd` learned (empty: nothing, start from zero).
    pub law: LawState,
}

/// The memory of the `adaptive` and `error_learning` laws.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LawState {
    /// `adaptive`: the RBF weights `A` (one row a cell); `error_learning`: `F` (one row a
    /// phase bin). Empty for the other laws.
    pub memory: Vec<Wrench>,
    /// `error_learning`: the phase bin of the previous step.
    pub bin: Option<usize>,
    /// `error_learning`: the sum of the errors `e` over the current visit of `bin`.
    pub visit_error: Wrench,
    /// `error_learning`: steps in the current visit of `bin`.
    pub visit_steps: u32,
}

/// The controller of eqs. (10)/(23) with the adaptive network of eqs. (7), (12).
///
/// All memory is allocated by [`Controller::new`]; [`Controller::step`] allocates nothing,
/// reads no clock and is deterministic.
#[derive(Clone, Debug)]
pub struct Controller {
    config: ControllerConfig,
    network: RbfNetwork,
    update: Vec<Wrench>,
    previous_error_rate: Option<Twist>,
    filtered_error_accel: Twist,
    /// The model's gravity wrench `G` (the laws' weight support).
    gravity: Wrench,
    /// One cycle of the desired path (the path-indexed laws).
    path: Option<ReferencePath>,
    /// The law, with its memory.
    law: laws::Active,
}

impl Controller {
    /// A controller with zero weights; fails on an invalid configuration.
    pub fn new(config: ControllerConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let centres = config.centres();
        let network = RbfNetwork::new(&centres, &vec![config.width; centres.len()]);
        let update = vec![Wrench::zeros(); config.neurons()];
        let law = laws::Active::new(&config);
        Ok(Self {
            config,
            network,
            update,
            previous_error_rate: None,
            filtered_error_accel: Twist::zeros(),
            gravity: Wrench::zeros(),
            path: None,
            law,
        })
    }

    /// Sets the model's gravity wrench `G` (N, N, N m) that the laws other than `aan` and
    /// `pd` support ([`crate::control_loop::ControlLoop::new`] sets the robot's). Zero until set.
    pub fn set_gravity_wrench(&mut self, gravity: Wrench) {
        if gravity.iter().all(|v| v.is_finite()) {
            self.gravity = gravity;
        }
    }

    /// Gives the path-indexed laws (`adaptive`, `error_learning`, `path_tunnel`) one cycle
    /// of the desired path, sampled at evenly spaced times (allocates; before the loop).
    /// The paper's laws ignore it.
    pub fn set_path(&mut self, poses: &[Pose]) -> Result<(), ConfigError> {
        let path = ReferencePath::new(poses)?;
        self.law.set_path(&self.config, &path);
        self.path = Some(path);
        Ok(())
    }

    /// The desired path the path-indexed laws use, when set.
    pub fn path(&self) -> Option<&ReferencePath> {
        self.path.as_ref()
    }

    /// The law's memory (`adaptive`: RBF weights; `error_learning`: the force by phase bin;
    /// `minimal_aan`: its gains), a copy (allocates; not for the control loop).
    pub fn law_state(&self) -> LawState {
        let mut s = LawState::default();
        self.law.save(&mut s);
        s
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// The network (weights and last activations).
    pub fn network(&self) -> &RbfNetwork {
        &self.network
    }

    /// Frobenius norm `|W|_F` of the current weights.
    pub fn weight_norm(&self) -> Real {
        self.network.weight_norm()
    }

    /// A copy of the state (allocates; not for the control loop).
    pub fn state(&self) -> ControllerState {
        ControllerState {
            weights: self.network.weights.clone(),
            previous_error_rate: self.previous_error_rate,
            filtered_error_accel: self.filtered_error_accel,
            law: self.law_state(),
        }
    }

    /// Writes the state into `into`, reusing its memory (allocation-free once sized).
    pub fn save_state(&self, into: &mut ControllerState) {
        into.weights.clear();
        into.weights.extend_from_slice(&self.network.weights);
        into.previous_error_rate = self.previous_error_rate;
        into.filtered_error_accel = self.filtered_error_accel;
        self.law.save(&mut into.law);
    }

    /// Restores a saved state; its weights must fit the network and be finite.
    /// Weights beyond `W_max` are scaled back onto the ball, as the update would.
    pub fn restore(&mut self, state: &ControllerState) -> Result<(), StateError> {
        let expected = self.network.neurons();
        if state.weights.len() != expected {
            return Err(StateError::Shape {
                found: state.weights.len(),
                expected,
            });
        }
        if !state
            .weights
            .iter()
            .all(|w| w.iter().all(|v| v.is_finite()))
        {
            return Err(StateError::NonFinite);
        }
        // the law checks its memory before it writes any
        self.law.restore(&state.law)?;
        self.network.weights.copy_from_slice(&state.weights);
        self.previous_error_rate = state.previous_error_rate;
        self.filtered_error_accel = state.filtered_error_accel;
        self.clip_weights();
        Ok(())
    }

    /// Forgets the previous step (next `e_ddot` is 0) and keeps the weights.
    pub fn reset_history(&mut self) {
        self.previous_error_rate = None;
        self.filtered_error_accel = Twist::zeros();
        self.law.reset_history();
    }

    /// The a priori bound of Remark 5: the largest `|tau0_i|` the AAN law can ever command,
    /// `K_p,i + K_d,i + W_max max|sigma|_2` (N, N, N m), since `|Tanh| <= 1`,
    /// `|W_{:,i}| <= |W|_F <= W_max` and `|f_hat_i| <= |W_{:,i}| |sigma|`. The bias input
    /// `z_1 = 1` caps each activation at `exp(-(1 - mu_i)^2 / (2 p_i))`.
    /// `None` for the PD-type law, whose command is not bounded.
    pub fn command_bound(&self) -> Option<Wrench> {
        let network = self.config.w_max * self.network.max_activation_norm();
        self.config
            .law
            .command_bound(&self.config, &self.gravity, network)
    }

    /// One control period: computes the command into `out` (caller-owned), then adapts the
    /// weights by eq. (12). `dt` is the control period (s).
    ///
    /// On error `out` is not written and the state (weights, `e_ddot` filter, previous
    /// error rate) is unchanged: a NaN or infinite input never becomes a command. Only the
    /// scratch activations of [`RbfNetwork::sigma`] may have been overwritten.
    pub fn step(
        &mut self,
        dt: Real,
        measured: &Measurement,
        desired: &DesiredState,
        out: &mut ControlOutput,
    ) -> Result<(), ControlError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ControlError::BadPeriod(dt));
        }
        let finite = |v: &Vector3| v.iter().all(|x| x.is_finite());
        if !finite(&measured.pose) || !finite(&measured.velocity) {
            return Err(ControlError::NonFiniteInput("measured pose or velocity"));
        }
        if !finite(&desired.pose) || !finite(&desired.velocity) || !finite(&desired.acceleration) {
            return Err(ControlError::NonFiniteInput(
                "desired pose, velocity or acceleration",
            ));
        }
        let c = &self.config;
        let e = measured.pose - desired.pose;
        let e_dot = measured.velocity - desired.velocity;
        let raw_e_ddot = match self.previous_error_rate {
            Some(prev) => (e_dot - prev) / dt,
            None => Vector3::zeros(),
        };
        // optional first-order low-pass (time constant accel_filter_time), off by default
        let e_ddot = if c.accel_filter_time > 0.0 {
            self.filtered_error_accel
                + (raw_e_ddot - self.filtered_error_accel) * (dt / (c.accel_filter_time + dt))
        } else {
            raw_e_ddot
        };
        let r = e_dot + e * c.eta;
        if !finite(&e) || !finite(&e_dot) || !finite(&e_ddot) || !finite(&r) {
            return Err(ControlError::Overflow);
        }
        let needs = c.law.needs();
        if needs.path && self.path.is_none() {
            return Err(ControlError::NoPath(c.law.name()));
        }
        let f_hat = if needs.network {
            let z: NetworkInput = [
                1.0, e.x, e.y, e.z, e_dot.x, e_dot.y, e_dot.z, e_ddot.x, e_ddot.y, e_ddot.z,
            ];
            self.network.evaluate(&z)
        } else {
            Wrench::zeros()
        };
        let input = laws::StepInput {
            dt,
            config: &self.config,
            measured,
            desired,
            e,
            e_dot,
            e_ddot,
            r,
            f_hat,
            gravity: self.gravity,
            path: self.path.as_ref(),
        };
        let command = self.law.step(&input)?;
        let tau0 = command.tau0;
        if !finite(&tau0) {
            return Err(ControlError::Overflow);
        }
        if !needs.network {
            self.previous_error_rate = Some(e_dot);
            self.filtered_error_accel = e_ddot;
            *out = ControlOutput {
                tau0,
                f_hat: command.f_hat,
                error: e,
                error_rate: e_dot,
                error_accel: e_ddot,
                filtered_error: r,
                weight_norm: command.weight_norm,
                projected: false,
            };
            return Ok(());
        }
        let (projected, w_sq) = self.adaptation_rate(&r);
        if !self.update.iter().all(finite) {
            return Err(ControlError::Overflow);
        }
        // W_{k+1} = W_k + dt Proj(Y(W_k)), checked before anything is written: an update
        // that overflows leaves the weights, filters and previous error as they were.
        let mut next_sq: Real = 0.0;
        for (w, y) in self.network.weights.iter().zip(&self.update) {
            next_sq += (w + y * dt).norm_squared();
        }
        if !next_sq.is_finite() {
            return Err(ControlError::Overflow);
        }
        for (w, y) in self.network.weights.iter_mut().zip(&self.update) {
            *w += y * dt;
        }
        // the safety net |W|_F <= W_max
        if next_sq > self.config.w_max * self.config.w_max {
            self.clip_weights();
        }
        let weight_norm = w_sq.sqrt();
        self.previous_error_rate = Some(e_dot);
        self.filtered_error_accel = e_ddot;
        *out = ControlOutput {
            tau0,
            f_hat,
            error: e,
            error_rate: e_dot,
            error_accel: e_ddot,
            filtered_error: r,
            weight_norm,
            projected,
        };
        Ok(())
    }

    /// Writes `Proj(Y)` of eq. (12) into `self.update`, `Y = Gamma (sigma r^T - rho W)`,
    /// with the smooth projection of docs/scenarios.md section 4 (Lavretsky & Wise on the whole matrix):
    /// `f = ((1+eps)|W|^2 - W_max^2) / (eps W_max^2)`; if `f > 0` and `<Y, grad f> > 0`,
    /// `Proj(Y) = Y - <Y, W>/|W|^2 f W` (the `grad f = 2 (1+eps) W / (eps W_max^2)` factors
    /// cancel). Returns whether the projection acted, and `|W|_F^2` of the current weights.
    fn adaptation_rate(&mut self, r: &Twist) -> (bool, Real) {
        let c = &self.config;
        let g = c.adaptation_gain;
        let mut w_sq = 0.0;
        let mut y_dot_w = 0.0;
        for ((y, w), &s) in self
            .update
            .iter_mut()
            .zip(&self.network.weights)
            .zip(&self.network.sigma)
        {
            *y = (r * s - w * c.rho) * g;
            w_sq += w.norm_squared();
            y_dot_w += y.dot(w);
        }
        let wm2 = c.w_max * c.w_max;
        let f = ((1.0 + c.epsilon) * w_sq - wm2) / (c.epsilon * wm2);
        if f > 0.0 && y_dot_w > 0.0 {
            let k = y_dot_w / w_sq * f;
            for (y, w) in self.update.iter_mut().zip(&self.network.weights) {
                *y -= w * k;
            }
            (true, w_sq)
        } else {
            (false, w_sq)
        }
    }

    fn clip_weights(&mut self) {
        let norm = self.network.weight_norm();
        if norm == Real::INFINITY {
            // finite weights whose squares overflow (restored from 1e200): divide by the
            // largest magnitude first, so the projection scales them to W_max, not to 0
            let big = self
                .network
                .weights
                .iter()
                .flat_map(|w| w.iter())
                .fold(0.0, |m: Real, v| m.max(v.abs()));
            for w in &mut self.network.weights {
                *w /= big;
            }
            // the true norm is far above W_max: project onto the sphere
            let k = self.config.w_max / self.network.weight_norm();
            for w in &mut self.network.weights {
                *w *= k;
            }
            return;
        }
        if norm > self.config.w_max {
            let k = self.config.w_max / norm;
            for w in &mut self.network.weights {
                *w *= k;
            }
        }
    }
}
