//! The DARE solver against an independent computation: the stable invariant subspace of the
//! symplectic matrix (eigenvector method), on the sample models of the paper and on seeded
//! random systems, with and without a cross term; and its errors on unsolvable data.

use mpc_qp::dare::{riccati_gain, solve_dare, DareError};
use nalgebra::{dmatrix, Complex, DMatrix, Schur, SVD};

// ---------------------------------------------------------------- models (copied data)

/// Zero-order hold: exp([[A, B], [0, 0]]·Ts) = [[A_d, B_d], [0, I]].
fn zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, ts: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, m) = (a.nrows(), b.ncols());
    let mut blk = DMatrix::zeros(n + m, n + m);
    blk.view_mut((0, 0), (n, n)).copy_from(a);
    blk.view_mut((0, n), (n, m)).copy_from(b);
    let e = (blk * ts).exp();
    (
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    )
}

fn double_integrator() -> (DMatrix<f64>, DMatrix<f64>) {
    (dmatrix![1.0, 0.2; 0.0, 1.0], dmatrix![0.02; 0.2])
}

fn quadrotor() -> (DMatrix<f64>, DMatrix<f64>) {
    let a = dmatrix![-3.3978, 0.0227, 0.0972; 0.0, 0.0, 1.0; -1.0041, 0.0, -2.2879];
    let b = dmatrix![0.7683; 0.0; -5.9902];
    zoh(&a, &b, 0.05)
}

/// shared/problems/aircraft_ts005_input_bounds.json (continuous, Ts = 0.05).
fn aircraft() -> (DMatrix<f64>, DMatrix<f64>) {
    let a = DMatrix::from_row_slice(
        7,
        7,
        &[
            -0.322, 0.064, 0.0364, -0.9917, 0.0003, 0.0008, 0.0, //
            0.0, 0.0, 1.0, 0.0037, 0.0, 0.0, 0.0, //
            -30.64, 0.0, -3.678, 0.0046, -0.7333, 0.1315, 0.0, //
            8.5396, 0.0, -0.025, -0.476, -0.0319, -0.062, 0.0, //
            0.0, 0.0, 0.0, 0.0, -20.2, 0.0, 0.0, //
            0.0, 0.0, 0.0, 0.0, 0.0, -20.2, 0.0, //
            0.0, 0.0, 0.0, 57.29, 0.0, 0.0, 0.0,
        ],
    );
    let mut b = DMatrix::zeros(7, 2);
    b[(4, 0)] = 20.2;
    b[(5, 1)] = 20.2;
    zoh(&a, &b, 0.05)
}

/// shared/problems/oscillating_masses_N15.json (continuous, Ts = 0.5): six masses in a chain.
fn oscillating_masses() -> (DMatrix<f64>, DMatrix<f64>) {
    let mut a = DMatrix::zeros(12, 12);
    for i in 0..6 {
        a[(i, 6 + i)] = 1.0;
        a[(6 + i, i)] = -2.0;
        if i > 0 {
            a[(6 + i, i - 1)] = 1.0;
        }
        if i < 5 {
            a[(6 + i, i + 1)] = 1.0;
        }
    }
    let mut b = DMatrix::zeros(12, 3);
    b[(6, 0)] = 1.0;
    b[(7, 0)] = -1.0;
    b[(8, 1)] = 1.0;
    b[(9, 2)] = 1.0;
    b[(10, 1)] = -1.0;
    b[(11, 2)] = -1.0;
    zoh(&a, &b, 0.5)
}

/// A small deterministic generator (xorshift64*), so that the random cases are seeded.
struct Rng(u64);
impl Rng {
    fn next_f64(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let v = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (v >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform on [−1, 1).
    fn sym(&mut self) -> f64 {
        2.0 * self.next_f64() - 1.0
    }
    fn matrix(&mut self, r: usize, c: usize) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |_, _| self.sym())
    }
}

// ---------------------------------------------------------------- the independent method

/// Eigenvalues of a real matrix from nalgebra's real Schur form (2×2 blocks solved here).
fn eigvals(m: &DMatrix<f64>) -> Vec<Complex<f64>> {
    let t = Schur::new(m.clone()).unpack().1;
    let n = t.nrows();
    let mut out = Vec::new();
    let mut i = 0;
    while i < n {
        if i + 1 < n && t[(i + 1, i)] != 0.0 {
            let (a, b, c, d) = (t[(i, i)], t[(i, i + 1)], t[(i + 1, i)], t[(i + 1, i + 1)]);
            let disc = Complex::new(0.25 * (a - d) * (a - d) + b * c, 0.0).sqrt();
            out.push(Complex::new(0.5 * (a + d), 0.0) + disc);
            out.push(Complex::new(0.5 * (a + d), 0.0) - disc);
            i += 2;
        } else {
            out.push(Complex::new(t[(i, i)], 0.0));
            i += 1;
        }
    }
    out
}

/// The stabilizing DARE solution for (A, B, Q, R) (no cross term; A invertible) by the
/// eigenvector method: the stable eigenvectors [U1; U2] of the symplectic matrix
/// Z = [[A + G A⁻ᵀ Q, −G A⁻ᵀ], [−A⁻ᵀ Q, A⁻ᵀ]], G = BR⁻¹Bᵀ, give P = U2 U1⁻¹. Each eigenvector
/// (or a basis of each cluster of equal stable eigenvalues) is the null space of Z − λI from a
/// complex SVD.
fn dare_eigenvector(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> DMatrix<f64> {
    let n = a.nrows();
    let ait = a.clone().try_inverse().expect("A invertible").transpose();
    let g = b * r.clone().try_inverse().expect("R invertible") * b.transpose();
    let mut z = DMatrix::zeros(2 * n, 2 * n);
    z.view_mut((0, 0), (n, n)).copy_from(&(a + &g * &ait * q));
    z.view_mut((0, n), (n, n)).copy_from(&(-&g * &ait));
    z.view_mut((n, 0), (n, n)).copy_from(&(-&ait * q));
    z.view_mut((n, n), (n, n)).copy_from(&ait);
    let stable: Vec<Complex<f64>> = eigvals(&z).into_iter().filter(|l| l.norm() < 1.0).collect();
    assert_eq!(
        stable.len(),
        n,
        "the symplectic matrix must have n stable eigenvalues"
    );
    let zc = z.map(|v| Complex::new(v, 0.0));
    let mut u = DMatrix::<Complex<f64>>::zeros(2 * n, n);
    let mut col = 0;
    let mut done = vec![false; n];
    for i in 0..n {
        if done[i] {
            continue;
        }
        let lam = stable[i];
        let cluster: Vec<usize> = (i..n)
            .filter(|&j| !done[j] && (stable[j] - lam).norm() <= 1e-7 * (1.0 + lam.norm()))
            .collect();
        let k = cluster.len();
        let mut m = zc.clone();
        for d in 0..2 * n {
            m[(d, d)] -= lam;
        }
        let svd = SVD::new(m, false, true);
        let vt = svd.v_t.expect("V requested");
        // Right singular vectors of the k smallest singular values (sorted descending).
        for j in 0..k {
            let row = vt.row(2 * n - 1 - j).map(|c| c.conj());
            u.set_column(col, &row.transpose());
            col += 1;
        }
        for j in cluster {
            done[j] = true;
        }
    }
    let u1 = u.view((0, 0), (n, n)).into_owned();
    let u2 = u.view((n, 0), (n, n)).into_owned();
    // P U1 = U2  ⇔  U1ᵀ Pᵀ = U2ᵀ.
    let pt = u1
        .transpose()
        .lu()
        .solve(&u2.transpose())
        .expect("U1 invertible");
    let p = pt.transpose();
    let imag = p.map(|c| c.im.abs()).max();
    let re = p.map(|c| c.re);
    assert!(
        imag <= 1e-8 * re.amax().max(1.0),
        "P from the eigenvectors is not real: {imag:e}"
    );
    (&re + re.transpose()) * 0.5
}

fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).amax() / b.amax().max(f64::MIN_POSITIVE)
}

/// Solves with `solve_dare` and compares P and H with the eigenvector method (to 1e-8 relative),
/// the cross term removed for the reference by Ā = A − BR⁻¹Sᵀ, Q̄ = Q − SR⁻¹Sᵀ. Returns the
/// relative differences in P and H.
fn check_against_eigenvectors(
    name: &str,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
) -> (f64, f64) {
    let sol = solve_dare(a, b, q, r, s).unwrap_or_else(|e| panic!("{name}: {e}"));
    let (abar, qbar) = match s {
        Some(s) => {
            let rinv_st = r.clone().try_inverse().unwrap() * s.transpose();
            (a - b * &rinv_st, q - s * &rinv_st)
        }
        None => (a.clone(), q.clone()),
    };
    let p_ref = dare_eigenvector(&abar, b, &qbar, r);
    let h_ref = riccati_gain_reference(a, b, r, s, &p_ref);
    let (dp, dh) = (rel(&sol.p, &p_ref), rel(&sol.gain, &h_ref));
    let ref_residual = mpc_qp::dare::dare_residual(a, b, q, r, s, &p_ref)
        .map_or(f64::NAN, |res| res.norm() / p_ref.norm().max(1.0));
    eprintln!(
        "{name}: |ΔP|/|P| = {dp:.2e}, |ΔH|/|H| = {dh:.2e}, residual {:.2e} (eigenvector method: \
         {ref_residual:.2e}), ρ = {:.6}, iterations {}",
        sol.residual, sol.closed_loop_spectral_radius, sol.iterations
    );
    assert!(
        dp <= 1e-8,
        "{name}: P differs from the eigenvector method by {dp:e} (relative)"
    );
    assert!(
        dh <= 1e-8,
        "{name}: H differs from the eigenvector method by {dh:e} (relative)"
    );
    assert!(sol.residual <= 1e-10, "{name}: residual {:e}", sol.residual);
    assert!(sol.closed_loop_spectral_radius < 1.0);
    // The gain reported is the gain of the P reported.
    let h_own = riccati_gain(a, b, r, s, &sol.p).unwrap();
    assert!(rel(&sol.gain, &h_own) <= 1e-12);
    (dp, dh)
}

/// H = −(R + BᵀPB)⁻¹(BᵀPA + Sᵀ), computed here with a plain inverse (independent of the crate).
fn riccati_gain_reference(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    p: &DMatrix<f64>,
) -> DMatrix<f64> {
    let mut rhs = b.transpose() * p * a;
    if let Some(s) = s {
        rhs += s.transpose();
    }
    -(r + b.transpose() * p * b).try_inverse().unwrap() * rhs
}

// ---------------------------------------------------------------- agreement

#[test]
fn double_integrator_agrees_with_eigenvector_method() {
    let (a, b) = double_integrator();
    check_against_eigenvectors(
        "double integrator",
        &a,
        &b,
        &DMatrix::identity(2, 2),
        &dmatrix![1.0],
        None,
    );
    check_against_eigenvectors(
        "double integrator, R = 0.01",
        &a,
        &b,
        &dmatrix![1.0, 0.0; 0.0, 0.0],
        &dmatrix![0.01],
        None,
    );
}

#[test]
fn quadrotor_agrees_with_eigenvector_method() {
    let (a, b) = quadrotor();
    check_against_eigenvectors(
        "quadrotor, Q = I",
        &a,
        &b,
        &DMatrix::identity(3, 3),
        &dmatrix![0.1],
        None,
    );
    // Output weight CᵀQC with C = [3, −2, 1], Q = 10 (rank one).
    let c = dmatrix![3.0, -2.0, 1.0];
    let q = c.transpose() * dmatrix![10.0] * &c;
    check_against_eigenvectors("quadrotor, Q = CᵀQC", &a, &b, &q, &dmatrix![0.1], None);
}

#[test]
fn aircraft_agrees_with_eigenvector_method() {
    let (a, b) = aircraft();
    let q = DMatrix::from_diagonal(&nalgebra::dvector![20.0, 10.0, 1.0, 20.0, 0.0, 0.0, 0.01]);
    let r = DMatrix::from_diagonal(&nalgebra::dvector![0.01, 0.01]);
    check_against_eigenvectors("aircraft", &a, &b, &q, &r, None);
}

#[test]
fn oscillating_masses_agree_with_eigenvector_method() {
    let (a, b) = oscillating_masses();
    check_against_eigenvectors(
        "oscillating masses",
        &a,
        &b,
        &DMatrix::identity(12, 12),
        &DMatrix::identity(3, 3),
        None,
    );
}

#[test]
fn random_stabilizable_systems_agree_with_eigenvector_method() {
    let mut rng = Rng(0x5eed_1234_abcd_0001);
    let mut worst = (0.0f64, 0.0f64);
    for case in 0..12 {
        let n = 2 + case % 6;
        let m = 1 + case % 3;
        // Spectral radius around 1.3: typically some unstable modes; B random (so (A, B) is
        // controllable with probability one); Q ⪰ 0 of rank n − 1 or full; R ≻ 0.
        let a0 = rng.matrix(n, n);
        let rho = mpc_qp::stability::spectral_radius(&a0).unwrap();
        let a = a0 * (1.3 / rho);
        let b = rng.matrix(n, m);
        let l = rng.matrix(n, if case % 2 == 0 { n } else { n - 1 });
        let q = &l * l.transpose();
        let lr = rng.matrix(m, m);
        let r = &lr * lr.transpose() + DMatrix::identity(m, m) * 0.1;
        let (dp, dh) = check_against_eigenvectors(
            &format!("random case {case} (n={n}, m={m})"),
            &a,
            &b,
            &q,
            &r,
            None,
        );
        worst = (worst.0.max(dp), worst.1.max(dh));
    }
    eprintln!(
        "random systems: worst |ΔP|/|P| = {:.2e}, |ΔH|/|H| = {:.2e}",
        worst.0, worst.1
    );
}

#[test]
fn cross_term_agrees_with_eigenvector_method() {
    let mut rng = Rng(0x0c0f_fee0_0000_0042);
    for case in 0..6 {
        let n = 3 + case % 3;
        let m = 1 + case % 2;
        let a0 = rng.matrix(n, n);
        let a = &a0 * (1.2 / mpc_qp::stability::spectral_radius(&a0).unwrap());
        let b = rng.matrix(n, m);
        // [[Q, S], [Sᵀ, R]] = LLᵀ ≻ 0, so Q − SR⁻¹Sᵀ ≻ 0.
        let l = rng.matrix(n + m, n + m);
        let w = &l * l.transpose() + DMatrix::identity(n + m, n + m) * 0.05;
        let q = w.view((0, 0), (n, n)).into_owned();
        let s = w.view((0, n), (n, m)).into_owned();
        let r = w.view((n, n), (m, m)).into_owned();
        check_against_eigenvectors(&format!("cross term case {case}"), &a, &b, &q, &r, Some(&s));
    }
    // Output tracking of the quadrotor with a feedthrough: CᵀQC, R + DᵀQD, CᵀQD.
    let (a, b) = quadrotor();
    let c = dmatrix![3.0, -2.0, 1.0];
    let d = dmatrix![0.5];
    let qy = dmatrix![10.0];
    let q = c.transpose() * &qy * &c;
    let r = dmatrix![0.1] + d.transpose() * &qy * &d;
    let s = c.transpose() * &qy * &d;
    check_against_eigenvectors("quadrotor output tracking with D", &a, &b, &q, &r, Some(&s));
}

// ---------------------------------------------------------------- errors

#[test]
fn unstabilizable_system_is_rejected() {
    let a = dmatrix![2.0, 0.0; 0.0, 0.5];
    let b = dmatrix![0.0; 1.0];
    let err = solve_dare(&a, &b, &DMatrix::identity(2, 2), &dmatrix![1.0], None).unwrap_err();
    match &err {
        DareError::NotStabilizable(msg) => assert!(msg.contains("λ = 2"), "message: {msg}"),
        other => panic!("expected NotStabilizable, got {other:?}"),
    }
    // An unreachable mode on the unit circle is also unstabilizable.
    let a = dmatrix![1.0, 0.0; 0.0, 0.5];
    let err = solve_dare(&a, &b, &DMatrix::identity(2, 2), &dmatrix![1.0], None).unwrap_err();
    assert!(matches!(err, DareError::NotStabilizable(_)), "{err:?}");
    // An unreachable stable mode is fine (stabilizable, not controllable).
    let a = dmatrix![0.9, 0.0; 0.0, 1.5];
    let sol = solve_dare(&a, &b, &DMatrix::identity(2, 2), &dmatrix![1.0], None).unwrap();
    assert!(sol.closed_loop_spectral_radius < 1.0 && sol.residual < 1e-12);
    // P of the unreachable stable mode: 1/(1 − 0.81).
    assert!((sol.p[(0, 0)] - 1.0 / (1.0 - 0.81)).abs() < 1e-10);
}

#[test]
fn unobservable_mode_on_unit_circle_is_rejected() {
    let t = std::f64::consts::PI / 6.0;
    let a = dmatrix![t.cos(), -t.sin(); t.sin(), t.cos()];
    let b = dmatrix![0.0; 1.0];
    let err = solve_dare(&a, &b, &DMatrix::zeros(2, 2), &dmatrix![1.0], None).unwrap_err();
    match &err {
        DareError::NoStabilizingSolution(msg) => {
            assert!(
                msg.contains("unit circle") && msg.contains("not observable"),
                "message: {msg}"
            )
        }
        other => panic!("expected NoStabilizingSolution, got {other:?}"),
    }
    // The same rotation with Q = e₁e₁ᵀ is observable: solvable.
    let sol = solve_dare(&a, &b, &dmatrix![1.0, 0.0; 0.0, 0.0], &dmatrix![1.0], None).unwrap();
    assert!(sol.closed_loop_spectral_radius < 1.0 && sol.residual < 1e-12);
    // An unobservable mode *off* the circle is fine: A = diag(1.5, 0.5), Q = 0 gives P ≠ 0
    // (the unstable mode must still be stabilized) and a stable closed loop.
    let a = dmatrix![1.5, 0.0; 0.0, 0.5];
    let b = dmatrix![1.0; 1.0];
    let sol = solve_dare(&a, &b, &DMatrix::zeros(2, 2), &dmatrix![1.0], None).unwrap();
    assert!(sol.closed_loop_spectral_radius < 1.0 && sol.residual < 1e-12);
    assert!(sol.p.amax() > 0.1);
    check_against_eigenvectors(
        "unobservable unstable mode",
        &a,
        &b,
        &DMatrix::zeros(2, 2),
        &dmatrix![1.0],
        None,
    );
    // Integrator unobservable from the weight: A = 1, Q = 0.
    let err = solve_dare(
        &dmatrix![1.0],
        &dmatrix![1.0],
        &dmatrix![0.0],
        &dmatrix![1.0],
        None,
    )
    .unwrap_err();
    assert!(
        matches!(err, DareError::NoStabilizingSolution(_)),
        "{err:?}"
    );
}

#[test]
fn bad_data_gives_errors_not_nan() {
    let (a, b) = double_integrator();
    let q = DMatrix::identity(2, 2);
    let r = dmatrix![1.0];
    let invalid = |res: Result<_, DareError>, what: &str| match res {
        Err(DareError::Invalid(msg)) => {
            assert!(msg.contains(what), "message {msg:?} should name {what}")
        }
        other => panic!("expected Invalid naming {what}, got {other:?}"),
    };
    invalid(solve_dare(&a, &b, &q, &dmatrix![0.0], None), "R");
    invalid(solve_dare(&a, &b, &q, &dmatrix![-1.0], None), "R");
    invalid(
        solve_dare(&a, &b, &dmatrix![1.0, 0.0; 0.0, -1.0], &r, None),
        "Q",
    );
    invalid(
        solve_dare(&a, &b, &dmatrix![1.0, 0.5; 0.0, 1.0], &r, None),
        "Q",
    );
    invalid(solve_dare(&a, &b, &DMatrix::identity(3, 3), &r, None), "Q");
    invalid(solve_dare(&a, &dmatrix![1.0, 0.0], &q, &r, None), "B");
    invalid(solve_dare(&a, &b, &q, &r, Some(&dmatrix![1.0])), "S");
    let mut a_nan = a.clone();
    a_nan[(0, 1)] = f64::NAN;
    invalid(solve_dare(&a_nan, &b, &q, &r, None), "A");
    let mut q_inf = q.clone();
    q_inf[(1, 1)] = f64::INFINITY;
    invalid(solve_dare(&a, &b, &q_inf, &r, None), "Q");
    // A cross term too large for Q: Q − SR⁻¹Sᵀ is indefinite.
    invalid(
        solve_dare(&a, &b, &q, &r, Some(&dmatrix![2.0; 0.0])),
        "Q − SR⁻¹Sᵀ",
    );
    invalid(
        solve_dare(
            &DMatrix::zeros(0, 0),
            &DMatrix::zeros(0, 1),
            &DMatrix::zeros(0, 0),
            &r,
            None,
        ),
        "A",
    );
}

#[test]
fn zero_weight_on_a_stable_system_gives_zero() {
    let a = dmatrix![0.5, 0.1; 0.0, -0.3];
    let b = dmatrix![1.0; 0.0];
    let sol = solve_dare(&a, &b, &DMatrix::zeros(2, 2), &dmatrix![1.0], None).unwrap();
    assert_eq!(sol.p.amax(), 0.0);
    assert_eq!(sol.gain.amax(), 0.0);
    assert!((sol.closed_loop_spectral_radius - 0.5).abs() < 1e-14);
}

#[test]
fn scalar_dare_has_the_closed_form() {
    // x⁺ = a x + b u, cost q x² + r u²: p = q + a²p − a²b²p²/(r + b²p), the positive root of
    // b² p² + (r − a²r − qb²) p − qr = 0.
    let (a, b, q, r) = (1.2f64, 0.5f64, 2.0f64, 0.3f64);
    let (qa, qb, qc) = (b * b, r - a * a * r - q * b * b, -q * r);
    let p_exact = (-qb + (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
    let sol = solve_dare(&dmatrix![a], &dmatrix![b], &dmatrix![q], &dmatrix![r], None).unwrap();
    assert!(
        (sol.p[(0, 0)] - p_exact).abs() <= 1e-13 * p_exact,
        "{} vs {p_exact}",
        sol.p[(0, 0)]
    );
    let h = -a * b * p_exact / (r + b * b * p_exact);
    assert!((sol.gain[(0, 0)] - h).abs() <= 1e-13 * h.abs());
}
