//! Kinematics and tension distribution: docs/scenarios.md section 1 reference values, finite-difference
//! Jacobians, null-space identities, exactness and bounds of both methods.

use cdpr_core::prelude::*;
use cdpr_core::robot::Cable;
use cdpr_core::tension::{
    TensionError, least_norm_tensions, particular_solution, wrench_closure_margin,
};
use proptest::prelude::*;

const Q0: [f64; 3] = [0.230969, 0.369652, 0.314404];

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

/// Spec section 1 gives lengths, the first Jacobian row and the null vector at q_d(0);
/// any faithful implementation must reproduce them to the printed digits.
#[test]
fn spec_reference_values_at_initial_pose() {
    let robot = CableRobot::paper();
    let kin = robot.kinematics(&Pose::from(Q0)).unwrap();
    let l = [1.593933, 1.340680, 1.412535, 0.828329];
    for i in 0..4 {
        assert!(
            close(kin.lengths[i], l[i], 1e-6),
            "l_{} = {}",
            i + 1,
            kin.lengths[i]
        );
    }
    let j1 = [0.752039, -0.659119, -0.179827];
    for k in 0..3 {
        assert!(
            close(kin.jacobian[(0, k)], j1[k], 1e-6),
            "J[1,{k}] = {}",
            kin.jacobian[(0, k)]
        );
    }
    let n = null_vector(&kin).unwrap();
    let n_ref = [0.330507, 0.469687, 0.537939, 0.617074];
    for i in 0..4 {
        assert!(close(n[i], n_ref[i], 1e-6), "n_{} = {}", i + 1, n[i]);
    }
    assert!(is_wrench_closure(&kin));
}

/// A pose strategy covering the frame's interior region the gait uses, and beyond.
fn pose() -> impl Strategy<Value = Pose> {
    (-0.6..0.5f64, -0.1..1.3f64, -1.2..1.2f64).prop_map(|(x, y, p)| Pose::new(x, y, p))
}

/// Robots with 4 to 6 cables of random anchors on a 2 m frame.
fn cable() -> impl Strategy<Value = Cable> {
    (-1.0..1.0f64, -0.5..2.0f64, -0.15..0.15f64, -0.15..0.15f64)
        .prop_map(|(ax, ay, bx, by)| Cable::new(Vector2::new(ax, ay), Vector2::new(bx, by)))
}

/// Each Jacobian row of `robot` at `q` is the gradient of its cable's length: a central
/// difference with h = 1e-6 is accurate to ~1e-9.
fn jacobian_is_the_lengths_gradient(robot: &CableRobot<4>, q: &Pose) -> Result<(), TestCaseError> {
    let kin = robot
        .kinematics(q)
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    let h = 1e-6;
    for k in 0..3 {
        let mut dq = Pose::zeros();
        dq[k] = h;
        let fd = (robot.cable_lengths(&(q + dq)) - robot.cable_lengths(&(q - dq))) / (2.0 * h);
        for i in 0..4 {
            prop_assert!(
                (fd[i] - kin.jacobian[(i, k)]).abs() < 1e-7,
                "dl{}/dq{} fd {} J {}",
                i,
                k,
                fd[i],
                kin.jacobian[(i, k)]
            );
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// l_dot = J q_dot: each Jacobian row is the gradient of a cable length. A central
    /// difference with h = 1e-6 is accurate to ~1e-9.
    #[test]
    fn jacobian_matches_finite_difference(q in pose(), cables in prop::array::uniform4(cable())) {
        let mut robot = CableRobot::paper();
        robot.cables = cables;
        let Ok(kin) = robot.kinematics(&q) else { return Ok(()) };
        prop_assume!(kin.lengths.min() > 0.05);
        jacobian_is_the_lengths_gradient(&robot, &q)?;
    }

    /// Over swivel pulleys (radius up to 5 cm, either way round) the Jacobian is still the
    /// gradient of the lengths (so the tension that pulls the body along the straight part
    /// does the work the length change says), and a pulley of 1 um is a point anchor to
    /// within its arc: the exit point moving with the cable's direction is the only change.
    #[test]
    fn pulley_jacobian_matches_finite_difference(
        q in pose(),
        radii in prop::array::uniform4(-0.05..0.05f64),
    ) {
        let mut robot = CableRobot::paper();
        for (c, r) in robot.cables.iter_mut().zip(radii) {
            c.pulley_radius = r;
        }
        let Ok(kin) = robot.kinematics(&q) else { return Ok(()) };
        prop_assume!(kin.lengths.iter().all(|l| l.is_finite()));
        jacobian_is_the_lengths_gradient(&robot, &q)?;
        let point = CableRobot::paper().kinematics(&q).unwrap();
        for c in robot.cables.iter_mut() {
            c.pulley_radius = c.pulley_radius.signum() * 1e-6;
        }
        let tiny = robot.kinematics(&q).unwrap();
        prop_assert!((tiny.lengths - point.lengths).amax() < 1e-5);
        prop_assert!((tiny.jacobian - point.jacobian).amax() < 1e-5);
    }

    /// The null vector spans the kernel of J^T: J^T n = 0, |n| = 1, sum n > 0.
    #[test]
    fn null_vector_is_in_kernel(q in pose()) {
        let kin = CableRobot::paper().kinematics(&q).unwrap();
        let n = null_vector(&kin).unwrap();
        prop_assert!((kin.jacobian.transpose() * n).norm() < 1e-12);
        prop_assert!((n.norm() - 1.0).abs() < 1e-12);
        prop_assert!(n.sum() > 0.0);
    }

    /// Both methods realise the wrench exactly (-J^T tau = w) when it is feasible, and the
    /// bounded method never leaves [tau_min, tau_max].
    #[test]
    fn both_methods_are_exact_and_bounded_stays_in_bounds(
        q in pose(), fx in -60.0..60.0f64, fy in -20.0..120.0f64, mz in -3.0..3.0f64
    ) {
        let robot = CableRobot::paper();
        let kin = robot.kinematics(&q).unwrap();
        prop_assume!(is_wrench_closure(&kin));
        let w = Wrench::new(fx, fy, mz);
        let (lo, hi) = (robot.tension_min, robot.tension_max);
        if let Ok(sol) = distribute(&kin, &(-w), lo, hi, TensionMethod::Bounded) {
            prop_assert!(sol.tensions.iter().all(|&t| t >= lo && t <= hi), "{:?}", sol.tensions);
            prop_assert!((kin.cable_wrench(&sol.tensions) - w).norm() < 1e-9);
            let paper = distribute(&kin, &(-w), lo, hi, TensionMethod::Paper).unwrap();
            if !paper.saturated {
                prop_assert!((kin.cable_wrench(&paper.tensions) - w).norm() < 1e-9);
                prop_assert!((paper.tensions.min() - lo).abs() < 1e-9);
            }
        }
    }

    /// The closed-form 4-cable bounded method equals the general QP solver (Clarabel's
    /// "update then solve equals solve from scratch" idea: two routes, one answer).
    #[test]
    fn closed_form_equals_qp(q in pose(), fx in -60.0..60.0f64, fy in -20.0..120.0f64, mz in -3.0..3.0f64) {
        let robot = CableRobot::paper();
        let kin = robot.kinematics(&q).unwrap();
        let tau0 = -Wrench::new(fx, fy, mz);
        let closed = distribute(&kin, &tau0, 5.0, 400.0, TensionMethod::Bounded);
        let qp = least_norm_tensions(&kin.jacobian.transpose(), &tau0, &Tensions::<4>::repeat(5.0), &Tensions::<4>::repeat(400.0));
        match (closed, qp) {
            (Ok(a), Ok(b)) => prop_assert!((a.tensions - b).norm() < 1e-6 * (1.0 + b.norm()), "{} vs {}", a.tensions, b),
            (Err(_), Err(_)) => {}
            (a, b) => prop_assert!(false, "closed form {:?} but QP {:?}", a, b),
        }
    }

    /// For 6 cables the QP finds the least-norm bounded tensions: checked against an
    /// independent solver, the enumeration of every active set (each cable at tau_min, at
    /// tau_max or free: 3^6 partitions; the optimum has one of them, and given it the free
    /// tensions are the least-norm solution of the remaining equations). Where the QP
    /// reports infeasible, or stops without converging (seen here only on programmes the
    /// enumeration proves infeasible: the dual diverges slowly), no partition is feasible.
    #[test]
    fn six_cable_qp_is_exact(cables in prop::array::uniform6(cable()), q in pose(), fy in 0.0..80.0f64) {
        let mut base = CableRobot::paper();
        base.cables[0] = cables[0];
        let robot = CableRobot::<6> { cables, mass: base.mass, inertia: base.inertia, gravity: base.gravity,
            viscous_friction: base.viscous_friction, coulomb_friction: base.coulomb_friction,
            tension_min: 5.0, tension_max: 400.0 };
        let Ok(kin) = robot.kinematics(&q) else { return Ok(()) };
        let w = Wrench::new(0.0, fy, 0.0);
        let best = enumerate_least_norm(&kin.jacobian.transpose(), &(-w), 5.0, 400.0);
        match distribute(&kin, &(-w), 5.0, 400.0, TensionMethod::Bounded) {
            Ok(sol) => {
                prop_assert!(sol.tensions.iter().all(|&t| (5.0..=400.0).contains(&t)));
                prop_assert!((kin.cable_wrench(&sol.tensions) - w).norm() < 1e-8);
                let best = best.expect("the enumeration finds the QP's solution feasible");
                // to 1e-6 of the tensions' scale, as `closed_form_equals_qp`: both are the
                // least-norm tensions up to round-off, which an ill-conditioned free set
                // amplifies (1.8e-6 N of 316 N in one robot a 20 000-case run drew)
                prop_assert!((sol.tensions - best).amax() < 1e-6 * (1.0 + best.amax()), "QP {} vs enumeration {}", sol.tensions, best);
            }
            Err(cdpr_core::tension::TensionError::Infeasible { .. }) => {
                prop_assert!(best.is_none(), "infeasible, but the enumeration found {:?}", best);
            }
            // a singular pose; the enumeration has nothing to compare
            Err(cdpr_core::tension::TensionError::Singular { .. }) => {}
            Err(cdpr_core::tension::TensionError::NotConverged { .. }) => {
                prop_assert!(best.is_none(), "did not converge, but the enumeration found {:?}", best);
            }
            Err(e) => prop_assert!(false, "unexpected {e}"),
        }
    }
}

/// The least-norm tensions of `a t = b`, `lo <= t <= hi`, by enumerating which cables sit at
/// a bound: an independent check of the QP (3^N partitions, fine for N = 6).
fn enumerate_least_norm<const N: usize>(
    a: &nalgebra::SMatrix<f64, 3, N>,
    b: &Wrench,
    lo: f64,
    hi: f64,
) -> Option<Tensions<N>> {
    let mut best: Option<Tensions<N>> = None;
    for code in 0..3usize.pow(N as u32) {
        // digit k of `code` in base 3: 0 free, 1 at lo, 2 at hi
        let state: [usize; N] = core::array::from_fn(|k| code / 3usize.pow(k as u32) % 3);
        let mut t = Tensions::<N>::zeros();
        let mut rhs = *b;
        let free: Vec<usize> = (0..N).filter(|&k| state[k] == 0).collect();
        for k in 0..N {
            if state[k] != 0 {
                t[k] = if state[k] == 1 { lo } else { hi };
                rhs -= a.column(k) * t[k];
            }
        }
        if !free.is_empty() {
            let af = nalgebra::DMatrix::from_fn(3, free.len(), |r, c| a[(r, free[c])]);
            // least-norm solution of af x = rhs via the pseudo-inverse
            let Ok(x) = af.clone().pseudo_inverse(1e-12) else {
                continue;
            };
            let x = x * nalgebra::DVector::from_column_slice(rhs.as_slice());
            for (c, &k) in free.iter().enumerate() {
                t[k] = x[c];
            }
        }
        let feasible = (a * t - b).norm() < 1e-7 * (1.0 + b.norm())
            && t.iter().all(|&v| v >= lo - 1e-9 && v <= hi + 1e-9);
        if feasible && best.is_none_or(|bt| t.norm() < bt.norm()) {
            best = Some(t);
        }
    }
    best
}

#[test]
fn holding_the_body_needs_gravity_and_reports_residual() {
    let robot = CableRobot::paper();
    let kin = robot.kinematics(&Pose::from(Q0)).unwrap();
    let w = Wrench::new(0.0, 58.86, 0.0);
    let sol = distribute(&kin, &(-w), 5.0, 400.0, TensionMethod::Bounded).unwrap();
    assert!((kin.cable_wrench(&sol.tensions) - w).norm() < 1e-9);
    let p = particular_solution(&kin, &(-w)).unwrap();
    assert!(
        (sol.tensions - p).norm() > 0.0,
        "bounded lifts the particular solution into the bounds"
    );
}

#[test]
fn unreachable_wrench_is_a_typed_error_naming_bounds() {
    let robot = CableRobot::paper();
    let kin = robot.kinematics(&Pose::from(Q0)).unwrap();
    let err = distribute(
        &kin,
        &Wrench::new(0.0, -5000.0, 0.0),
        5.0,
        400.0,
        TensionMethod::Bounded,
    )
    .unwrap_err();
    assert!(
        matches!(err, TensionError::BoundsConflict { .. }),
        "{err:?}"
    );
    assert!(err.to_string().contains("cable"), "{err}");
    // the paper method saturates instead, and says so
    let sat = distribute(
        &kin,
        &Wrench::new(0.0, -5000.0, 0.0),
        5.0,
        400.0,
        TensionMethod::Paper,
    )
    .unwrap();
    assert!(sat.saturated);
    assert!(sat.tensions.max() <= 400.0);
}

#[test]
fn outside_workspace_is_detected() {
    let robot = CableRobot::paper();
    // far above the top anchors: the top cables cannot pull up
    let kin = robot.kinematics(&Pose::new(0.0, 3.0, 0.0)).unwrap();
    assert!(!is_wrench_closure(&kin));
    let err = distribute(&kin, &Wrench::zeros(), 5.0, 400.0, TensionMethod::Paper).unwrap_err();
    assert!(
        matches!(err, TensionError::NotWrenchClosure { .. }),
        "{err:?}"
    );
    assert!(wrench_closure_margin(&kin).unwrap() <= 0.0);
}

#[test]
fn model_validation_names_the_problem() {
    let mut r = CableRobot::paper();
    r.mass = -1.0;
    assert!(r.validate().unwrap_err().to_string().contains("mass"));
    let mut r = CableRobot::paper();
    r.cables[1].anchor = r.cables[0].anchor;
    assert!(r.validate().unwrap_err().to_string().contains("coincide"));
    let r = CableRobot::paper();
    let pose_on_anchor = Pose::new(-0.90 - 0.12, 1.60 - 0.15, 0.0);
    assert!(
        r.kinematics(&pose_on_anchor)
            .unwrap_err()
            .to_string()
            .contains("zero length")
    );
}

/// The 4-cable distribution runs inside the 1 kHz loop: it must not touch the heap.
#[test]
fn tension_distribution_allocates_nothing() {
    let robot = CableRobot::paper();
    let kin = robot.kinematics(&Pose::from(Q0)).unwrap();
    let (n, _) = crate::alloc_counter::count(|| {
        let mut acc = 0.0;
        for k in 0..1000 {
            let w = Wrench::new(0.01 * k as f64, 58.86, 0.0);
            for method in [TensionMethod::Paper, TensionMethod::Bounded] {
                let kin = robot
                    .kinematics(&(kin.pose + Pose::new(1e-5 * k as f64, 0.0, 0.0)))
                    .unwrap();
                acc += distribute(&kin, &(-w), 5.0, 400.0, method)
                    .unwrap()
                    .tensions
                    .sum();
            }
        }
        acc
    });
    assert_eq!(n, 0, "tension distribution allocated {n} times");
}

/// The tension factor by brute force, an independent solver: an eigenvector basis `Z` of
/// null(J^T) (the unit eigenvalues of the projector `I - J (J^T J)^-1 J^T`)
/// over the remaining cables, then every vertex of `{(c, t): t <= (Z c)_i <= 1}` (each choice
/// of `k + 1` tight constraints) is solved and the feasible one with the largest `t` kept.
fn tension_factor_by_enumeration<const N: usize>(kin: &Kinematics<N>, failed: CableSet) -> f64 {
    use nalgebra::{DMatrix, DVector};
    let active: Vec<usize> = (0..N).filter(|&i| !failed.contains(i)).collect();
    let n = active.len();
    let at = DMatrix::from_fn(3, n, |r, c| kin.jacobian[(active[c], r)]);
    let j = at.transpose();
    let projector = DMatrix::identity(n, n) - &j * (at.clone() * &j).try_inverse().unwrap() * &at;
    let eig = projector.symmetric_eigen();
    let k = n - 3;
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let z = DMatrix::from_fn(n, k, |i, c| eig.eigenvectors[(i, order[c])]);
    assert!((&at * &z).amax() < 1e-10);
    let d = k + 1;
    let mut rows = Vec::new();
    for i in 0..n {
        let mut lo = vec![0.0; d];
        let mut hi = vec![0.0; d];
        for j in 0..k {
            lo[j] = -z[(i, j)];
            hi[j] = z[(i, j)];
        }
        lo[k] = 1.0;
        rows.push((lo, 0.0));
        rows.push((hi, 1.0));
    }
    let m = rows.len();
    let mut best: f64 = 0.0;
    let mut pick = vec![0usize; d];
    fn next(pick: &mut [usize], m: usize) -> bool {
        let d = pick.len();
        let mut i = d;
        while i > 0 {
            i -= 1;
            if pick[i] < m - d + i {
                pick[i] += 1;
                for j in i + 1..d {
                    pick[j] = pick[j - 1] + 1;
                }
                return true;
            }
        }
        false
    }
    for (i, p) in pick.iter_mut().enumerate() {
        *p = i;
    }
    loop {
        let a = DMatrix::from_fn(d, d, |r, c| rows[pick[r]].0[c]);
        let b = DVector::from_fn(d, |r, _| rows[pick[r]].1);
        if let Some(x) = a.lu().solve(&b) {
            let feasible = rows
                .iter()
                .all(|(g, h)| g.iter().zip(x.iter()).map(|(g, x)| g * x).sum::<f64>() <= h + 1e-9);
            if feasible {
                best = best.max(x[k]);
            }
        }
        if !next(&mut pick, m) {
            break;
        }
    }
    best.min(1.0)
}

/// A 6-cable robot: the paper's corners plus mid-height side cables.
fn six() -> CableRobot<6> {
    crate::supervisor::six()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// The warm-started LP of `TensionFactor` equals vertex enumeration over an eigenbasis,
    /// for every pose of the frame (inside, on the edge, outside) and every single failed
    /// cable of a 6-cable robot: the warm start must never stop at a non-optimal vertex.
    #[test]
    fn tension_factor_lp_equals_vertex_enumeration(
        x in -0.85..0.75f64, y in -0.25..1.55f64, phi in -1.0..1.0f64, lost in 0usize..7,
    ) {
        let kin = six().kinematics(&Pose::new(x, y, phi)).unwrap();
        let failed = if lost == 6 { CableSet::EMPTY } else { CableSet::EMPTY.with(lost) };
        let expected = tension_factor_by_enumeration(&kin, failed);
        let cold = tension_factor(&kin, failed).unwrap();
        prop_assert!((cold - expected).abs() < 1e-9, "cold {cold} vs {expected}");
        // warm: first at a neighbouring pose, then here
        let mut warm = TensionFactor::new();
        let near = six().kinematics(&Pose::new(x + 0.01, y - 0.01, phi + 0.02)).unwrap();
        let _ = warm.compute(&near, failed);
        let w = warm.compute(&kin, failed).unwrap();
        prop_assert!((w - expected).abs() < 1e-9, "warm {w} vs {expected}");
        // positive exactly where a strictly positive null vector exists
        let lo = Tensions::<6>::from_fn(|i, _| if failed.contains(i) { 0.0 } else { 1e-3 });
        let hi = Tensions::<6>::from_fn(|i, _| if failed.contains(i) { 0.0 } else { 1e6 });
        let closed = least_norm_tensions(&kin.jacobian.transpose(), &Wrench::zeros(), &lo, &hi).is_ok();
        if expected > 1e-6 {
            prop_assert!(closed, "factor {expected} but no positive null vector");
        }
        if !closed {
            prop_assert!(expected < 1e-6, "no positive null vector but factor {expected}");
        }
    }
}

/// For 4 cables the tension factor is min n / max n of the unit null vector (v0.1's margin),
/// also when a 5-cable robot has lost one cable: the closed form of the 4 remaining.
#[test]
fn tension_factor_of_four_cables_is_the_null_vector_ratio() {
    let robot = CableRobot::paper();
    let kin = robot.kinematics(&Pose::from(Q0)).unwrap();
    let n = null_vector(&kin).unwrap();
    assert!((wrench_closure_margin(&kin).unwrap() - n.min() / n.max()).abs() < 1e-14);
    let six_kin = six().kinematics(&Pose::from(Q0)).unwrap();
    let failed = CableSet::EMPTY.with(4).with(5);
    let four = tension_factor(&six_kin, failed).unwrap();
    assert!((four - n.min() / n.max()).abs() < 1e-12, "{four}");
}

#[test]
fn short_numbers_stay_short_and_exact_enough() {
    use cdpr_core::math::Short;
    // messages quote values users typed: never 300 digits, and a plain value unchanged
    let cases = [
        (0.001, "0.001"),
        (400.0, "400"),
        (1e-300, "1e-300"),
        (1e-9, "1e-9"),
        (0.0, "0"),
        (1e308, "1e308"),
        (4294967296.0, "4294967296"),
        (1e300 * 3.0, "3e300"),
        (-0.30000000000000004, "-0.3"),
        (0.21734567891234, "0.217346"),
        (1.234567891234e-7, "1.2346e-7"),
        (Real::NAN, "NaN"),
        (Real::INFINITY, "inf"),
    ];
    for (x, text) in cases {
        assert_eq!(Short(x).to_string(), text, "{x:e}");
    }
}

/// The bounded programme's stop: a torque-only command that no admissible tensions of the
/// 6-cable robot realise is reported `Infeasible` with a Farkas certificate (v0.2 called a
/// failed line search infeasible without proof); a programme stopped unproven is
/// `NotConverged`; a feasible command converges within 15 iterations.
#[test]
fn an_infeasible_command_is_certified_within_the_budget() {
    use cdpr_core::tension::{QpSettings, TensionError, WarmStart, least_norm_tensions_with};
    let robot = CableRobot::six_cable_example();
    let kin = robot.kinematics(&Pose::new(0.23, 0.37, 0.31)).unwrap();
    let a = kin.jacobian.transpose();
    let (lo, hi) = (Tensions::<6>::repeat(5.0), Tensions::<6>::repeat(400.0));
    let torque = Wrench::new(0.0, 0.0, 500.0);
    let r = least_norm_tensions_with(
        &a,
        &torque,
        &lo,
        &hi,
        &mut WarmStart::default(),
        &QpSettings::DEFAULT,
    );
    assert!(matches!(r, Err(TensionError::Infeasible { .. })), "{r:?}");
    let hold = -robot.gravity_wrench();
    // a feasible programme stopped before it converged is not called infeasible
    let none = QpSettings {
        max_iterations: 0,
        ..QpSettings::DEFAULT
    };
    let r = least_norm_tensions_with(&a, &hold, &lo, &hi, &mut WarmStart::default(), &none);
    assert!(
        matches!(r, Err(TensionError::NotConverged { iterations: 0 })),
        "{r:?}"
    );
    let three = QpSettings {
        max_iterations: 15,
        ..QpSettings::DEFAULT
    };
    assert!(
        least_norm_tensions_with(&a, &hold, &lo, &hi, &mut WarmStart::default(), &three).is_ok()
    );
}

proptest! {
    /// Friction is continuous through rest (what RK4 needs of a right-hand side): its
    /// change between two twists is bounded by the slope `F_d + F_s / v_s`, where v0.2's
    /// `sign` jumped by `2 F_s` across zero. Away from rest (3 `v_s` and more) it is the
    /// paper's `F_d q_dot + F_s sign(q_dot)` to 0.5% of `F_s`.
    #[test]
    fn friction_is_continuous_through_rest_and_coulomb_away_from_it(
        a in prop::array::uniform3(-0.05..0.05f64),
        b in prop::array::uniform3(-0.05..0.05f64),
        fast in prop::array::uniform3(0.03..1.0f64),
        signs in prop::array::uniform3(any::<bool>()),
    ) {
        let mut robot = CableRobot::paper();
        robot.coulomb_friction = Wrench::new(5.0, 5.0, 0.05);
        let smooth = cdpr_core::robot::COULOMB_SMOOTHING;
        let (fa, fb) = (robot.friction_wrench(&Twist::from(a)), robot.friction_wrench(&Twist::from(b)));
        for k in 0..3 {
            let slope = robot.viscous_friction[k] + robot.coulomb_friction[k] / smooth[k];
            prop_assert!((fa[k] - fb[k]).abs() <= slope * (a[k] - b[k]).abs() + 1e-12, "{k}: {a:?} {b:?}");
        }
        let v = Twist::from_fn(|k, _| {
            let s = fast[k] * 10.0 * smooth[k] / 0.1;
            if signs[k] { s } else { -s }
        });
        let f = robot.friction_wrench(&v);
        for k in 0..3 {
            let paper = robot.viscous_friction[k] * v[k] + robot.coulomb_friction[k] * v[k].signum();
            prop_assert!((f[k] - paper).abs() <= 0.005 * robot.coulomb_friction[k], "{k}: {} vs {paper}", f[k]);
        }
    }
}

/// A pulley's exit point is where the straight part touches it: at the radius from the
/// centre, and the straight part at right angles to that radius (a tangent); the cable
/// leaves on the side its sign says (counterclockwise round the pulley: the exit point to
/// the right of the line from the centre to the body).
#[test]
fn a_pulleys_exit_point_is_a_tangent_point_on_the_side_its_sign_says() {
    use cdpr_core::robot::pulley_cable;
    let centre = Vector2::new(-0.9, 1.6);
    let point = Vector2::new(0.1, 0.5);
    for radius in [0.02, -0.02] {
        let (length, toward) = pulley_cable(centre, point, radius, 0.0).unwrap();
        let d = (point - centre).norm();
        let straight = (d * d - radius * radius).sqrt();
        let exit = point + toward * straight;
        assert!(((exit - centre).norm() - radius.abs()).abs() < 1e-12);
        assert!(toward.dot(&(exit - centre)).abs() < 1e-12, "tangent");
        let side = cdpr_core::math::cross_z(&(point - centre), &(exit - centre));
        assert_eq!(side < 0.0, radius > 0.0, "radius {radius}: side {side}");
        assert!(length.is_finite());
    }
    assert!(pulley_cable(centre, centre + Vector2::new(0.01, 0.0), 0.02, 0.0).is_none());
}
