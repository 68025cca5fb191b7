//! One cycle of the desired path, which the path-indexed laws find the gait phase on, and
//! the nearest point of it to a position (the tunnels' and force field's geometry).

use crate::controller::ConfigError;
use crate::math::{Pose, Real, Vector2};

/// Samples of one cycle of the desired path that the simulator and `serve` hand the
/// path-indexed laws ([`crate::controller::Controller::set_path`]).
pub const PATH_SAMPLES: usize = 600;

/// Most samples a path may have (a bound on what a path may allocate).
pub const MAX_PATH_SAMPLES: usize = 100_000;

/// One cycle of the desired path: `q_d` sampled at evenly spaced times, closed (the sample
/// after the last is the first). The path-indexed laws find the gait phase on it.
#[derive(Clone, Debug, PartialEq)]
pub struct ReferencePath {
    poses: Vec<Pose>,
}

/// The point of the path nearest to a position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projection {
    /// The nearest point `(x, y)` and the path's `phi` there.
    pub point: Pose,
    /// Unit tangent of the path there, in the direction of travel (zero on a degenerate segment).
    pub tangent: Vector2,
}

impl ReferencePath {
    /// A path from `poses` (at least 8, at most [`MAX_PATH_SAMPLES`], all finite).
    pub fn new(poses: &[Pose]) -> Result<Self, ConfigError> {
        let bad = |value: Real, expected| ConfigError {
            section: "controller",
            field: "path",
            value,
            expected,
        };
        if poses.len() < 8 || poses.len() > MAX_PATH_SAMPLES {
            return Err(bad(
                poses.len() as Real,
                "a desired path of 8 to 100000 samples of one cycle",
            ));
        }
        if let Some(v) = poses.iter().flat_map(|p| p.iter()).find(|v| !v.is_finite()) {
            return Err(bad(*v, "finite poses"));
        }
        Ok(Self {
            poses: poses.to_vec(),
        })
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// Always false (a path has at least 8 samples).
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// The samples.
    pub fn poses(&self) -> &[Pose] {
        &self.poses
    }

    /// The sample nearest to `pose` in `(x, y, phi)` (m, m, rad): the gait phase of a pose
    /// on the path is this index over [`ReferencePath::len`].
    #[inline]
    pub fn nearest(&self, pose: &Pose) -> usize {
        let mut best = (Real::INFINITY, 0);
        for (i, p) in self.poses.iter().enumerate() {
            let d = (p - pose).norm_squared();
            if d < best.0 {
                best = (d, i);
            }
        }
        best.1
    }

    /// The point of the path nearest to `(x, y)` on the segments within `window` samples
    /// of sample `around` (the moving window that keeps the search near the reference
    /// phase), with the path's `phi` interpolated there.
    #[inline]
    pub fn project(&self, x: Real, y: Real, around: usize, window: usize) -> Projection {
        let n = self.poses.len();
        let window = window.min(n / 2);
        let p = Vector2::new(x, y);
        let mut best = (Real::INFINITY, self.poses[around % n], Vector2::zeros());
        for k in 0..=2 * window {
            let i = (around + n - window + k) % n;
            let (a, b) = (&self.poses[i], &self.poses[(i + 1) % n]);
            let (a2, ab) = (Vector2::new(a.x, a.y), Vector2::new(b.x - a.x, b.y - a.y));
            let len2 = ab.norm_squared();
            let t = if len2 > 0.0 {
                ((p - a2).dot(&ab) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let q = a2 + ab * t;
            let d = (p - q).norm_squared();
            if d < best.0 {
                let tangent = if len2 > 0.0 {
                    ab / len2.sqrt()
                } else {
                    Vector2::zeros()
                };
                best = (d, Pose::new(q.x, q.y, a.z + (b.z - a.z) * t), tangent);
            }
        }
        Projection {
            point: best.1,
            tangent: best.2,
        }
    }

    /// `(x_min, x_max, y_min, y_max)` of the samples (m).
    pub fn bounds(&self) -> (Real, Real, Real, Real) {
        self.poses.iter().fold(
            (
                Real::INFINITY,
                Real::NEG_INFINITY,
                Real::INFINITY,
                Real::NEG_INFINITY,
            ),
            |(a, b, c, d), p| (a.min(p.x), b.max(p.x), c.min(p.y), d.max(p.y)),
        )
    }
}
