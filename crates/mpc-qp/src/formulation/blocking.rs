//! Move blocking: the input held constant within blocks of steps, so that
//! both formulations carry one input vector w_b per block instead of one
//! per step.
//!
//! With blocks of lengths b₁, …, b_k (Σ b_i = N; `move_blocking` of the
//! problem, or N blocks of one step without it), step j belongs to block
//! β(j) and u_j = w_{β(j)}. z starts with w_0..w_{k−1} (k·m entries) where it
//! held u_0..u_{N−1}; the cost is still summed over all N steps (a block's
//! terms add up), the dynamics and every row in u read w_{β(j)} for u_j,
//! the rate bounds apply between consecutive blocks (the first against
//! u_prev) and inside a block the change is zero. With blocks of one step
//! every formula reduces to the unblocked one, term for term.

use nalgebra::DVector;

use crate::error::MpcError;
use crate::problem::MpcProblem;

/// The block layout of the inputs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Blocking {
    /// m.
    m: usize,
    /// β(j), j = 0..N−1.
    of_step: Vec<usize>,
    /// The first step of each block.
    starts: Vec<usize>,
}

impl Blocking {
    /// The layout of `pb` (its `move_blocking`, validated, or one step per block).
    pub fn new(pb: &MpcProblem) -> Self {
        let nh = pb.horizon;
        let lens: Vec<usize> = match &pb.move_blocking {
            Some(b) if b.iter().sum::<usize>() == nh && b.iter().all(|&l| l > 0) => b.clone(),
            _ => vec![1; nh],
        };
        let mut of_step = Vec::with_capacity(nh);
        let mut starts = Vec::with_capacity(lens.len());
        for (b, &len) in lens.iter().enumerate() {
            starts.push(of_step.len());
            of_step.extend(std::iter::repeat_n(b, len));
        }
        Self {
            m: pb.m(),
            of_step,
            starts,
        }
    }

    /// Number of blocks k.
    pub fn count(&self) -> usize {
        self.starts.len()
    }

    /// Whether every block is one step (the unblocked layout).
    pub fn is_identity(&self) -> bool {
        self.count() == self.of_step.len()
    }

    /// The z column of input entry i of step j: β(j)·m + i.
    pub fn col(&self, step: usize, i: usize) -> usize {
        self.of_step[step] * self.m + i
    }

    /// u_0..u_{N−1} (N·m, flat) of w (the first k·m entries of `w`).
    pub fn expand(&self, w: &[f64], out: &mut [f64]) {
        let m = self.m;
        for (j, &b) in self.of_step.iter().enumerate() {
            out[j * m..(j + 1) * m].copy_from_slice(&w[b * m..(b + 1) * m]);
        }
    }

    /// out_b = Σ_{j in block b} per_step_j (k·m from N·m), in step order.
    pub fn sum_into_blocks(&self, per_step: &[f64], out: &mut [f64]) {
        let m = self.m;
        out[..self.count() * m].iter_mut().for_each(|v| *v = 0.0);
        for (j, &b) in self.of_step.iter().enumerate() {
            for i in 0..m {
                out[b * m + i] += per_step[j * m + i];
            }
        }
    }

    /// The warm start of the inputs: the expanded sequence one step earlier
    /// (the last step repeated), blocked again: w'_b = u_{min(start_b + 1, N−1)}.
    pub fn shift(&self, w: &[f64], out: &mut [f64]) {
        let (m, nh) = (self.m, self.of_step.len());
        for (b, &start) in self.starts.iter().enumerate() {
            let src = self.of_step[(start + 1).min(nh - 1)];
            out[b * m..(b + 1) * m].copy_from_slice(&w[src * m..(src + 1) * m]);
        }
    }

    /// The inputs of one step per block (`u` must be constant within each
    /// block: an error naming `move_blocking` otherwise).
    pub fn check_blocked(&self, u: &[DVector<f64>]) -> Result<(), MpcError> {
        for (j, uj) in u.iter().enumerate() {
            let b = self.of_step[j];
            let first = &u[self.starts[b]];
            if uj != first {
                return Err(MpcError::Invalid {
                    key: "move_blocking".into(),
                    reason: format!(
                        "u_{j} differs from u_{} of the same block {b}: the inputs must be \
                         constant within each block",
                        self.starts[b]
                    ),
                });
            }
        }
        Ok(())
    }
}
