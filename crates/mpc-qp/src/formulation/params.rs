//! The per-step parameters of a formulation (x₀, u_prev, r_0..r_N,
//! ū_0..ū_{N−1}, the model offsets e and f), stored flat in buffers made at
//! build, with their setters and the checks of every runtime argument
//! (length, finiteness, step index).

use nalgebra::DVector;

use crate::error::MpcError;
use crate::problem::{MpcProblem, Tracking};

/// An error when `got` differs from `expected`.
pub(crate) fn check_len(what: &'static str, got: usize, expected: usize) -> Result<(), MpcError> {
    if got != expected {
        return Err(MpcError::DimensionMismatch {
            what,
            expected,
            got,
        });
    }
    Ok(())
}

/// An error when `v` is not of length `len` or holds a non-finite entry.
pub(crate) fn check_vec(what: &'static str, v: &[f64], len: usize) -> Result<(), MpcError> {
    check_len(what, v.len(), len)?;
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(MpcError::NonFinite { what, index }),
        None => Ok(()),
    }
}

/// Checks a list of N inputs of length m.
pub(crate) fn check_inputs(u: &[DVector<f64>], horizon: usize, m: usize) -> Result<(), MpcError> {
    check_len("inputs", u.len(), horizon)?;
    for uk in u {
        check_vec("inputs", uk.as_slice(), m)?;
    }
    Ok(())
}

/// The per-step parameters, stored flat in buffers made at build.
#[derive(Debug, Clone)]
pub(crate) struct Params {
    pub n: usize,
    pub m: usize,
    pub rl: usize,
    pub horizon: usize,
    pub x0: Vec<f64>,
    pub u_prev: Vec<f64>,
    /// r_0..r_N, each of length rl.
    pub refs: Vec<f64>,
    /// ū_0..ū_{N−1}, each of length m.
    pub urefs: Vec<f64>,
    /// e of the prediction model x⁺ = Ax + Bu + e (length n; zero at build).
    pub offset_x: Vec<f64>,
    /// f of the prediction model y = Cx + Du + f (length p; zero at build).
    pub offset_y: Vec<f64>,
    /// Output tracking: the cost compares y = Cx + Du + f with r_k, i.e.
    /// Cx + Du with r_k − f.
    output_tracking: bool,
    /// The references the cost sees: r_k − f for output tracking, r_k for state tracking.
    cost_refs: Vec<f64>,
    /// Scratch of the window setters (length of `refs`, of `urefs`).
    refs_scratch: Vec<f64>,
    urefs_scratch: Vec<f64>,
}

impl Params {
    pub fn new(pb: &MpcProblem) -> Self {
        let (n, m, rl, nh) = (pb.n(), pb.m(), pb.reference_len(), pb.horizon);
        let mut refs = Vec::with_capacity((nh + 1) * rl);
        for k in 0..=nh {
            refs.extend(pb.reference_at(k).iter());
        }
        let mut urefs = Vec::with_capacity(nh * m);
        for k in 0..nh {
            urefs.extend(pb.u_reference_at(k).iter());
        }
        Self {
            n,
            m,
            rl,
            horizon: nh,
            x0: pb.x0.as_slice().to_vec(),
            u_prev: pb.u_prev.as_slice().to_vec(),
            refs_scratch: refs.clone(),
            urefs_scratch: urefs.clone(),
            cost_refs: refs.clone(),
            refs,
            urefs,
            offset_x: vec![0.0; n],
            offset_y: vec![0.0; pb.p()],
            output_tracking: pb.track == Tracking::Output,
        }
    }

    /// r_k as the cost compares it with Cx + Du (output tracking: r_k − f)
    /// or with x (state tracking: r_k).
    pub fn r(&self, k: usize) -> &[f64] {
        &self.cost_refs[k * self.rl..(k + 1) * self.rl]
    }

    /// r_k as set.
    fn r_set(&self, k: usize) -> &[f64] {
        &self.refs[k * self.rl..(k + 1) * self.rl]
    }

    /// Recomputes the references the cost sees from r and f.
    fn sync_cost_refs(&mut self) {
        let rl = self.rl;
        for k in 0..=self.horizon {
            for i in 0..rl {
                let r = self.refs[k * rl + i];
                self.cost_refs[k * rl + i] = if self.output_tracking {
                    r - self.offset_y[i]
                } else {
                    r
                };
            }
        }
    }

    pub fn set_offsets(&mut self, e: &[f64], f: &[f64]) -> Result<(), MpcError> {
        check_vec("offset_x", e, self.n)?;
        check_vec("offset_y", f, self.offset_y.len())?;
        self.offset_x.copy_from_slice(e);
        self.offset_y.copy_from_slice(f);
        self.sync_cost_refs();
        Ok(())
    }

    pub fn ub(&self, k: usize) -> &[f64] {
        &self.urefs[k * self.m..(k + 1) * self.m]
    }

    pub fn reference(&self, k: usize) -> Option<&[f64]> {
        (k <= self.horizon).then(|| self.r_set(k))
    }

    pub fn u_reference(&self, k: usize) -> Option<&[f64]> {
        (k < self.horizon).then(|| self.ub(k))
    }

    pub fn set_x0(&mut self, x0: &[f64]) -> Result<(), MpcError> {
        check_vec("x0", x0, self.n)?;
        self.x0.copy_from_slice(x0);
        Ok(())
    }

    pub fn set_u_prev(&mut self, u: &[f64]) -> Result<(), MpcError> {
        check_vec("u_prev", u, self.m)?;
        self.u_prev.copy_from_slice(u);
        Ok(())
    }

    pub fn set_reference(&mut self, k: usize, r: &[f64]) -> Result<(), MpcError> {
        if k > self.horizon {
            return Err(MpcError::Invalid {
                key: "reference".into(),
                reason: format!("step {k} is past the horizon N = {}", self.horizon),
            });
        }
        check_vec("reference", r, self.rl)?;
        let rl = self.rl;
        self.refs[k * rl..(k + 1) * rl].copy_from_slice(r);
        self.sync_cost_refs();
        Ok(())
    }

    pub fn set_u_reference(&mut self, k: usize, u: &[f64]) -> Result<(), MpcError> {
        if k >= self.horizon {
            return Err(MpcError::Invalid {
                key: "u_reference".into(),
                reason: format!(
                    "step {k} is past the last input step N − 1 = {}",
                    self.horizon - 1
                ),
            });
        }
        check_vec("u_reference", u, self.m)?;
        let m = self.m;
        self.urefs[k * m..(k + 1) * m].copy_from_slice(u);
        Ok(())
    }

    pub fn set_references_with(
        &mut self,
        fill: &mut dyn FnMut(usize, &mut [f64]),
    ) -> Result<(), MpcError> {
        window(
            &mut self.refs,
            &mut self.refs_scratch,
            self.rl,
            "reference",
            fill,
        )?;
        self.sync_cost_refs();
        Ok(())
    }

    pub fn set_u_references_with(
        &mut self,
        fill: &mut dyn FnMut(usize, &mut [f64]),
    ) -> Result<(), MpcError> {
        window(
            &mut self.urefs,
            &mut self.urefs_scratch,
            self.m,
            "u_reference",
            fill,
        )
    }
}

fn window(
    live: &mut Vec<f64>,
    scratch: &mut Vec<f64>,
    len: usize,
    what: &'static str,
    fill: &mut dyn FnMut(usize, &mut [f64]),
) -> Result<(), MpcError> {
    scratch.copy_from_slice(live);
    if len > 0 {
        for (k, chunk) in scratch.chunks_exact_mut(len).enumerate() {
            fill(k, chunk);
        }
    }
    if let Some(index) = scratch.iter().position(|v| !v.is_finite()) {
        return Err(MpcError::NonFinite { what, index });
    }
    std::mem::swap(live, scratch);
    Ok(())
}
