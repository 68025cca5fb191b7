//! Type aliases in the domain's words, so no other file names raw nalgebra types.
//!
//! Units are SI throughout: metres, radians, kilograms, newtons, newton-metres, seconds.

/// The scalar type of every computation (`f64`).
pub type Real = f64;

/// A point or vector of the plane, in metres (`[x, y]`).
pub type Vector2 = nalgebra::Vector2<Real>;

/// A generic 3-vector (task-space quantity that is not a pose, twist or wrench).
pub type Vector3 = nalgebra::Vector3<Real>;

/// Pose of the end-effector `q = [x, y, phi]` (m, m, rad), paper section 2.
pub type Pose = nalgebra::Vector3<Real>;

/// Velocity of the end-effector `q_dot = [x_dot, y_dot, omega]` (m/s, m/s, rad/s).
pub type Twist = nalgebra::Vector3<Real>;

/// Acceleration of the end-effector `q_ddot` (m/s^2, m/s^2, rad/s^2).
pub type Acceleration = nalgebra::Vector3<Real>;

/// A planar wrench `[f_x, f_y, m_z]` (N, N, N m).
pub type Wrench = nalgebra::Vector3<Real>;

/// Cable tensions `tau`, one per cable (N).
pub type Tensions<const N: usize> = nalgebra::SVector<Real, N>;

/// The cable Jacobian `J` (N x 3) of paper section 2: `l_dot = J q_dot`.
pub type Jacobian<const N: usize> = nalgebra::SMatrix<Real, N, 3>;

/// The structure matrix `J^T` (3 x N): `-J^T tau` is the wrench the cables apply.
pub type StructureMatrix<const N: usize> = nalgebra::SMatrix<Real, 3, N>;

/// A 3 x 3 matrix (inertia matrix, Gram matrix `J^T J`).
pub type Matrix3 = nalgebra::Matrix3<Real>;

/// A planar rotation matrix `R(phi)`.
pub type Rotation2 = nalgebra::Matrix2<Real>;

/// The paper's rotation `R(phi) = [[cos phi, -sin phi], [sin phi, cos phi]]` (body to base frame).
#[inline]
pub fn rotation(phi: Real) -> Rotation2 {
    let (s, c) = phi.sin_cos();
    Rotation2::new(c, -s, s, c)
}

/// The z-component of the planar cross product `a x b`.
#[inline]
pub fn cross_z(a: &Vector2, b: &Vector2) -> Real {
    a.x * b.y - a.y * b.x
}
