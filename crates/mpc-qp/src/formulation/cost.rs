//! The cost of an MPC problem in LQ form, as both formulations use it.
//!
//! Every stage is written as
//! `xᵀQₓx + 2xᵀSu + uᵀRᵤu + 2qₓᵀx + 2qᵤᵀu + const`:
//!
//! | tracking | Qₓ | S | Rᵤ | qₓ | qᵤ |
//! | --- | --- | --- | --- | --- | --- |
//! | state | Q | 0 | R | −Q r_k | −R ū_k |
//! | output | CᵀQC | CᵀQD | R + DᵀQD | −CᵀQ r_k | −DᵀQ r_k − R ū_k |
//!
//! and the terminal term as `xᵀPₓx + 2pₓᵀx + const`: `Pₓ = P, pₓ = −P r_N`
//! ([`Terminal::State`]); `Pₓ = CᵀPC, pₓ = −CᵀP r_N` ([`Terminal::Output`]);
//! `Pₓ = P, pₓ = −P x̄` with `x̄ = M r_N − M_e e` ([`Terminal::OutputDare`]),
//! where the n×p matrix M and the n×n matrix M_e (blocks of
//! [`MpcProblem::steady_state_pinv`]; M_e matters only with a model offset e,
//! see [`super::MpcFormulation::update_offsets`]) are computed once at build
//! so that changing r_N allocates nothing.
//!
//! With an output offset f (y = Cx + Du + f), the references r_k the cost
//! functions receive are r_k − f (see the builders' use of the parameters).
//!
//! The constants are never expanded: c is evaluated as the stage costs at
//! the point the formulation treats as the origin (see each builder), which
//! avoids cancellation.

use nalgebra::DMatrix;

use super::dense::{mat_tr_vec, mat_vec, quad};
use crate::problem::{output_tracking_weights, symmetrized, MpcProblem, Terminal, Tracking};

/// Which terminal term, with the data the linear term needs.
#[derive(Debug, Clone)]
pub(crate) enum TermKind {
    /// (x_N − r_N)ᵀP(x_N − r_N).
    State,
    /// (C x_N − r_N)ᵀP(C x_N − r_N).
    Output,
    /// (x_N − x̄)ᵀP(x_N − x̄), x̄ = M r_N − M_e e: M (n×p) and M_e (n×n) the
    /// blocks of the steady-state pseudo-inverse ([`MpcProblem::steady_state_pinv`]).
    Dare(DMatrix<f64>, DMatrix<f64>),
}

/// The cost of the problem in LQ form (see the module docs), with scratch
/// buffers so that its linear terms and values are computed without allocating.
#[derive(Debug, Clone)]
pub(crate) struct LqCost {
    pub n: usize,
    pub rl: usize,
    track: Tracking,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    c: DMatrix<f64>,
    d: DMatrix<f64>,
    /// Terminal weight as given (n×n or p×p).
    p_term: DMatrix<f64>,
    term: TermKind,
    /// Stage state weight Qₓ.
    pub qx: DMatrix<f64>,
    /// Cross weight S (n×m).
    pub s: DMatrix<f64>,
    /// Input weight Rᵤ.
    pub ru: DMatrix<f64>,
    /// Terminal state weight Pₓ.
    pub px: DMatrix<f64>,
    /// Scratch of length max(n, p).
    e: Vec<f64>,
    /// Scratch of length max(n, p).
    w: Vec<f64>,
    /// Scratch of length m.
    eu: Vec<f64>,
}

impl LqCost {
    /// The LQ form of `pb` (validated by [`MpcProblem::validate`]).
    pub fn new(pb: &MpcProblem) -> Self {
        let (n, m, p) = (pb.n(), pb.m(), pb.p());
        let c = pb.model.c.clone().unwrap_or_else(|| DMatrix::zeros(0, n));
        let d = pb
            .model
            .d
            .clone()
            .unwrap_or_else(|| DMatrix::zeros(c.nrows(), m));
        let (qx, s, ru) = match pb.track {
            Tracking::State => (pb.q.clone(), DMatrix::zeros(n, m), pb.r.clone()),
            Tracking::Output => output_tracking_weights(&pb.model, &pb.q, &pb.r),
        };
        let (p_term, px, term) = match &pb.terminal {
            Terminal::State { p: pt } => (pt.clone(), pt.clone(), TermKind::State),
            Terminal::Output { p: pt } => {
                let px = symmetrized(&(c.transpose() * pt * &c));
                (pt.clone(), px, TermKind::Output)
            }
            Terminal::OutputDare { p: pt } => {
                let pinv = pb.steady_state_pinv();
                let map = pinv.view((0, n), (n, p)).into_owned();
                let map_e = pinv.view((0, 0), (n, n)).into_owned();
                (pt.clone(), pt.clone(), TermKind::Dare(map, map_e))
            }
        };
        let len = n.max(p).max(1);
        Self {
            n,
            rl: pb.reference_len(),
            track: pb.track,
            q: pb.q.clone(),
            r: pb.r.clone(),
            c,
            d,
            p_term,
            term,
            qx,
            s,
            ru,
            px,
            e: vec![0.0; len],
            w: vec![0.0; len],
            eu: vec![0.0; m],
        }
    }

    /// qx ← qₓ(r), qu ← qᵤ(r, ū) of one stage.
    pub fn stage_linear(&mut self, r: &[f64], ub: &[f64], qx: &mut [f64], qu: &mut [f64]) {
        match self.track {
            Tracking::State => {
                mat_vec(&self.q, r, qx, false);
                qx.iter_mut().for_each(|v| *v = -*v);
                mat_vec(&self.r, ub, qu, false);
                qu.iter_mut().for_each(|v| *v = -*v);
            }
            Tracking::Output => {
                let p = self.rl;
                let w = &mut self.w[..p];
                mat_vec(&self.q, r, w, false);
                mat_tr_vec(&self.c, w, qx, false);
                qx.iter_mut().for_each(|v| *v = -*v);
                mat_tr_vec(&self.d, w, qu, false);
                mat_vec(&self.r, ub, qu, true);
                qu.iter_mut().for_each(|v| *v = -*v);
            }
        }
    }

    /// px ← pₓ(r_N) of the terminal term (`e` the model's state offset, which
    /// moves x̄ of the DARE term).
    pub fn terminal_linear(&mut self, r: &[f64], e: &[f64], px: &mut [f64]) {
        match &self.term {
            TermKind::State => mat_vec(&self.p_term, r, px, false),
            TermKind::Output => {
                let w = &mut self.w[..self.rl];
                mat_vec(&self.p_term, r, w, false);
                mat_tr_vec(&self.c, w, px, false);
            }
            TermKind::Dare(map, map_e) => {
                let w = &mut self.w[..self.n];
                xbar(map, map_e, r, e, w);
                mat_vec(&self.p_term, w, px, false);
            }
        }
        px.iter_mut().for_each(|v| *v = -*v);
    }

    /// The stage cost at state x and input 0: (e)ᵀQ(e) + ūᵀRū, e = x − r or C x − r.
    pub fn stage_value_at_zero_input(&mut self, x: &[f64], r: &[f64], ub: &[f64]) -> f64 {
        let rl = self.rl;
        let e = &mut self.e[..rl];
        match self.track {
            Tracking::State => e.copy_from_slice(x),
            Tracking::Output => mat_vec(&self.c, x, e, false),
        }
        for i in 0..rl {
            e[i] -= r[i];
        }
        quad(&self.q, e) + quad(&self.r, ub)
    }

    /// The stage cost at state x and input u: eᵀQe + (u − ū)ᵀR(u − ū),
    /// e = x − r or C x + D u − r.
    pub fn stage_value(&mut self, x: &[f64], u: &[f64], r: &[f64], ub: &[f64]) -> f64 {
        let rl = self.rl;
        let e = &mut self.e[..rl];
        match self.track {
            Tracking::State => e.copy_from_slice(x),
            Tracking::Output => {
                mat_vec(&self.c, x, e, false);
                mat_vec(&self.d, u, e, true);
            }
        }
        for i in 0..rl {
            e[i] -= r[i];
        }
        for i in 0..self.eu.len() {
            self.eu[i] = u[i] - ub[i];
        }
        quad(&self.q, e) + quad(&self.r, &self.eu)
    }

    /// The terminal term at x_N = x.
    pub fn terminal_value(&mut self, x: &[f64], r: &[f64], e: &[f64]) -> f64 {
        match &self.term {
            TermKind::State => {
                let e = &mut self.e[..self.n];
                for i in 0..self.n {
                    e[i] = x[i] - r[i];
                }
                quad(&self.p_term, e)
            }
            TermKind::Output => {
                let e = &mut self.e[..self.rl];
                mat_vec(&self.c, x, e, false);
                for i in 0..self.rl {
                    e[i] -= r[i];
                }
                quad(&self.p_term, e)
            }
            TermKind::Dare(map, map_e) => {
                let dev = &mut self.e[..self.n];
                xbar(map, map_e, r, e, dev);
                for i in 0..self.n {
                    dev[i] = x[i] - dev[i];
                }
                quad(&self.p_term, dev)
            }
        }
    }
}

/// out ← x̄ = M r − M_e e.
fn xbar(map: &DMatrix<f64>, map_e: &DMatrix<f64>, r: &[f64], e: &[f64], out: &mut [f64]) {
    mat_vec(map, r, out, false);
    for j in 0..map_e.ncols() {
        let ej = e[j];
        if ej != 0.0 {
            for i in 0..out.len() {
                out[i] -= map_e[(i, j)] * ej;
            }
        }
    }
}
