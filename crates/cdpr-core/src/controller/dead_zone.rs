//! The saturated dead-zone function `tanh(gamma x^3)` of paper section 3.2 and its
//! properties (Property 3).

use crate::math::{Real, Vector3};

/// `tanh(gamma x^3)`: near zero inside the dead zone, quasi-linear outside it, saturating at
/// +-1 (paper section 3.2). `gamma` (1/m^3 for a position error) sets the dead-zone width:
/// `|tanh(gamma x^3)| <= h` for `|x| <= (atanh(h) / gamma)^(1/3)`.
#[inline]
pub fn dead_zone(x: Real, gamma: Real) -> Real {
    (gamma * x * x * x).tanh()
}

/// Fig. 2's scaled variant `k tanh(gamma x^3 / k)`: multiplying by a gain `k` while
/// dividing the argument by `k` keeps the function almost unchanged near the origin.
#[inline]
pub fn scaled_dead_zone(x: Real, gamma: Real, k: Real) -> Real {
    k * (gamma * x * x * x / k).tanh()
}

/// The vector form `Tanh(gamma varpi(x))`, `varpi(x) = x . x . x` element-wise (section 3.2).
#[inline]
pub fn dead_zone_vec(x: &Vector3, gamma: Real) -> Vector3 {
    x.map(|v| dead_zone(v, gamma))
}

/// Slope `d/dx tanh(gamma x^3) = 3 gamma x^2 sech^2(gamma x^3)`.
#[inline]
pub fn dead_zone_slope(x: Real, gamma: Real) -> Real {
    let t = (gamma * x * x * x).tanh();
    3.0 * gamma * x * x * (1.0 - t * t)
}

/// `max_x d/dx tanh(gamma x^3)`, the constant `epsilon_M` of Property 3 (vi).
///
/// With `u = gamma^(1/3) x` the slope is `gamma^(1/3) 3 u^2 sech^2(u^3)`, so
/// `epsilon_M = c gamma^(1/3)` with `c = max_u 3 u^2 sech^2(u^3) ~ 1.5189` (the paper: 1.52),
/// found here by golden-section search.
pub fn max_slope(gamma: Real) -> Real {
    let f = |u: Real| dead_zone_slope(u, 1.0);
    let (u, _) = golden_max(f, 0.0, 2.0);
    f(u) * gamma.cbrt()
}

/// `gamma_M` of Property 3 (iii): the largest `gamma` with `|tanh(gamma x^3)| <= |x|` for all
/// `x` (the paper: ~2.01). Found by bisection on `gamma`, each trial maximising
/// `tanh(gamma x^3) - x` over `x` in (0, 1].
pub fn gamma_m() -> Real {
    let exceeds = |gamma: Real| {
        let f = |x: Real| dead_zone(x, gamma) - x;
        // coarse scan, then golden refinement around the best sample
        let mut best = (0.0, Real::NEG_INFINITY);
        for k in 1..=2000 {
            let x = k as Real / 2000.0;
            let v = f(x);
            if v > best.1 {
                best = (x, v);
            }
        }
        let (x, v) = golden_max(f, (best.0 - 1e-3).max(0.0), (best.0 + 1e-3).min(1.0));
        v.max(f(x)) > 0.0
    };
    let (mut lo, mut hi) = (1.0, 4.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if exceeds(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    0.5 * (lo + hi)
}

fn golden_max(f: impl Fn(Real) -> Real, mut a: Real, mut b: Real) -> (Real, Real) {
    let r = (5.0_f64.sqrt() - 1.0) / 2.0;
    let mut c = b - r * (b - a);
    let mut d = a + r * (b - a);
    for _ in 0..200 {
        if f(c) > f(d) {
            b = d;
        } else {
            a = c;
        }
        c = b - r * (b - a);
        d = a + r * (b - a);
    }
    let x = 0.5 * (a + b);
    (x, f(x))
}
