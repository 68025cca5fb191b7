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

/// Cable lengths `l` (m) or their rates `l_dot` (m/s), one per cable.
pub type Lengths<const N: usize> = nalgebra::SVector<Real, N>;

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

/// A number as messages print it: short and exact enough to find in a file. Plain decimal
/// when that is at most 12 characters and the magnitude is in [1e-4, 1e12) (`0.001`,
/// `400`); otherwise six significant digits for magnitudes in [1e-3, 1e7) (`0.217346`),
/// and scientific notation beyond (`1e-300`, `3e300`, `1.2346e-7`). Allocation-free.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Short(pub Real);

/// Formats into a fixed buffer; fails when the text is longer than the limit.
struct Fits {
    buf: [u8; 24],
    len: usize,
    limit: usize,
}

impl Fits {
    fn new(limit: usize) -> Self {
        Self {
            buf: [0; 24],
            len: 0,
            limit: limit.min(24),
        }
    }

    fn text(&self) -> &str {
        // only ASCII is ever written: digits, signs, '.', 'e', "NaN", "inf"
        core::str::from_utf8(&self.buf[..self.len]).unwrap_or("?")
    }
}

impl core::fmt::Write for Fits {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        let end = self.len + s.len();
        if end > self.limit {
            return Err(core::fmt::Error);
        }
        self.buf[self.len..end].copy_from_slice(s.as_bytes());
        self.len = end;
        Ok(())
    }
}

impl core::fmt::Display for Short {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        use core::fmt::Write;
        let x = self.0;
        let a = x.abs();
        let mut plain = Fits::new(12);
        if (a == 0.0 || (1e-4..1e12).contains(&a) || !a.is_finite()) && write!(plain, "{x}").is_ok()
        {
            return f.write_str(plain.text());
        }
        if (1e-3..1e7).contains(&a) {
            let decimals = (5 - a.log10().floor() as i32).max(0) as usize;
            let mut fixed = Fits::new(24);
            if write!(fixed, "{x:.decimals$}").is_ok() {
                let text = fixed.text();
                let text = if text.contains('.') {
                    text.trim_end_matches('0').trim_end_matches('.')
                } else {
                    text
                };
                return f.write_str(text);
            }
        }
        let mut sci = Fits::new(12);
        if write!(sci, "{x:e}").is_ok() {
            return f.write_str(sci.text());
        }
        write!(f, "{x:.4e}")
    }
}

/// Vectors and arrays in files as arrays of exactly their length (`kp = [50, 50, 0.2]`):
/// a longer or shorter array is an error naming both lengths, where serde's own `[T; K]`
/// drops extra values. Use with `#[serde(with = "cdpr_core::math::exact")]`.
#[cfg(feature = "serde")]
pub mod exact {
    use super::Real;
    use nalgebra::SVector;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    /// A vector (or array) of `K` reals in a file.
    pub trait Exact<const K: usize>: Sized {
        /// The components.
        fn to_array(&self) -> [Real; K];
        /// From the components.
        fn from_array(a: [Real; K]) -> Self;
    }

    impl<const K: usize> Exact<K> for SVector<Real, K> {
        fn to_array(&self) -> [Real; K] {
            core::array::from_fn(|i| self[i])
        }
        fn from_array(a: [Real; K]) -> Self {
            SVector::from(a)
        }
    }

    impl<const K: usize> Exact<K> for [Real; K] {
        fn to_array(&self) -> [Real; K] {
            *self
        }
        fn from_array(a: [Real; K]) -> Self {
            a
        }
    }

    /// Writes the components as an array.
    pub fn serialize<S: Serializer, T: Exact<K>, const K: usize>(
        v: &T,
        s: S,
    ) -> Result<S::Ok, S::Error> {
        v.to_array().serialize(s)
    }

    /// Reads an array of exactly `K` numbers.
    pub fn deserialize<'de, D: Deserializer<'de>, T: Exact<K>, const K: usize>(
        d: D,
    ) -> Result<T, D::Error> {
        let values = Vec::<Real>::deserialize(d)?;
        <[Real; K]>::try_from(values.as_slice())
            .map(T::from_array)
            .map_err(|_| {
                serde::de::Error::custom(format!("expected {K} numbers, found {}", values.len()))
            })
    }
}
