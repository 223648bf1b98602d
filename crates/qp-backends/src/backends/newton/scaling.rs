//! Ruiz equilibration of the QP data, computed once at setup.
//!
//! The scaled problem is `P̄ = c·D P D`, `q̄ = c·D q`, `Ā = E A D`,
//! `l̄ = E l`, `ū = E u` with positive diagonal `D` (n) and `E` (m) and a
//! cost factor `c > 0`; its solution maps back as `z = D z̄`, `y = E ȳ / c`.
//! `D` and `E` come from a few Ruiz sweeps that bring every column of the
//! KKT matrix `[[P, Aᵀ], [A, 0]]` to unit ∞-norm; `c` brings the larger of
//! the mean column norm of `P̄` and `‖q̄‖∞` to one. The factors are frozen at
//! setup: later data updates are scaled with the same factors.

use crate::csc::CscMatrix;

/// Number of Ruiz sweeps.
const SWEEPS: usize = 15;
/// Column norms are clamped into `[MIN_NORM, MAX_NORM]` before scaling.
const MIN_NORM: f64 = 1e-4;
const MAX_NORM: f64 = 1e4;

/// The frozen scaling factors.
#[derive(Debug, Clone)]
pub(crate) struct Scaling {
    /// Variable scaling D (length n).
    pub d: Vec<f64>,
    /// Constraint scaling E (length m).
    pub e: Vec<f64>,
    /// Cost scaling c.
    pub c: f64,
}

fn clamp_norm(x: f64) -> f64 {
    if x < MIN_NORM {
        1.0
    } else {
        x.min(MAX_NORM)
    }
}

impl Scaling {
    /// The identity scaling.
    pub fn identity(n: usize, m: usize) -> Self {
        Self {
            d: vec![1.0; n],
            e: vec![1.0; m],
            c: 1.0,
        }
    }

    /// Ruiz equilibration of `(P, q, A)`.
    pub fn ruiz(p: &CscMatrix, q: &[f64], a: &CscMatrix) -> Self {
        let (n, m) = (a.ncols, a.nrows);
        let mut s = Self::identity(n, m);
        let mut pv = p.nzval.clone();
        let mut av = a.nzval.clone();
        let mut cn = vec![0.0f64; n];
        let mut rn = vec![0.0f64; m];
        for _ in 0..SWEEPS {
            cn.iter_mut().for_each(|x| *x = 0.0);
            rn.iter_mut().for_each(|x| *x = 0.0);
            for j in 0..n {
                for k in p.colptr[j]..p.colptr[j + 1] {
                    let i = p.rowval[k];
                    let v = pv[k].abs();
                    cn[j] = cn[j].max(v);
                    cn[i] = cn[i].max(v);
                }
                for k in a.colptr[j]..a.colptr[j + 1] {
                    let i = a.rowval[k];
                    let v = av[k].abs();
                    cn[j] = cn[j].max(v);
                    rn[i] = rn[i].max(v);
                }
            }
            let mut done = true;
            for x in cn.iter_mut().chain(rn.iter_mut()) {
                if (*x - 1.0).abs() > 1e-3 && *x >= MIN_NORM {
                    done = false;
                }
                *x = 1.0 / clamp_norm(*x).sqrt();
            }
            if done {
                break;
            }
            for j in 0..n {
                for k in p.colptr[j]..p.colptr[j + 1] {
                    pv[k] *= cn[p.rowval[k]] * cn[j];
                }
                for k in a.colptr[j]..a.colptr[j + 1] {
                    av[k] *= rn[a.rowval[k]] * cn[j];
                }
            }
            for j in 0..n {
                s.d[j] *= cn[j];
            }
            for i in 0..m {
                s.e[i] *= rn[i];
            }
        }
        // Cost scaling.
        cn.iter_mut().for_each(|x| *x = 0.0);
        for j in 0..n {
            for k in p.colptr[j]..p.colptr[j + 1] {
                let i = p.rowval[k];
                let v = pv[k].abs();
                cn[j] = cn[j].max(v);
                cn[i] = cn[i].max(v);
            }
        }
        let mean_p = if n > 0 {
            cn.iter().sum::<f64>() / n as f64
        } else {
            0.0
        };
        let q_norm = q
            .iter()
            .zip(&s.d)
            .fold(0.0f64, |acc, (qi, di)| acc.max((qi * di).abs()));
        let scale = mean_p.max(q_norm);
        s.c = if scale < MIN_NORM {
            1.0
        } else {
            1.0 / scale.min(MAX_NORM)
        };
        s
    }

    /// Writes the scaled values of P (same pattern as `p`) into `out`.
    pub fn scale_p(&self, p: &CscMatrix, values: &[f64], out: &mut [f64]) {
        for j in 0..p.ncols {
            for k in p.colptr[j]..p.colptr[j + 1] {
                out[k] = self.c * self.d[p.rowval[k]] * self.d[j] * values[k];
            }
        }
    }

    /// Writes the scaled values of A (same pattern as `a`) into `out`.
    pub fn scale_a(&self, a: &CscMatrix, values: &[f64], out: &mut [f64]) {
        for j in 0..a.ncols {
            for k in a.colptr[j]..a.colptr[j + 1] {
                out[k] = self.e[a.rowval[k]] * self.d[j] * values[k];
            }
        }
    }

    /// Writes `c·D q` into `out`.
    pub fn scale_q(&self, q: &[f64], out: &mut [f64]) {
        for j in 0..q.len() {
            out[j] = self.c * self.d[j] * q[j];
        }
    }

    /// Writes `E l`, `E u` into `lo`, `hi` (infinite sides stay infinite).
    pub fn scale_bounds(&self, l: &[f64], u: &[f64], lo: &mut [f64], hi: &mut [f64]) {
        for i in 0..l.len() {
            lo[i] = self.e[i] * l[i];
            hi[i] = self.e[i] * u[i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ruiz_brings_column_norms_near_one() {
        let p = CscMatrix::from_triplets("P", 2, 2, &[0, 1], &[0, 1], &[1e4, 1e-2]).unwrap();
        let a = CscMatrix::from_triplets("A", 1, 2, &[0, 0], &[0, 1], &[1e3, 1.0]).unwrap();
        let s = Scaling::ruiz(&p, &[1.0, 1.0], &a);
        let mut pv = [0.0; 2];
        let mut av = [0.0; 2];
        s.scale_p(&p, &p.nzval, &mut pv);
        s.scale_a(&a, &a.nzval, &mut av);
        for v in pv {
            assert!(v / s.c <= 1.0 + 1e-2, "{pv:?}");
        }
        let col0 = (pv[0] / s.c).max(av[0]);
        assert!((col0 - 1.0).abs() < 1e-2, "{col0}");
        assert!(s.d.iter().chain(&s.e).all(|x| *x > 0.0 && x.is_finite()));
    }
}
