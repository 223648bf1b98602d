//! The constraint rows of both formulations (input and rate rows, state and
//! output rows, slack rows, terminal-set rows): each row's constant bounds and
//! how they move with the parameters ([`BoundRow`], [`Shift`]), the
//! triplets of A gathered at build ([`Rows`]), the blocks of rows that move
//! with the time step, the bounds of a family ([`FamilyBounds`]), the slack
//! layout of the soft constraints ([`SoftLayout`]), and the per-step
//! refresh of l, u ([`refresh_bounds`]) and shift of a solution
//! ([`shift_blocks`]).

use nalgebra::{DMatrix, DVector};
use qp_backends::Qp;

use super::params::check_len;
use crate::error::MpcError;
use crate::problem::{MpcProblem, SoftWeights};
use crate::terminal_set::InvariantSet;

/// Lower and upper bounds of a family, ±∞ for an absent side.
#[derive(Debug, Clone)]
pub(crate) struct FamilyBounds {
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    /// Rows with at least one finite side.
    pub rows: Vec<usize>,
}

impl FamilyBounds {
    pub fn new(lo: &Option<DVector<f64>>, hi: &Option<DVector<f64>>, len: usize) -> Self {
        let lo: Vec<f64> = lo
            .as_ref()
            .map_or_else(|| vec![f64::NEG_INFINITY; len], |v| v.as_slice().to_vec());
        let hi: Vec<f64> = hi
            .as_ref()
            .map_or_else(|| vec![f64::INFINITY; len], |v| v.as_slice().to_vec());
        let rows = (0..len)
            .filter(|&i| lo[i].is_finite() || hi[i].is_finite())
            .collect();
        Self { lo, hi, rows }
    }
}

/// The state or the output family of bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Family {
    State,
    Output,
}

/// What is added to a row's constant bounds at each refresh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Shift {
    /// Constant bounds.
    None,
    /// `+ u_prev[i]` (rate bound of step 0).
    UPrev(usize),
    /// `+ x̃_k[i]`, x̃ the free response A^k x₀ (sparse dynamics of step 0: `+ (A x₀ + e)_i`).
    PlusFree(usize, usize),
    /// `+ e[i]`, the state offset of the model (sparse dynamics of steps k ≥ 1).
    PlusOffsetX(usize),
    /// `− f[i]`, the output offset of the model (sparse output rows).
    MinusOffsetY(usize),
    /// `− x̃_k[i]` (condensed state rows).
    MinusFree(usize, usize),
    /// `− (C x̃_k)[i]` (condensed output rows).
    MinusFreeOutput(usize, usize),
    /// `− (H_set x̃_N)[i]` (condensed terminal-set rows, H_set of the set).
    MinusFreeTerminal(usize),
    /// `− (H x̃_k)[i]` (pre-stabilized condensed input rows, u_k = H x_k + v_k).
    MinusFreeInput(usize, usize),
    /// `− (H x̃_k − H x̃_{k−1})[i]` (pre-stabilized condensed rate rows, k ≥ 1).
    MinusFreeInputRate(usize, usize),
    /// `+ u_prev[i] − (H x₀)[i]` (pre-stabilized condensed rate row of step 0).
    UPrevMinusFreeInput(usize),
}

/// One constraint row's constant bounds and how they move with the parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BoundRow {
    pub lo: f64,
    pub hi: f64,
    pub shift: Shift,
}

/// Triplets of A, the bound rows and the row blocks, gathered at build.
#[derive(Debug, Default)]
pub(crate) struct Rows {
    pub rows: Vec<usize>,
    pub cols: Vec<usize>,
    pub vals: Vec<f64>,
    pub bounds: Vec<BoundRow>,
    /// The blocks `(offset, rows per step, N)` of rows that move with the
    /// time step, closed so far (see [`Rows::end_block`]).
    pub blocks: Vec<(usize, usize, usize)>,
    /// First row of the open block.
    block_start: usize,
}

impl Rows {
    /// The builder's QP: P, these rows as A over `nz` variables, and the
    /// vectors (q, c, l, u) left at placeholders for the builder's refreshes.
    pub fn assemble(
        &self,
        p_mat: qp_backends::CscMatrix,
        nz: usize,
        name: &str,
    ) -> Result<Qp, MpcError> {
        let nrows = self.bounds.len();
        let a_mat = qp_backends::CscMatrix::from_triplets(
            "A", nrows, nz, &self.rows, &self.cols, &self.vals,
        )?;
        Ok(Qp::new(
            p_mat,
            vec![0.0; nz],
            0.0,
            a_mat,
            vec![f64::NEG_INFINITY; nrows],
            vec![f64::INFINITY; nrows],
        )?
        .with_name(name))
    }

    /// Closes the block of rows pushed since the last call: `horizon` steps
    /// of equally many rows each, step k's rows contiguous and in step
    /// order. An empty block is not recorded.
    pub fn end_block(&mut self, horizon: usize) {
        let added = self.bounds.len() - self.block_start;
        debug_assert!(horizon > 0 && added % horizon == 0, "a block is per step");
        if added > 0 {
            self.blocks
                .push((self.block_start, added / horizon, horizon));
        }
        self.block_start = self.bounds.len();
    }

    /// Appends a row with the given entries (exact zeros dropped).
    pub fn push(&mut self, entries: &[(usize, f64)], lo: f64, hi: f64, shift: Shift) {
        let row = self.bounds.len();
        for &(col, val) in entries {
            if val != 0.0 {
                self.rows.push(row);
                self.cols.push(col);
                self.vals.push(val);
            }
        }
        self.bounds.push(BoundRow { lo, hi, shift });
    }

    /// Rows of the input and rate bounds, k = 0..N−1 (inputs are z[k m + i]):
    /// one block.
    pub fn push_input_rows(
        &mut self,
        horizon: usize,
        m: usize,
        ub: &FamilyBounds,
        dub: &FamilyBounds,
    ) {
        for k in 0..horizon {
            for &i in &ub.rows {
                self.push(&[(k * m + i, 1.0)], ub.lo[i], ub.hi[i], Shift::None);
            }
            for &i in &dub.rows {
                if k == 0 {
                    self.push(&[(i, 1.0)], dub.lo[i], dub.hi[i], Shift::UPrev(i));
                } else {
                    self.push(
                        &[((k - 1) * m + i, -1.0), (k * m + i, 1.0)],
                        dub.lo[i],
                        dub.hi[i],
                        Shift::None,
                    );
                }
            }
        }
        self.end_block(horizon);
    }

    /// Rows of the input and rate bounds of the pre-stabilized condensed
    /// form (one block, the row order of [`Rows::push_input_rows`]): with
    /// u_k = H x_k + v_k and x_k = x̃_k + Σ_{j<k} Â^{k−1−j}B v_j,
    /// `u_k = H x̃_k + v_k + Σ_{j<k} hab[k−1−j] v_j`, `hab[d] = H Â^d B` (m×m);
    /// z holds v (v_k = z[k m..]).
    pub fn push_prestabilized_input_rows(
        &mut self,
        horizon: usize,
        m: usize,
        ub: &FamilyBounds,
        dub: &FamilyBounds,
        hab: &[DMatrix<f64>],
    ) {
        // The coefficients of input row i of step k on v_0..v_k, dense.
        let coeffs = |k: usize, i: usize, out: &mut [f64]| {
            out[..(k + 1) * m].iter_mut().for_each(|v| *v = 0.0);
            for j in 0..k {
                for bc in 0..m {
                    out[j * m + bc] = hab[k - 1 - j][(i, bc)];
                }
            }
            out[k * m + i] = 1.0;
        };
        let mut cur = vec![0.0; horizon * m];
        let mut prev = vec![0.0; horizon * m];
        let mut entries = Vec::new();
        for k in 0..horizon {
            for &i in &ub.rows {
                coeffs(k, i, &mut cur);
                entries.clear();
                entries.extend((0..(k + 1) * m).map(|c| (c, cur[c])));
                self.push(&entries, ub.lo[i], ub.hi[i], Shift::MinusFreeInput(k, i));
            }
            for &i in &dub.rows {
                coeffs(k, i, &mut cur);
                let shift = if k == 0 {
                    Shift::UPrevMinusFreeInput(i)
                } else {
                    coeffs(k - 1, i, &mut prev);
                    for c in 0..k * m {
                        cur[c] -= prev[c];
                    }
                    Shift::MinusFreeInputRate(k, i)
                };
                entries.clear();
                entries.extend((0..(k + 1) * m).map(|c| (c, cur[c])));
                self.push(&entries, dub.lo[i], dub.hi[i], shift);
            }
        }
        self.end_block(horizon);
    }

    /// Rows of the state and output bounds, k = 1..N, hard or soft (one
    /// block), then the rows s ≥ 0 (one block). `expr(family, k, i, out)`
    /// writes the entries of row i of x_k or y_k into `out`; `shift(family,
    /// k, i)` says how its bounds move.
    pub fn push_state_output_rows(
        &mut self,
        soft: &SoftLayout,
        xb: &FamilyBounds,
        yb: &FamilyBounds,
        horizon: usize,
        mut expr: impl FnMut(Family, usize, usize, &mut Vec<(usize, f64)>),
        shift: impl Fn(Family, usize, usize) -> Shift,
    ) {
        let mut entries = Vec::new();
        for k in 1..=horizon {
            let mut slack = soft.first_col(k);
            for (family, fb, is_soft) in [
                (Family::State, xb, soft.x.is_some()),
                (Family::Output, yb, soft.y.is_some()),
            ] {
                for &i in &fb.rows {
                    entries.clear();
                    expr(family, k, i, &mut entries);
                    let sh = shift(family, k, i);
                    if is_soft {
                        let n0 = entries.len();
                        if fb.lo[i].is_finite() {
                            entries.push((slack, 1.0));
                            self.push(&entries, fb.lo[i], f64::INFINITY, sh);
                            entries.truncate(n0);
                        }
                        if fb.hi[i].is_finite() {
                            entries.push((slack, -1.0));
                            self.push(&entries, f64::NEG_INFINITY, fb.hi[i], sh);
                        }
                        slack += 1;
                    } else {
                        self.push(&entries, fb.lo[i], fb.hi[i], sh);
                    }
                }
            }
        }
        self.end_block(horizon);
        for j in 0..soft.total() {
            self.push(&[(soft.offset + j, 1.0)], 0.0, f64::INFINITY, Shift::None);
        }
        self.end_block(horizon);
    }

    /// Rows of the terminal set `H x_N ≤ h` (one block of one step, so that
    /// a warm start keeps their multipliers): `expr(H, i, out)` writes the
    /// entries of row i of H x_N into `out`, `shift(i)` says how its bound moves.
    pub fn push_terminal_rows(
        &mut self,
        set: Option<&InvariantSet>,
        mut expr: impl FnMut(&DMatrix<f64>, usize, &mut Vec<(usize, f64)>),
        shift: impl Fn(usize) -> Shift,
    ) {
        let Some(set) = set else { return };
        let mut entries = Vec::new();
        for i in 0..set.rows() {
            entries.clear();
            expr(&set.matrix, i, &mut entries);
            self.push(&entries, f64::NEG_INFINITY, set.bound[i], shift(i));
        }
        self.end_block(1);
    }
}

/// Where the slacks of the soft constraints live in z, and what they cost.
#[derive(Debug, Clone)]
pub(crate) struct SoftLayout {
    /// Index of the first slack in z.
    pub offset: usize,
    /// Horizon N.
    pub horizon: usize,
    /// Soft state weights and the state rows that get a slack.
    pub x: Option<(SoftWeights, Vec<usize>)>,
    /// Soft output weights and the output rows that get a slack.
    pub y: Option<(SoftWeights, Vec<usize>)>,
}

impl SoftLayout {
    pub fn new(pb: &MpcProblem, offset: usize, xb: &FamilyBounds, yb: &FamilyBounds) -> Self {
        let c = &pb.constraints;
        Self {
            offset,
            horizon: pb.horizon,
            x: c.soft_x.map(|w| (w, xb.rows.clone())),
            y: c.soft_y.map(|w| (w, yb.rows.clone())),
        }
    }

    /// Slacks per step.
    pub fn per_step(&self) -> usize {
        self.x.as_ref().map_or(0, |x| x.1.len()) + self.y.as_ref().map_or(0, |y| y.1.len())
    }

    /// All slacks.
    pub fn total(&self) -> usize {
        self.per_step() * self.horizon
    }

    /// z index of the first slack of step k (1..=N).
    pub fn first_col(&self, k: usize) -> usize {
        self.offset + (k - 1) * self.per_step()
    }

    /// Diagonal P entries (2·l2) and q entries (l1) of the slacks, in z order of one step.
    pub fn weights_per_step(&self) -> Vec<SoftWeights> {
        let mut w = Vec::new();
        if let Some((wx, rows)) = &self.x {
            w.extend(rows.iter().map(|_| *wx));
        }
        if let Some((wy, rows)) = &self.y {
            w.extend(rows.iter().map(|_| *wy));
        }
        w
    }

    /// Fills the slacks of z at their optimal values for states x_0..x_N,
    /// inputs u and the output offset f (y = Cx + Du + f).
    pub fn fill_optimal(
        &self,
        pb_c: &DMatrix<f64>,
        pb_d: &DMatrix<f64>,
        offset_y: &[f64],
        xb: &FamilyBounds,
        yb: &FamilyBounds,
        x: &[DVector<f64>],
        u: &[DVector<f64>],
        z: &mut [f64],
    ) {
        let opt = |v: f64, lo: f64, hi: f64| (lo - v).max(v - hi).max(0.0);
        for k in 1..=self.horizon {
            let mut col = self.first_col(k);
            if let Some((_, rows)) = &self.x {
                for &i in rows {
                    z[col] = opt(x[k][i], xb.lo[i], xb.hi[i]);
                    col += 1;
                }
            }
            if let Some((_, rows)) = &self.y {
                let mut y = pb_c * &x[k];
                if k < self.horizon && pb_d.nrows() == y.len() {
                    y += pb_d * &u[k];
                }
                for (yi, fi) in y.iter_mut().zip(offset_y) {
                    *yi += fi;
                }
                for &i in rows {
                    z[col] = opt(y[i], yb.lo[i], yb.hi[i]);
                    col += 1;
                }
            }
        }
    }
}

/// The free responses the bounds move with: x̃_k at `x[k n..]` (the model
/// offset e included), the output part of the condensed output rows at
/// `y[k p..]` (f included), H x̃_k at `u[k m..]` (pre-stabilized condensed
/// form only; empty otherwise), H_set x̃_N at `t` (the condensed terminal-set
/// rows), and the model offsets e and f themselves (the sparse rows).
#[derive(Debug, Clone, Copy)]
pub(crate) struct FreeResponse<'a> {
    pub x: &'a [f64],
    pub n: usize,
    pub y: &'a [f64],
    pub p: usize,
    pub u: &'a [f64],
    pub m: usize,
    pub t: &'a [f64],
    pub e: &'a [f64],
    pub f: &'a [f64],
}

/// Recomputes l and u from the constant bounds of each row, u_prev and the
/// free responses.
pub(crate) fn refresh_bounds(
    rows: &[BoundRow],
    u_prev: &[f64],
    free: FreeResponse<'_>,
    l: &mut [f64],
    u: &mut [f64],
) {
    let FreeResponse {
        x,
        n,
        y,
        p,
        u: fu,
        m,
        t,
        e,
        f,
    } = free;
    for (row, b) in rows.iter().enumerate() {
        let v = match b.shift {
            Shift::None => 0.0,
            Shift::UPrev(i) => u_prev[i],
            Shift::PlusFree(k, i) => x[k * n + i],
            Shift::PlusOffsetX(i) => e[i],
            Shift::MinusOffsetY(i) => -f[i],
            Shift::MinusFree(k, i) => -x[k * n + i],
            Shift::MinusFreeOutput(k, i) => -y[k * p + i],
            Shift::MinusFreeTerminal(i) => -t[i],
            Shift::MinusFreeInput(k, i) => -fu[k * m + i],
            Shift::MinusFreeInputRate(k, i) => -(fu[k * m + i] - fu[(k - 1) * m + i]),
            Shift::UPrevMinusFreeInput(i) => u_prev[i] - fu[i],
        };
        l[row] = b.lo + v;
        u[row] = b.hi + v;
    }
}

/// Moves each block of z one step earlier, the last block repeated:
/// `blocks` lists (offset, size, count).
pub(crate) fn shift_blocks(
    z: &[f64],
    out: &mut [f64],
    blocks: &[(usize, usize, usize)],
) -> Result<(), MpcError> {
    check_len("shift output", out.len(), z.len())?;
    for &(off, size, count) in blocks {
        for k in 0..count {
            let src = off + (k + 1).min(count - 1) * size;
            let dst = off + k * size;
            out[dst..dst + size].copy_from_slice(&z[src..src + size]);
        }
    }
    Ok(())
}
