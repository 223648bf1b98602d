//! The standard convex QP every backend takes:
//!
//! ```text
//! minimize   ½ zᵀ P z + qᵀ z + c
//! subject to l ≤ A z ≤ u
//! ```
//!
//! `P` (n×n) is stored as its upper triangle in CSC form, `A` (m×n) in CSC
//! form; `l`, `u` may hold `-∞` / `+∞` for an unbounded side; `l_i = u_i` is an
//! equality row. A [`Qp`] is validated when it is built, so a backend never
//! sees a malformed one. A QP may carry a checked stage descriptor
//! ([`Qp::with_stages`], see [`crate::stages`]) for the backends that exploit
//! a chain of stages.
//!
//! **Infinity.** A bound side is infinite (absent) iff `|b| ≥ 10²⁰`
//! ([`crate::rows::INFINITE_BOUND`]; `±∞` is the usual way to write it):
//! `−10²⁵` as a lower bound is no bound at all, and every backend and the
//! residuals below read it so. A lower bound `≥ 10²⁰` or an upper bound
//! `≤ −10²⁰` is refused ([`QpError::BoundAtInfinity`]); see [`crate::rows`].

use std::sync::Arc;

use crate::convexity::{check_definiteness, Definiteness, QP_CONVEXITY_TOL};
use crate::csc::CscMatrix;
use crate::error::QpError;
use crate::rows::{is_finite_bound, INFINITE_BOUND};
use crate::stages::StageStructure;

/// A validated convex QP in the standard form.
#[derive(Debug, Clone, PartialEq)]
pub struct Qp {
    name: String,
    p: CscMatrix,
    q: Vec<f64>,
    c: f64,
    a: CscMatrix,
    l: Vec<f64>,
    u: Vec<f64>,
    stages: Option<Arc<StageStructure>>,
}

/// Residuals of a candidate primal–dual pair, in the infinity norm, computed
/// by this crate (never taken from a solver's own report).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Residuals {
    /// Largest violation of `l ≤ Az ≤ u`: `max_i max(l_i − (Az)_i, (Az)_i − u_i, 0)`
    /// over the present (finite) sides.
    pub primal: f64,
    /// Stationarity `‖Pz + q + Aᵀy‖∞`, plus the size of any multiplier that
    /// pushes against an infinite bound (`y_i > 0` with `u_i` infinite, `y_i < 0` with `l_i`
    /// infinite).
    pub dual: f64,
    /// Complementarity `max_i max(y_i⁺·|u_i − (Az)_i|, y_i⁻·|(Az)_i − l_i|)` over finite sides.
    pub complementarity: f64,
}

impl Residuals {
    /// Residuals of a solve that returned no point.
    pub const NAN: Residuals = Residuals {
        primal: f64::NAN,
        dual: f64::NAN,
        complementarity: f64::NAN,
    };
}

impl Qp {
    /// Builds and validates a QP.
    ///
    /// Checks: P square n×n and upper triangular, A m×n, q of length n, l and u
    /// of length m, every value finite except the infinite sides of bounds
    /// (`l_i = −∞` or `u_i = +∞`), no bound at the wrong infinity (`l_i ≥ 10²⁰`,
    /// `u_i ≤ −10²⁰`), and `l_i ≤ u_i`.
    pub fn new(
        p: CscMatrix,
        q: Vec<f64>,
        c: f64,
        a: CscMatrix,
        l: Vec<f64>,
        u: Vec<f64>,
    ) -> Result<Self, QpError> {
        let qp = Self {
            name: String::new(),
            p,
            q,
            c,
            a,
            l,
            u,
            stages: None,
        };
        qp.validate()?;
        Ok(qp)
    }

    /// Attaches a stage descriptor after checking it against this QP's
    /// sparsity ([`StageStructure::check`]).
    pub fn with_stages(mut self, stages: StageStructure) -> Result<Self, QpError> {
        stages.check(&self)?;
        self.stages = Some(Arc::new(stages));
        Ok(self)
    }

    /// The stage descriptor, when one was attached.
    pub fn stages(&self) -> Option<&StageStructure> {
        self.stages.as_deref()
    }

    /// Sets the name carried into solution documents.
    pub fn with_name(mut self, name: impl Into<String>) -> Self {
        self.name = name.into();
        self
    }

    /// Re-checks every invariant (after in-place changes through the `*_mut` accessors).
    pub fn validate(&self) -> Result<(), QpError> {
        let n = self.q.len();
        self.p.check("P")?;
        self.a.check("A")?;
        if self.p.nrows != n || self.p.ncols != n {
            return Err(QpError::DimensionMismatch {
                what: "P",
                expected: format!("{n}×{n} (n = length of q)"),
                got: format!("{}×{}", self.p.nrows, self.p.ncols),
            });
        }
        if let Some((row, col, _)) = self.p.triplets().find(|&(i, j, _)| i > j) {
            return Err(QpError::NotUpperTriangular { row, col });
        }
        if self.a.ncols != n {
            return Err(QpError::DimensionMismatch {
                what: "A",
                expected: format!("{n} columns (n = length of q)"),
                got: format!("{} columns", self.a.ncols),
            });
        }
        let m = self.a.nrows;
        for (what, v) in [("l", &self.l), ("u", &self.u)] {
            if v.len() != m {
                return Err(QpError::DimensionMismatch {
                    what,
                    expected: format!("length {m} (rows of A)"),
                    got: format!("length {}", v.len()),
                });
            }
        }
        if let Some(index) = self.q.iter().position(|x| !x.is_finite()) {
            return Err(QpError::NonFinite { what: "q", index });
        }
        if !self.c.is_finite() {
            return Err(QpError::NonFinite {
                what: "c",
                index: 0,
            });
        }
        check_bounds(&self.l, &self.u)
    }

    /// What every backend's setup checks before it touches the data:
    /// [`Qp::validate`], at least one variable ([`QpError::NoVariables`]),
    /// and convexity: P positive semidefinite by the test of
    /// [`crate::convexity`] with [`QP_CONVEXITY_TOL`] ([`QpError::NotConvex`], naming `P` and the
    /// evidence). Costs one sparse Cholesky factorization of P (see
    /// [`crate::convexity`]); the structural checks of [`Qp::validate`]
    /// stay cheap and separate for the per-step path.
    pub fn check_solvable(&self) -> Result<(), QpError> {
        self.validate()?;
        if self.n() == 0 {
            return Err(QpError::NoVariables);
        }
        check_definiteness(&self.p, Definiteness::Semidefinite, QP_CONVEXITY_TOL)
            .map_err(|failure| QpError::NotConvex { what: "P", failure })
    }

    /// Number of variables n.
    pub fn n(&self) -> usize {
        self.q.len()
    }
    /// Number of constraint rows m.
    pub fn m(&self) -> usize {
        self.l.len()
    }
    /// The problem's name ("" when none was given).
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Upper triangle of P.
    pub fn p(&self) -> &CscMatrix {
        &self.p
    }
    /// Linear term q.
    pub fn q(&self) -> &[f64] {
        &self.q
    }
    /// Constant term c.
    pub fn c(&self) -> f64 {
        self.c
    }
    /// Constraint matrix A.
    pub fn a(&self) -> &CscMatrix {
        &self.a
    }
    /// Lower bounds l (−∞ for none).
    pub fn l(&self) -> &[f64] {
        &self.l
    }
    /// Upper bounds u (+∞ for none).
    pub fn u(&self) -> &[f64] {
        &self.u
    }

    /// Mutable q, for in-place per-step updates; keep it finite.
    pub fn q_mut(&mut self) -> &mut [f64] {
        &mut self.q
    }
    /// Mutable c.
    pub fn c_mut(&mut self) -> &mut f64 {
        &mut self.c
    }
    /// Mutable bounds `(l, u)`, for in-place per-step updates; keep `l ≤ u`.
    pub fn bounds_mut(&mut self) -> (&mut [f64], &mut [f64]) {
        (&mut self.l, &mut self.u)
    }
    /// Mutable values of P (pattern fixed).
    pub fn p_values_mut(&mut self) -> &mut [f64] {
        &mut self.p.nzval
    }
    /// Mutable values of A (pattern fixed).
    pub fn a_values_mut(&mut self) -> &mut [f64] {
        &mut self.a.nzval
    }

    /// Replaces q after checking its length and values.
    pub fn set_q(&mut self, q: &[f64]) -> Result<(), QpError> {
        check_len("q", q.len(), self.n())?;
        if let Some(index) = q.iter().position(|x| !x.is_finite()) {
            return Err(QpError::NonFinite { what: "q", index });
        }
        self.q.copy_from_slice(q);
        Ok(())
    }

    /// Replaces the bounds after checking lengths, values and `l ≤ u`.
    pub fn set_bounds(&mut self, l: &[f64], u: &[f64]) -> Result<(), QpError> {
        check_len("l", l.len(), self.m())?;
        check_len("u", u.len(), self.m())?;
        check_bounds(l, u)?;
        self.l.copy_from_slice(l);
        self.u.copy_from_slice(u);
        Ok(())
    }

    /// Replaces the stored values of P (same pattern as at construction).
    pub fn set_p_values(&mut self, vals: &[f64]) -> Result<(), QpError> {
        check_len("P values", vals.len(), self.p.nnz())?;
        if let Some(index) = vals.iter().position(|x| !x.is_finite()) {
            return Err(QpError::NonFinite {
                what: "P values",
                index,
            });
        }
        self.p.nzval.copy_from_slice(vals);
        Ok(())
    }

    /// Replaces the stored values of A (same pattern as at construction).
    pub fn set_a_values(&mut self, vals: &[f64]) -> Result<(), QpError> {
        check_len("A values", vals.len(), self.a.nnz())?;
        if let Some(index) = vals.iter().position(|x| !x.is_finite()) {
            return Err(QpError::NonFinite {
                what: "A values",
                index,
            });
        }
        self.a.nzval.copy_from_slice(vals);
        Ok(())
    }

    /// The objective ½zᵀPz + qᵀz + c (allocates a length-n buffer).
    pub fn objective(&self, z: &[f64]) -> f64 {
        let mut work = vec![0.0; self.n()];
        self.objective_with(z, &mut work)
    }

    /// The objective, using `work` (length n) as scratch: allocation-free.
    pub fn objective_with(&self, z: &[f64], work: &mut [f64]) -> f64 {
        work.iter_mut().for_each(|w| *w = 0.0);
        self.p.sym_upper_mul_add(z, work);
        let mut f = self.c;
        for i in 0..self.n() {
            f += z[i] * (0.5 * work[i] + self.q[i]);
        }
        f
    }

    /// Residuals of `(z, y)` (allocates scratch).
    pub fn residuals(&self, z: &[f64], y: &[f64]) -> Residuals {
        let mut wn = vec![0.0; self.n()];
        let mut wm = vec![0.0; self.m()];
        self.residuals_with(z, y, &mut wn, &mut wm)
    }

    /// The objective and the residuals of `(z, y)` together, computing `Pz`
    /// once (what a backend reports after each solve): allocation-free with
    /// scratch `work_n` (length n) and `work_m` (length m). Equal to
    /// [`Qp::objective_with`] and [`Qp::residuals_with`] called one after the other.
    pub fn evaluate_with(
        &self,
        z: &[f64],
        y: &[f64],
        work_n: &mut [f64],
        work_m: &mut [f64],
    ) -> (f64, Residuals) {
        let (f, res, _) = self.evaluate_parts(z, y, work_n, work_m);
        (f, res)
    }

    /// [`Qp::evaluate_with`] and the sizes `‖Pz‖∞`, `‖Aᵀy‖∞` of the terms of
    /// the gradient (`work_m` receives Az, `work_n` the gradient
    /// `Pz + q + Aᵀy`), from one product with each of P, A and Aᵀ.
    pub(crate) fn evaluate_parts(
        &self,
        z: &[f64],
        y: &[f64],
        work_n: &mut [f64],
        work_m: &mut [f64],
    ) -> (f64, Residuals, [f64; 2]) {
        work_n.iter_mut().for_each(|w| *w = 0.0);
        self.p.sym_upper_mul_add(z, work_n);
        let mut f = self.c;
        let mut pz = 0.0f64;
        for i in 0..self.n() {
            pz = pz.max(work_n[i].abs());
            f += z[i] * (0.5 * work_n[i] + self.q[i]);
            work_n[i] += self.q[i];
        }
        let (res, aty) = self.residuals_from_gradient(z, y, work_n, work_m);
        (f, res, [pz, aty])
    }

    /// [`Qp::evaluate_parts`] from the products `az = Az`, `pz = Pz` and
    /// `aty = Aᵀy` at `(z, y)`, computed elsewhere (a backend's structured
    /// products: the same values, summed in another order), without
    /// touching A or P. `grad` receives `Pz + q + Aᵀy`.
    pub(crate) fn evaluate_products(
        &self,
        z: &[f64],
        y: &[f64],
        [az, pz, aty]: [&[f64]; 3],
        grad: &mut [f64],
    ) -> (f64, Residuals, [f64; 2]) {
        let mut f = self.c;
        let (mut pzn, mut atyn, mut dual) = (0.0f64, 0.0f64, 0.0f64);
        for i in 0..self.n() {
            pzn = pzn.max(pz[i].abs());
            atyn = atyn.max(aty[i].abs());
            f += z[i] * (0.5 * pz[i] + self.q[i]);
            grad[i] = pz[i] + self.q[i] + aty[i];
            dual = dual.max(grad[i].abs());
        }
        let (primal, bound_dual, comp) = self.bound_residuals_at(az, y);
        let res = Residuals {
            primal,
            dual: dual.max(bound_dual),
            complementarity: comp,
        };
        (f, res, [pzn, atyn])
    }

    /// [`Qp::evaluate_with`] when `has_point` (the status of a solve came
    /// with a point worth reporting), `(NaN, Residuals::NAN)` otherwise: what
    /// every backend's summary reports.
    pub fn evaluate_if(
        &self,
        has_point: bool,
        z: &[f64],
        y: &[f64],
        work_n: &mut [f64],
        work_m: &mut [f64],
    ) -> (f64, Residuals) {
        if has_point {
            self.evaluate_with(z, y, work_n, work_m)
        } else {
            (f64::NAN, Residuals::NAN)
        }
    }

    /// Residuals of `(z, y)` with caller scratch `work_n` (length n) and
    /// `work_m` (length m): allocation-free, for the per-step path.
    pub fn residuals_with(
        &self,
        z: &[f64],
        y: &[f64],
        work_n: &mut [f64],
        work_m: &mut [f64],
    ) -> Residuals {
        work_n.copy_from_slice(&self.q);
        self.p.sym_upper_mul_add(z, work_n);
        self.residuals_from_gradient(z, y, work_n, work_m).0
    }

    /// The bound part of the residuals: primal violation, the dual
    /// contribution of multipliers pushing on infinite sides, and
    /// complementarity (`work_m` receives Az).
    fn bound_residuals(&self, z: &[f64], y: &[f64], work_m: &mut [f64]) -> (f64, f64, f64) {
        work_m.iter_mut().for_each(|w| *w = 0.0);
        self.a.mul_add(z, work_m);
        self.bound_residuals_at(work_m, y)
    }

    /// [`Qp::bound_residuals`] given `az = Az`.
    fn bound_residuals_at(&self, az: &[f64], y: &[f64]) -> (f64, f64, f64) {
        let mut primal: f64 = 0.0;
        let mut dual: f64 = 0.0;
        let mut comp: f64 = 0.0;
        for i in 0..self.m() {
            let az = az[i];
            let (has_l, has_u) = (is_finite_bound(self.l[i]), is_finite_bound(self.u[i]));
            if has_l {
                primal = primal.max(self.l[i] - az);
            }
            if has_u {
                primal = primal.max(az - self.u[i]);
            }
            let yi = y[i];
            if yi > 0.0 {
                if has_u {
                    comp = comp.max(yi * (self.u[i] - az).abs());
                } else {
                    dual = dual.max(yi);
                }
            } else if yi < 0.0 {
                if has_l {
                    comp = comp.max(-yi * (az - self.l[i]).abs());
                } else {
                    dual = dual.max(-yi);
                }
            }
        }
        (primal.max(0.0), dual, comp)
    }

    /// The residuals given `grad = Pz + q` in `work_n` (overwritten with
    /// `Pz + q + Aᵀy`), and `‖Aᵀy‖∞`.
    fn residuals_from_gradient(
        &self,
        z: &[f64],
        y: &[f64],
        work_n: &mut [f64],
        work_m: &mut [f64],
    ) -> (Residuals, f64) {
        let (primal, mut dual, comp) = self.bound_residuals(z, y, work_m);
        let aty = self.a.tr_mul_add_max(y, work_n);
        for w in work_n.iter() {
            dual = dual.max(w.abs());
        }
        let res = Residuals {
            primal,
            dual,
            complementarity: comp,
        };
        (res, aty)
    }
}

fn check_len(what: &'static str, got: usize, expected: usize) -> Result<(), QpError> {
    if got != expected {
        return Err(QpError::DimensionMismatch {
            what,
            expected: format!("length {expected}"),
            got: format!("length {got}"),
        });
    }
    Ok(())
}

fn check_bounds(l: &[f64], u: &[f64]) -> Result<(), QpError> {
    for (row, (&lo, &hi)) in l.iter().zip(u).enumerate() {
        if lo.is_nan() || lo == f64::INFINITY {
            return Err(QpError::NonFinite {
                what: "l",
                index: row,
            });
        }
        if hi.is_nan() || hi == f64::NEG_INFINITY {
            return Err(QpError::NonFinite {
                what: "u",
                index: row,
            });
        }
        if lo >= INFINITE_BOUND {
            return Err(QpError::BoundAtInfinity {
                what: "l",
                row,
                value: lo,
            });
        }
        if hi <= -INFINITE_BOUND {
            return Err(QpError::BoundAtInfinity {
                what: "u",
                row,
                value: hi,
            });
        }
        if lo > hi {
            return Err(QpError::InvertedBounds {
                row,
                lower: lo,
                upper: hi,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The tiny QP of formats.md: optimum z = (0.3, 0.7), objective 1.88.
    pub(crate) fn tiny() -> Qp {
        let p =
            CscMatrix::from_triplets("P", 2, 2, &[0, 0, 1], &[0, 1, 1], &[4.0, 1.0, 2.0]).unwrap();
        let a =
            CscMatrix::from_triplets("A", 3, 2, &[0, 0, 1, 2], &[0, 1, 0, 1], &[1.0; 4]).unwrap();
        Qp::new(
            p,
            vec![1.0, 1.0],
            0.0,
            a,
            vec![1.0, 0.0, 0.0],
            vec![1.0, 0.7, 0.7],
        )
        .unwrap()
    }

    #[test]
    fn objective_and_residuals_at_the_known_optimum() {
        let qp = tiny();
        let z = [0.3, 0.7];
        assert!((qp.objective(&z) - 1.88).abs() < 1e-12);
        // KKT: Pz + q = (4·0.3 + 0.7 + 1, 0.3 + 2·0.7 + 1) = (2.9, 2.7);
        // y = (−2.9, 0, 0.2) gives Aᵀy = (−2.9, −2.7).
        let r = qp.residuals(&z, &[-2.9, 0.0, 0.2]);
        assert!(
            r.primal < 1e-15 && r.dual < 1e-12 && r.complementarity < 1e-12,
            "{r:?}"
        );
    }

    #[test]
    fn the_evaluation_from_given_products_is_the_evaluation() {
        // At points inside, on and outside the bounds, with multipliers of
        // both signs (and one pushing on a side that bounds nothing): the
        // evaluation from the products Az, Pz, Aᵀy equals the one that
        // computes them, bit for bit (the same products given).
        let mut qp = tiny();
        qp.set_bounds(&[f64::NEG_INFINITY, 0.0, 0.0], &[1.0, 0.7, f64::INFINITY])
            .unwrap();
        for (z, y) in [
            ([0.3, 0.7], [-2.9, 0.0, 0.2]),
            ([0.1, 1.2], [0.5, -0.3, 0.4]),
            ([-1.0, 0.0], [-0.5, 1.0, -2.0]),
        ] {
            let (mut wn, mut wm) = (vec![0.0; 2], vec![0.0; 3]);
            let (f, res, sizes) = qp.evaluate_parts(&z, &y, &mut wn, &mut wm);
            let mut az = vec![0.0; 3];
            qp.a().mul_add(&z, &mut az);
            let mut pz = vec![0.0; 2];
            qp.p().sym_upper_mul_add(&z, &mut pz);
            let mut aty = vec![0.0; 2];
            qp.a().tr_mul_add_max(&y, &mut aty);
            let mut grad = vec![0.0; 2];
            let (f2, res2, sizes2) = qp.evaluate_products(&z, &y, [&az, &pz, &aty], &mut grad);
            assert_eq!((f, sizes), (f2, sizes2), "{z:?}");
            assert_eq!(
                (res.primal, res.dual, res.complementarity),
                (res2.primal, res2.dual, res2.complementarity),
                "{z:?}"
            );
            assert_eq!(wn, grad, "{z:?}");
        }
    }

    #[test]
    fn invalid_qps_are_rejected() {
        let p = CscMatrix::from_triplets("P", 2, 2, &[1], &[0], &[1.0]).unwrap();
        let a = CscMatrix::zeros(0, 2);
        assert!(matches!(
            Qp::new(p, vec![0.0; 2], 0.0, a.clone(), vec![], vec![]),
            Err(QpError::NotUpperTriangular { row: 1, col: 0 })
        ));
        let p = CscMatrix::zeros(2, 2);
        let a1 = CscMatrix::identity(2);
        assert!(matches!(
            Qp::new(
                p.clone(),
                vec![0.0; 2],
                0.0,
                a1.clone(),
                vec![1.0, 0.0],
                vec![0.0, 0.0]
            ),
            Err(QpError::InvertedBounds { row: 0, .. })
        ));
        assert!(Qp::new(
            p.clone(),
            vec![f64::NAN, 0.0],
            0.0,
            a.clone(),
            vec![],
            vec![]
        )
        .is_err());
        assert!(Qp::new(p.clone(), vec![0.0; 3], 0.0, a, vec![], vec![]).is_err());
        assert!(Qp::new(
            p.clone(),
            vec![0.0; 2],
            0.0,
            a1.clone(),
            vec![f64::INFINITY, 0.0],
            vec![f64::INFINITY, 0.0]
        )
        .is_err());
        // The infinity rule: 1e20 is +∞, refused as a lower bound (and −1e25
        // as an upper one), while 1e20 as an upper bound is merely absent.
        assert!(matches!(
            Qp::new(
                p.clone(),
                vec![0.0; 2],
                0.0,
                a1.clone(),
                vec![1e20, 0.0],
                vec![1e30, 0.0]
            ),
            Err(QpError::BoundAtInfinity {
                what: "l",
                row: 0,
                ..
            })
        ));
        assert!(matches!(
            Qp::new(
                p.clone(),
                vec![0.0; 2],
                0.0,
                a1.clone(),
                vec![0.0, -1e30],
                vec![1.0, -1e25]
            ),
            Err(QpError::BoundAtInfinity {
                what: "u",
                row: 1,
                ..
            })
        ));
        assert!(Qp::new(p, vec![0.0; 2], 0.0, a1, vec![-1e20, 0.0], vec![1e20, 0.0]).is_ok());
    }

    #[test]
    fn residuals_read_huge_bounds_as_absent() {
        // One variable, z ≥ −1e25 (absent) and z ≤ 1e300 (absent): nothing binds.
        let qp = Qp::new(
            CscMatrix::identity(1),
            vec![0.0],
            0.0,
            CscMatrix::identity(1),
            vec![-1e25],
            vec![1e300],
        )
        .unwrap();
        let r = qp.residuals(&[0.0], &[0.5]);
        // y pushes on an absent upper side: a dual residual, not complementarity.
        assert_eq!(r.complementarity, 0.0);
        assert_eq!(r.primal, 0.0);
        assert!((r.dual - 0.5).abs() < 1e-15, "{r:?}");
    }
}
