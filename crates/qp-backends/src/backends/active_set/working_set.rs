//! The working set and the LDLᵀ factor of its Gram matrix.
//!
//! The working set W holds constraint rows with a side σ (+1: the upper
//! bound, −1: the lower bound; equalities take σ = +1). With the signed unit
//! rows `nₖ = σₖ m̂ₖ` of the least-distance problem, the Gram matrix
//! `G = N_W N_Wᵀ` is kept as `L D Lᵀ` (L unit lower triangular, D > 0), and
//!
//! * appending a row costs one forward substitution `O(|W|²)` (the new row
//!   of L) — or finds the row linearly dependent on W, when the new pivot
//!   (its squared distance to the span of W) is below the tolerance;
//! * removing row k costs a positive rank-one update of the trailing block
//!   `O((|W| − k)²)` (Gill, Golub, Murray, Saunders 1974, method C1) and a
//!   shift of the storage.
//!
//! The factor is never recomputed from scratch inside a solve. Every buffer
//! is sized at construction for `|W| ≤ n` (rows of W are linearly independent).

use super::kernels::Kernels;

const NONE: usize = usize::MAX;

/// The working set, its dual iterate and the factor of its Gram matrix.
#[derive(Debug, Clone)]
pub(crate) struct WorkingSet {
    cap: usize,
    len: usize,
    /// Constraint row of each member.
    pub row: Vec<usize>,
    /// Side of each member.
    pub sigma: Vec<f64>,
    /// Whether each member is an equality (free-sign multiplier, never removed).
    pub is_eq: Vec<bool>,
    /// The dual iterate λ of each member (normalized rows; ≥ 0 for inequalities).
    pub lam: Vec<f64>,
    /// Strictly lower part of L, row-major `cap × cap`.
    l: Vec<f64>,
    d: Vec<f64>,
    /// Position in W of each constraint row, `NONE` when absent.
    pos: Vec<usize>,
    /// Scratch of the rank-one update.
    work: Vec<f64>,
    kern: Kernels,
}

impl WorkingSet {
    /// An empty working set for rows of dimension `cap` and `m` constraints.
    pub fn new(cap: usize, m: usize) -> Self {
        Self {
            cap,
            len: 0,
            row: vec![0; cap],
            sigma: vec![0.0; cap],
            is_eq: vec![false; cap],
            lam: vec![0.0; cap],
            l: vec![0.0; cap * cap],
            d: vec![0.0; cap],
            pos: vec![NONE; m],
            work: vec![0.0; cap],
            kern: Kernels::new(),
        }
    }

    /// Number of members.
    #[inline]
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether constraint row `i` is a member.
    #[inline]
    pub fn contains(&self, i: usize) -> bool {
        self.pos[i] != NONE
    }

    /// Empties the set.
    pub fn clear(&mut self) {
        for k in 0..self.len {
            self.pos[self.row[k]] = NONE;
        }
        self.len = 0;
    }

    /// Appends row `i` with side `sigma`, multiplier `lam` and Gram column
    /// `g` (`gₖ = nₖ · nᵢ` for the current members) and diagonal `gii`, when
    /// its pivot exceeds `tol`. Returns `false` (and changes nothing) when
    /// the row is linearly dependent on the members; `y` then holds
    /// `L⁻¹g`, from which [`WorkingSet::dependent_coefficients`] recovers
    /// the combination.
    pub fn try_append(
        &mut self,
        i: usize,
        sigma: f64,
        is_eq: bool,
        lam: f64,
        g: &[f64],
        gii: f64,
        tol: f64,
        y: &mut [f64],
    ) -> bool {
        let len = self.len;
        let cap = self.cap;
        let mut dnew = gii;
        for r in 0..len {
            let yr = g[r] - self.kern.dot(&self.l[r * cap..r * cap + r], &y[..r]);
            y[r] = yr;
            dnew -= yr * yr / self.d[r];
        }
        if len == cap || dnew.is_nan() || dnew <= tol {
            return false;
        }
        let row = &mut self.l[len * cap..len * cap + len];
        for r in 0..len {
            row[r] = y[r] / self.d[r];
        }
        self.d[len] = dnew;
        self.row[len] = i;
        self.sigma[len] = sigma;
        self.is_eq[len] = is_eq;
        self.lam[len] = lam;
        self.pos[i] = len;
        self.len += 1;
        true
    }

    /// From `y = L⁻¹g` left by a failed [`WorkingSet::try_append`], the
    /// coefficients `c = G⁻¹g` of the dependent row on the members
    /// (`nᵢ = Σ cₖ nₖ`), into `c`.
    pub fn dependent_coefficients(&self, y: &[f64], c: &mut [f64]) {
        let len = self.len;
        for r in 0..len {
            c[r] = y[r] / self.d[r];
        }
        self.back_substitute(c);
    }

    /// Solves `G x = b` in place (`b` of length |W|).
    pub fn solve(&self, b: &mut [f64]) {
        let len = self.len;
        let cap = self.cap;
        for r in 0..len {
            b[r] -= self.kern.dot(&self.l[r * cap..r * cap + r], &b[..r]);
        }
        for r in 0..len {
            b[r] /= self.d[r];
        }
        self.back_substitute(b);
    }

    /// `x ← L⁻ᵀ x`.
    fn back_substitute(&self, x: &mut [f64]) {
        let cap = self.cap;
        for k in (0..self.len).rev() {
            let xk = x[k];
            if xk != 0.0 {
                self.kern
                    .axpy(-xk, &self.l[k * cap..k * cap + k], &mut x[..k]);
            }
        }
    }

    /// Removes the member at position `k`, updating the factor.
    pub fn remove(&mut self, k: usize) {
        let len = self.len;
        let cap = self.cap;
        debug_assert!(k < len);
        let removed = self.row[k];
        // The column of L below the removed pivot, and its weight.
        let w = &mut self.work;
        for r in k + 1..len {
            w[r] = self.l[r * cap + k];
        }
        let mut alpha = self.d[k];
        for j in k + 1..len {
            let p = w[j];
            if p == 0.0 {
                continue;
            }
            let dj = self.d[j];
            let dnew = dj + alpha * p * p;
            let beta = p * alpha / dnew;
            alpha = dj * alpha / dnew;
            self.d[j] = dnew;
            for r in j + 1..len {
                let lrj = &mut self.l[r * cap + j];
                w[r] -= p * *lrj;
                *lrj += beta * w[r];
            }
        }
        // Drop row k and column k of the storage.
        for r in k + 1..len {
            let (dst, src) = ((r - 1) * cap, r * cap);
            self.l.copy_within(src..src + k, dst);
            self.l.copy_within(src + k + 1..src + r, dst + k);
            self.d[r - 1] = self.d[r];
            self.row[r - 1] = self.row[r];
            self.sigma[r - 1] = self.sigma[r];
            self.is_eq[r - 1] = self.is_eq[r];
            self.lam[r - 1] = self.lam[r];
            self.pos[self.row[r - 1]] = r - 1;
        }
        self.pos[removed] = NONE;
        self.len -= 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dot(a: &[f64], b: &[f64]) -> f64 {
        a.iter().zip(b).map(|(x, y)| x * y).sum()
    }

    /// Dense reference: G = N Nᵀ for rows `rows` of `vecs`.
    fn gram(vecs: &[Vec<f64>], rows: &[usize]) -> Vec<Vec<f64>> {
        rows.iter()
            .map(|&a| rows.iter().map(|&b| dot(&vecs[a], &vecs[b])).collect())
            .collect()
    }

    fn append(ws: &mut WorkingSet, vecs: &[Vec<f64>], i: usize) -> bool {
        let len = ws.len();
        let g: Vec<f64> = (0..len).map(|k| dot(&vecs[ws.row[k]], &vecs[i])).collect();
        let mut y = vec![0.0; ws.cap];
        ws.try_append(
            i,
            1.0,
            false,
            0.0,
            &g,
            dot(&vecs[i], &vecs[i]),
            1e-11,
            &mut y,
        )
    }

    fn check_solve(ws: &WorkingSet, vecs: &[Vec<f64>]) {
        let rows: Vec<usize> = ws.row[..ws.len()].to_vec();
        let g = gram(vecs, &rows);
        let b: Vec<f64> = (0..rows.len()).map(|k| 1.0 + k as f64).collect();
        let mut x = b.clone();
        ws.solve(&mut x);
        for r in 0..rows.len() {
            let gx: f64 = (0..rows.len()).map(|c| g[r][c] * x[c]).sum();
            assert!((gx - b[r]).abs() < 1e-10, "row {r}: {gx} vs {}", b[r]);
        }
    }

    #[test]
    fn append_remove_and_solve_agree_with_the_dense_gram_matrix() {
        let n = 6;
        // A small linear congruential sequence: generic (independent) rows.
        let mut seed = 12345u64;
        let mut next = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let vecs: Vec<Vec<f64>> = (0..9)
            .map(|_| {
                let v: Vec<f64> = (0..n).map(|_| next()).collect();
                let nrm = dot(&v, &v).sqrt();
                v.into_iter().map(|x| x / nrm).collect()
            })
            .collect();
        let mut ws = WorkingSet::new(n, vecs.len());
        for i in 0..5 {
            assert!(append(&mut ws, &vecs, i));
        }
        check_solve(&ws, &vecs);
        ws.remove(1);
        assert!(!ws.contains(1) && ws.contains(2));
        check_solve(&ws, &vecs);
        ws.remove(0);
        ws.remove(ws.len() - 1);
        check_solve(&ws, &vecs);
        assert!(append(&mut ws, &vecs, 7));
        assert!(append(&mut ws, &vecs, 8));
        check_solve(&ws, &vecs);
        assert_eq!(ws.len(), 4);
    }

    #[test]
    fn a_dependent_row_is_refused_with_its_coefficients() {
        let n = 4;
        let mut vecs = vec![
            vec![1.0, 0.0, 0.0, 0.0],
            vec![0.0, 1.0, 0.0, 0.0],
            vec![0.0, 0.0, 1.0, 0.0],
        ];
        let s = 0.5f64.sqrt();
        vecs.push(vec![s, -s, 0.0, 0.0]);
        let mut ws = WorkingSet::new(n, vecs.len());
        for i in 0..3 {
            assert!(append(&mut ws, &vecs, i));
        }
        let g: Vec<f64> = (0..3).map(|k| dot(&vecs[k], &vecs[3])).collect();
        let mut y = vec![0.0; n];
        assert!(!ws.try_append(3, 1.0, false, 0.0, &g, 1.0, 1e-11, &mut y));
        let mut c = vec![0.0; n];
        ws.dependent_coefficients(&y, &mut c);
        assert!((c[0] - s).abs() < 1e-14 && (c[1] + s).abs() < 1e-14 && c[2].abs() < 1e-14);
        assert_eq!(ws.len(), 3);
    }
}
