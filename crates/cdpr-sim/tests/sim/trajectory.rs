//! Desired trajectories: the check values of docs/scenarios.md section 2, exact derivatives, the periodic spline.

use cdpr_sim::trajectory::{Gait, SplineTrajectory, Trajectory};
use std::f64::consts::PI;

#[test]
fn gait_matches_spec_check_values() {
    let g = Gait::default();
    let q0 = g.sample(0.0).pose;
    let q15 = g.sample(1.5).pose;
    for (a, b) in [
        (q0, [0.230969, 0.369652, 0.314404]),
        (q15, [-0.219875, 0.367125, -0.500281]),
    ] {
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() < 1e-6, "{a:?} vs {b:?}");
        }
    }
    assert!((g.sample(3.0).pose - q0).norm() < 1e-12, "periodic");
}

/// Velocities and accelerations are exact: they match central differences of the pose
/// (and of the velocity) to the differences' own O(h^2) accuracy.
#[test]
fn gait_derivatives_match_finite_differences() {
    let g = Gait::default();
    let h = 1e-5;
    for i in 0..50 {
        let t = 3.0 * i as f64 / 50.0;
        let d = g.sample(t);
        let v = (g.sample(t + h).pose - g.sample(t - h).pose) / (2.0 * h);
        let a = (g.sample(t + h).velocity - g.sample(t - h).velocity) / (2.0 * h);
        assert!((v - d.velocity).norm() < 1e-7, "t = {t}");
        assert!((a - d.acceleration).norm() < 1e-6, "t = {t}");
    }
}

fn signal(t: f64) -> [f64; 3] {
    let w = 2.0 * PI / 2.0;
    [
        0.1 * (w * t).sin(),
        0.4 + 0.05 * (2.0 * w * t).cos(),
        0.3 * (w * t).sin() + 0.1 * (3.0 * w * t).cos(),
    ]
}

fn spline(n: usize) -> SplineTrajectory {
    let times: Vec<f64> = (0..=n).map(|i| 2.0 * i as f64 / n as f64).collect();
    let poses: Vec<[f64; 3]> = times.iter().map(|&t| signal(t)).collect();
    SplineTrajectory::from_samples(&times, &poses, "test").unwrap()
}

/// The periodic spline reproduces a periodic signal and its derivatives: exact at the knots,
/// and the derivative errors shrink as O(h^2) or better with the sample spacing.
#[test]
fn spline_reproduces_periodic_signal_and_derivatives() {
    let w = PI;
    let exact = |t: f64| {
        let v = [
            0.1 * w * (w * t).cos(),
            -0.1 * w * (2.0 * w * t).sin(),
            0.3 * w * (w * t).cos() - 0.3 * w * (3.0 * w * t).sin(),
        ];
        let a = [
            -0.1 * w * w * (w * t).sin(),
            -0.2 * w * w * (2.0 * w * t).cos(),
            -0.3 * w * w * (w * t).sin() - 0.9 * w * w * (3.0 * w * t).cos(),
        ];
        (v, a)
    };
    let max_err = |s: &SplineTrajectory| {
        let (mut ev, mut ea) = (0.0f64, 0.0f64);
        for i in 0..400 {
            let t = 2.0 * i as f64 / 400.0 + 0.0013;
            let d = s.sample(t);
            let (v, a) = exact(t);
            for k in 0..3 {
                ev = ev.max((d.velocity[k] - v[k]).abs());
                ea = ea.max((d.acceleration[k] - a[k]).abs());
            }
        }
        (ev, ea)
    };
    let s = spline(100);
    for i in 0..=100 {
        let t = 2.0 * i as f64 / 100.0;
        let p = s.sample(t).pose;
        let e = signal(t);
        for k in 0..3 {
            assert!((p[k] - e[k]).abs() < 1e-12, "knot {i}");
        }
    }
    let (v1, a1) = max_err(&spline(100));
    let (v2, a2) = max_err(&spline(200));
    assert!(v1 < 2e-3 && a1 < 0.1, "errors {v1} {a1}");
    assert!(
        v1 / v2 > 3.5 && a1 / a2 > 3.5,
        "order: velocity {} acceleration {}",
        v1 / v2,
        a1 / a2
    );
    // continuity across the wrap: periodic C2
    let before = s.sample(2.0 - 1e-9);
    let after = s.sample(2.0 + 1e-9);
    assert!((before.velocity - after.velocity).norm() < 1e-6);
    assert!((before.acceleration - after.acceleration).norm() < 1e-4);
}

/// A CSV written from the gait and read back is the gait, to spline accuracy.
#[test]
fn csv_round_trip_of_the_gait() {
    let gait = Trajectory::Gait(Gait::default());
    let text = gait.to_csv(300);
    let s = SplineTrajectory::parse_csv(&text, "gait.csv").unwrap();
    assert!((s.period() - 3.0).abs() < 1e-12);
    for i in 0..30 {
        let t = 0.1 * i as f64 + 0.005;
        assert!((s.sample(t).pose - gait.sample(t).pose).norm() < 1e-6);
        assert!((s.sample(t).velocity - gait.sample(t).velocity).norm() < 1e-3);
    }
    let stretched = SplineTrajectory::parse_csv(&text, "gait.csv")
        .unwrap()
        .with_period(6.0);
    assert!((stretched.sample(2.0).pose - gait.sample(1.0).pose).norm() < 1e-6);
    assert!((stretched.sample(2.0).velocity * 2.0 - gait.sample(1.0).velocity).norm() < 1e-3);
}

#[test]
fn bad_csv_is_refused_with_a_reason() {
    let ok_rows: String = (0..=8)
        .map(|i| {
            format!(
                "{},{},0.4,0\n",
                i as f64 * 0.1,
                if i == 8 { 0.0 } else { 0.01 * i as f64 }
            )
        })
        .collect();
    let cases = [
        (
            "t,x,y,phi\n0,0,0.4,0\n0.1,0,0.4,0\n0.2,0,0.4,0\n".to_string(),
            "at least 8",
        ),
        (format!("t,x,y\n{ok_rows}"), "missing column `phi`"),
        (
            format!("t,x,y,phi\n{}", ok_rows.replace("0.2,", "0.05,")),
            "not increasing",
        ),
        (
            format!("t,x,y,phi\n{}", ok_rows.replacen("0.4", "NaN", 1)),
            "not finite",
        ),
        (
            format!("t,x,y,phi\n{}", ok_rows.replacen("0.4", "abc", 1)),
            "not a number",
        ),
        (
            format!("t,x,y,phi\n{}", ok_rows.replace("0.8,0,0.4", "0.8,0.3,0.4")),
            "same point",
        ),
    ];
    for (text, expect) in cases {
        let err = SplineTrajectory::parse_csv(&text, "walk.csv")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains(expect) && err.contains("walk.csv"),
            "expected `{expect}` in `{err}`"
        );
    }
    assert!(SplineTrajectory::parse_csv(&format!("t,x,y,phi\n{ok_rows}"), "ok").is_ok());
}
