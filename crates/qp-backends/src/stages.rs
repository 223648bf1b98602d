//! The stage structure of a QP: which variables and rows form a chain of
//! stages, so that a structure-exploiting backend can solve it stage by stage.
//!
//! A *staged* QP has its variables split into stages `k = 0..K−1`; stage `k`
//! holds **state** variables `x_k` and **input** variables `v_k` (everything
//! else the stage decides: controls, slacks). Its rows are
//!
//! * the **dynamics** of stage k (k < K−1), one row per state of stage k+1:
//!   row j reads `x_{k+1,j} + (terms in x_k, v_k) = b_j`, with coefficient
//!   exactly 1 on `x_{k+1,j}` and no other stage-(k+1) variable; every
//!   dynamics row must be an equality (`l = u`, checked by the backends that
//!   use the structure);
//! * the **constraint rows** of stage k: they touch stage k's variables and,
//!   possibly, the *inputs* of stage k−1 (a rate constraint `u_k − u_{k−1}`).
//!
//! and P couples only variables of one stage. Every variable and every row
//! belongs to exactly one stage. [`StageStructure::check`] verifies all of
//! this against a QP's sparsity pattern (and the unit coefficients of the
//! dynamics), and [`crate::Qp::with_stages`] attaches a checked descriptor
//! to the QP. A `qp/1` file carries none; a builder that knows the structure
//! (the sparse MPC formulation) fills it.
//!
//! ```
//! use qp_backends::stages::{Stage, StageStructure};
//! use qp_backends::{CscMatrix, Qp};
//!
//! // Two stages: v₀ (z₀) drives x₁ (z₁) by x₁ − 0.5 v₀ = 1; bounds on v₀ and x₁.
//! let p = CscMatrix::identity(2);
//! let a = CscMatrix::from_triplets("A", 3, 2, &[0, 0, 1, 2], &[0, 1, 0, 1], &[-0.5, 1.0, 1.0, 1.0])?;
//! let qp = Qp::new(p, vec![0.0; 2], 0.0, a, vec![1.0, -1.0, -2.0], vec![1.0, 1.0, 2.0])?;
//! let stages = StageStructure::new(vec![
//!     Stage { state: vec![], inputs: vec![0], dynamics: vec![0], rows: vec![1] },
//!     Stage { state: vec![1], inputs: vec![], dynamics: vec![], rows: vec![2] },
//! ])?;
//! let qp = qp.with_stages(stages)?;
//! assert_eq!(qp.stages().map(|s| s.len()), Some(2));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::error::QpError;
use crate::qp::Qp;

/// One stage: its variables and its rows (indices into z and into the rows of A).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Stage {
    /// The state variables x_k, in the order of the previous stage's
    /// dynamics rows (empty for a first stage whose state is fixed data).
    pub state: Vec<usize>,
    /// The input variables v_k (controls, slacks): decided in this stage,
    /// not propagated to the next.
    pub inputs: Vec<usize>,
    /// The dynamics rows linking this stage to the next: row j defines state
    /// j of the next stage. Empty for the last stage.
    pub dynamics: Vec<usize>,
    /// The stage's constraint rows.
    pub rows: Vec<usize>,
}

/// A chain of stages describing a QP (see the [module docs](self)).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StageStructure {
    stages: Vec<Stage>,
}

/// Where a variable sits: its stage and its place in that stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum VarSlot {
    /// Position in the stage's `state`.
    State(usize, usize),
    /// Position in the stage's `inputs`.
    Input(usize, usize),
}

impl VarSlot {
    /// The stage.
    pub fn stage(self) -> usize {
        match self {
            VarSlot::State(k, _) | VarSlot::Input(k, _) => k,
        }
    }
}

/// Where a row sits: its stage and its role.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum RowSlot {
    /// Dynamics row j of stage k (it defines state j of stage k + 1).
    Dynamics(usize, usize),
    /// A constraint row of stage k.
    Constraint(usize),
}

/// The stage of every variable and row of a QP, as a checked descriptor assigns them.
#[derive(Debug, Clone)]
pub(crate) struct Ownership {
    pub var: Vec<VarSlot>,
    pub row: Vec<RowSlot>,
}

fn err(reason: String) -> QpError {
    QpError::Stages { reason }
}

impl StageStructure {
    /// A descriptor from its stages; checks what can be checked without the
    /// QP: at least one stage, the last stage without dynamics rows, and the
    /// dynamics of stage k defining exactly the states of stage k + 1.
    pub fn new(stages: Vec<Stage>) -> Result<Self, QpError> {
        let Some(last) = stages.last() else {
            return Err(err("at least one stage is needed".into()));
        };
        if !last.dynamics.is_empty() {
            return Err(err(format!(
                "the last stage ({}) has {} dynamics rows but no next stage",
                stages.len() - 1,
                last.dynamics.len()
            )));
        }
        for k in 0..stages.len() - 1 {
            let (d, nx) = (stages[k].dynamics.len(), stages[k + 1].state.len());
            if d != nx {
                return Err(err(format!(
                    "stage {k} has {d} dynamics rows but stage {} has {nx} states",
                    k + 1
                )));
            }
        }
        Ok(Self { stages })
    }

    /// The stages, first to last.
    pub fn stages(&self) -> &[Stage] {
        &self.stages
    }

    /// Number of stages K.
    pub fn len(&self) -> usize {
        self.stages.len()
    }

    /// Always false: a descriptor has at least one stage.
    pub fn is_empty(&self) -> bool {
        self.stages.is_empty()
    }

    /// Checks the descriptor against `qp`: every variable and row in exactly
    /// one stage, each row of A touching only what its stage may touch (see
    /// the [module docs](self)), the dynamics' unit coefficients on the next
    /// states, and P within stages. The error names the offending variable,
    /// row or entry.
    pub fn check(&self, qp: &Qp) -> Result<(), QpError> {
        self.ownership(qp).map(|_| ())
    }

    /// [`StageStructure::check`], returning the stage of every variable and row.
    pub(crate) fn ownership(&self, qp: &Qp) -> Result<Ownership, QpError> {
        let (n, m) = (qp.n(), qp.m());
        let mut var: Vec<Option<VarSlot>> = vec![None; n];
        let mut row: Vec<Option<RowSlot>> = vec![None; m];
        for (k, st) in self.stages.iter().enumerate() {
            let vars = st
                .state
                .iter()
                .enumerate()
                .map(|(p, &j)| (j, VarSlot::State(k, p)))
                .chain(
                    st.inputs
                        .iter()
                        .enumerate()
                        .map(|(p, &j)| (j, VarSlot::Input(k, p))),
                );
            for (j, slot) in vars {
                if j >= n {
                    return Err(err(format!(
                        "stage {k}: variable {j} is out of range (the QP has {n})"
                    )));
                }
                if let Some(prev) = var[j] {
                    return Err(err(format!(
                        "variable {j} is listed in stage {} and in stage {k}",
                        prev.stage()
                    )));
                }
                var[j] = Some(slot);
            }
            let rows = st
                .dynamics
                .iter()
                .enumerate()
                .map(|(p, &i)| (i, RowSlot::Dynamics(k, p)))
                .chain(st.rows.iter().map(|&i| (i, RowSlot::Constraint(k))));
            for (i, slot) in rows {
                if i >= m {
                    return Err(err(format!(
                        "stage {k}: row {i} is out of range (the QP has {m})"
                    )));
                }
                if row[i].is_some() {
                    return Err(err(format!("row {i} is listed twice")));
                }
                row[i] = Some(slot);
            }
        }
        let var: Vec<VarSlot> = match var.iter().position(Option::is_none) {
            Some(j) => return Err(err(format!("variable {j} belongs to no stage"))),
            None => var.into_iter().flatten().collect(),
        };
        let row: Vec<RowSlot> = match row.iter().position(Option::is_none) {
            Some(i) => return Err(err(format!("row {i} belongs to no stage"))),
            None => row.into_iter().flatten().collect(),
        };

        // Rows of A: what each may touch, and the unit next-state coefficients.
        let a = qp.a();
        let mut next_state_seen = vec![false; m];
        for j in 0..n {
            for idx in a.colptr[j]..a.colptr[j + 1] {
                let (i, v) = (a.rowval[idx], a.nzval[idx]);
                match (row[i], var[j]) {
                    (RowSlot::Dynamics(k, _), s) if s.stage() == k => {}
                    (RowSlot::Dynamics(k, p), VarSlot::State(s, q)) if s == k + 1 => {
                        if q != p {
                            return Err(err(format!(
                                "row {i} (dynamics {p} of stage {k}) touches state {q} (variable {j}) of stage {s}; it may touch only state {p} of the next stage"
                            )));
                        }
                        if v != 1.0 {
                            return Err(err(format!(
                                "row {i} (dynamics {p} of stage {k}) has coefficient {v} on the next state (variable {j}); it must be 1"
                            )));
                        }
                        next_state_seen[i] = true;
                    }
                    (RowSlot::Dynamics(k, p), s) => {
                        return Err(err(format!(
                            "row {i} (dynamics {p} of stage {k}) touches variable {j} of stage {}; only stage {k}'s variables and state {p} of stage {} may appear",
                            s.stage(),
                            k + 1
                        )))
                    }
                    (RowSlot::Constraint(k), s) if s.stage() == k => {}
                    (RowSlot::Constraint(k), VarSlot::Input(s, _)) if s + 1 == k => {}
                    (RowSlot::Constraint(k), s) => {
                        let allowed = if k == 0 {
                            "only stage 0's variables may appear".to_string()
                        } else {
                            format!(
                                "only stage {k}'s variables and the inputs of stage {} may appear",
                                k - 1
                            )
                        };
                        return Err(err(format!(
                            "row {i} (a constraint of stage {k}) touches variable {j} of stage {}; {allowed}",
                            s.stage()
                        )));
                    }
                }
            }
        }
        for (i, slot) in row.iter().enumerate() {
            if let RowSlot::Dynamics(k, p) = *slot {
                if !next_state_seen[i] {
                    return Err(err(format!(
                        "row {i} (dynamics {p} of stage {k}) has no entry on state {p} of stage {}",
                        k + 1
                    )));
                }
            }
        }

        // P: within stages only.
        let p = qp.p();
        for j in 0..n {
            for idx in p.colptr[j]..p.colptr[j + 1] {
                let i = p.rowval[idx];
                let (si, sj) = (var[i].stage(), var[j].stage());
                if si != sj {
                    return Err(err(format!(
                        "P couples variable {i} (stage {si}) and variable {j} (stage {sj}); P must not couple stages"
                    )));
                }
            }
        }
        Ok(Ownership { var, row })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::csc::CscMatrix;

    /// A 3-stage chain: v₀ → x₁ (with input v₁) → x₂, a rate row on v₁ − v₀.
    fn chain() -> (Qp, Vec<Stage>) {
        // z = [v0, x1, v1, x2]
        // rows: 0: x1 − v0 = 0; 1: x2 − x1 − v1 = 0; 2: v1 − v0 ∈ [−1, 1]; 3: x2 ∈ [−5, 5]
        let p = CscMatrix::identity(4);
        let a = CscMatrix::from_triplets(
            "A",
            4,
            4,
            &[0, 0, 1, 1, 1, 2, 2, 3],
            &[0, 1, 1, 2, 3, 0, 2, 3],
            &[-1.0, 1.0, -1.0, -1.0, 1.0, -1.0, 1.0, 1.0],
        )
        .unwrap();
        let qp = Qp::new(
            p,
            vec![0.0; 4],
            0.0,
            a,
            vec![0.0, 0.0, -1.0, -5.0],
            vec![0.0, 0.0, 1.0, 5.0],
        )
        .unwrap();
        let stages = vec![
            Stage {
                state: vec![],
                inputs: vec![0],
                dynamics: vec![0],
                rows: vec![],
            },
            Stage {
                state: vec![1],
                inputs: vec![2],
                dynamics: vec![1],
                rows: vec![2],
            },
            Stage {
                state: vec![3],
                inputs: vec![],
                dynamics: vec![],
                rows: vec![3],
            },
        ];
        (qp, stages)
    }

    #[test]
    fn a_matching_descriptor_is_accepted() {
        let (qp, stages) = chain();
        let s = StageStructure::new(stages).unwrap();
        s.check(&qp).unwrap();
        assert!(qp.with_stages(s).unwrap().stages().is_some());
    }

    fn reason(qp: &Qp, stages: Vec<Stage>) -> String {
        match StageStructure::new(stages).and_then(|s| s.check(qp)) {
            Err(QpError::Stages { reason }) => reason,
            other => panic!("expected a stage error, got {other:?}"),
        }
    }

    #[test]
    fn mismatches_are_refused_with_a_reason() {
        let (qp, stages) = chain();
        // A row touching two unrelated stages: the rate row 2 moved to stage 2.
        let mut s = stages.clone();
        s[1].rows.clear();
        s[2].rows.push(2);
        let r = reason(&qp, s);
        assert!(r.contains("row 2") && r.contains("stage 0"), "{r}");
        // A variable in no stage.
        let mut s = stages.clone();
        s[1].inputs.clear();
        assert!(reason(&qp, s).contains("variable 2 belongs to no stage"));
        // A row in no stage.
        let mut s = stages.clone();
        s[2].rows.clear();
        assert!(reason(&qp, s).contains("row 3 belongs to no stage"));
        // Dynamics count against the next states.
        let mut s = stages.clone();
        s[1].dynamics.clear();
        s[1].rows.push(1);
        assert!(reason(&qp, s).contains("0 dynamics rows"));
        // The last stage with dynamics.
        let mut s = stages.clone();
        s[2].dynamics.push(3);
        s[2].rows.clear();
        assert!(reason(&qp, s).contains("no next stage"));
        // A variable listed twice.
        let mut s = stages.clone();
        s[2].inputs.push(2);
        assert!(reason(&qp, s).contains("variable 2 is listed in stage 1 and in stage 2"));
    }

    #[test]
    fn coupling_through_p_or_a_non_unit_next_state_is_refused() {
        let (qp, stages) = chain();
        let p = CscMatrix::from_triplets("P", 4, 4, &[0, 1, 2, 3, 0], &[0, 1, 2, 3, 3], &[1.0; 5])
            .unwrap();
        let coupled = Qp::new(
            p,
            qp.q().to_vec(),
            0.0,
            qp.a().clone(),
            qp.l().to_vec(),
            qp.u().to_vec(),
        )
        .unwrap();
        let r = reason(&coupled, stages.clone());
        assert!(
            r.contains("P couples variable 0 (stage 0) and variable 3 (stage 2)"),
            "{r}"
        );
        let mut scaled = qp.clone();
        // x1's coefficient in row 0: the first stored value of column 1.
        scaled.a_values_mut()[2] = 2.0;
        let r = reason(&scaled, stages);
        assert!(
            r.contains("coefficient 2") && r.contains("must be 1"),
            "{r}"
        );
    }
}
