//! Reading `mpc-problem/1` documents (formats.md §1) into a validated
//! [`MpcProblem`] (the reader ends with [`MpcProblem::validate`], the one
//! validator, which problems built in code pass too).
//!
//! Every error names the offending key as a dotted path (`model.B`,
//! `constraints.u_min[1]`, `reference[3]`, `model.A[0][2]`) and, for a
//! shape, the expected shape with its symbols (`"3×1 matrix (n×m)"`).
//! Nothing panics on any input.
//!
//! # The rules, including those formats.md leaves open
//!
//! * **Keys.** An unknown key is an error naming it and listing the accepted
//!   ones, at the top level ([`TOP_KEYS`]) as inside the known objects
//!   (`model`, `cost`, `constraints`, `constraints.soft`, a soft family, a
//!   `{"diag": ...}` matrix): a misspelt `"horizn"` or `constraints.umin`, or
//!   a feature this reader does not know, would otherwise give an answer to
//!   a different problem. `description` (a string) and `meta` (any object)
//!   are free metadata, checked for their type and otherwise ignored. A key
//!   given twice in one object is an error naming it (the text is read by
//!   [`qp_backends::json::parse_document`]).
//! * **Messages.** Every error names the document key, stays on one line
//!   and quotes at most [`qp_backends::json::QUOTE_LIMIT`] characters of any
//!   value or key taken from the document (control characters escaped).
//! * **`null`.** An optional key whose value is `null` counts as absent; a
//!   required key whose value is `null` is missing. Inside a bound vector
//!   `null` means unbounded; anywhere else (matrices, `x0`, references) it is
//!   an error.
//! * **Strings.** `format` is required and must be `"mpc-problem/1"`. An
//!   unknown value of a known string key (`"model.time": "cont"`,
//!   `"cost.track": "outputs"`, `"cost.P": "care"`) is an
//!   [`MpcError::Invalid`] naming the key and listing the accepted values;
//!   a non-string where a string is expected is an [`MpcError::Shape`].
//!   `name` is optional (default `"unnamed"`) and must be a string.
//! * **Numbers.** JSON integers and floats are both accepted everywhere. The
//!   horizon is an integer ≥ 1, written as an integer or as an integral float
//!   (`30.0`). A non-finite number cannot be written in JSON: `1e999` (out of
//!   the range of f64), `NaN` or `Infinity` make the text invalid, and
//!   [`MpcProblem::from_json_str`] names the key where the reader stopped
//!   (`model.A[0][1]`). Every number is checked finite all the same.
//! * **Matrices.** A row-major nested array (non-empty, every row of the same
//!   non-zero length) or `{"diag": [...]}` (non-empty). No dimension may
//!   exceed [`MAX_DIMENSION`].
//! * **Model.** `model.time` is `"discrete"` (default) or `"continuous"`;
//!   `model.sample_time` is required when continuous and, when given with a
//!   discrete model, is checked (> 0) and recorded in
//!   [`Model::sample_time`]. `model.D` needs `model.C`. `model.C` is required
//!   for output tracking and for y bounds.
//! * **Weights.** Q, R and P must be finite and symmetric within
//!   [`SYMMETRY_REL_TOL`]·max|entry| (checked as read; they are stored
//!   symmetrized, (W + Wᵀ)/2, which leaves an exactly symmetric matrix
//!   unchanged). PSD (Q, P) and positive definite (R) are decided once, by
//!   [`MpcProblem::validate`], with the sparse Cholesky test of
//!   [`qp_backends::convexity`] and the relative tolerance [`EIGEN_REL_TOL`]
//!   (λ_min ≥ −τρ·max|W|, resp. > τρ·max|W|, ρ the Gershgorin bound of
//!   W/max|W|): O(n²) for a diagonal weight, no eigendecomposition.
//! * **`cost.P`.** A matrix of Q's size, `"dare"`, or absent (P = Q).
//!   `"dare"` calls [`solve_dare`] with (A, B, Q, R) for state tracking
//!   ([`Terminal::State`]) and with (A, B, CᵀQC, R + DᵀQD, S = CᵀQD) for
//!   output tracking ([`Terminal::OutputDare`]); no stabilizing solution is
//!   [`MpcError::NoStabilizingSolution`] with key `cost.P`.
//! * **Bounds.** A lower bound above its upper bound is an error naming the
//!   lower entry (`constraints.u_min[0]`). Equal bounds are allowed.
//! * **Soft constraints.** `constraints.soft` accepts the families `x` and
//!   `y`; each takes `l1` and/or `l2` (finite, ≥ 0). Omitting both, or
//!   giving both as 0, is an error (the bounds would be void); so is a family
//!   whose bounds have no finite entry.
//! * **Terminal set.** `terminal` accepts the key `set`, whose one value
//!   `"lqr-invariant"` imposes x_N ∈ O∞, the maximal positively invariant set
//!   of the LQR closed loop inside the state, input and output bounds
//!   ([`crate::terminal_set`]), computed here; when it cannot be computed (no
//!   bounds, the origin outside them, a cap reached) the error names
//!   `terminal.set` and says why.
//! * **Offset-free tracking.** `offset_free` accepts `disturbance` (required:
//!   `"output"` or `"input"`), `process_noise` and `measurement_noise` (each
//!   a number, times the identity, or `{"diag": [...]}` of n + n_d and p
//!   entries; defaults 1 and 10⁻², [`OffsetFree::new`]). It needs `model.C`
//!   and output tracking, refuses a `u_reference` (the input reference is
//!   the steady-state target), and the validator checks the design
//!   ([`crate::offset_free::OffsetFreeDesign::new`]): a disturbance that is
//!   not detectable is an error naming `offset_free.disturbance`.
//! * **Move blocking.** `move_blocking` is a list of positive integers
//!   (block lengths) summing to the horizon; an entry that is not a
//!   positive integer names `move_blocking[i]`, a wrong sum `move_blocking`.
//! * **Lists.** `reference` is a (possibly empty) list of vectors of length n
//!   (state tracking) or p (output tracking); `u_reference` a list of
//!   length-m vectors; `u_prev` defaults to zeros.
//!
//! ```
//! use mpc_qp::{MpcProblem, Terminal};
//! let p = MpcProblem::from_json_str(r#"{
//!     "format": "mpc-problem/1",
//!     "model": { "A": [[1, 0.1], [0, 1]], "B": [[0], [0.1]] },
//!     "horizon": 10,
//!     "cost": { "Q": {"diag": [1, 1]}, "R": [[0.1]] },
//!     "x0": [1, 0]
//! }"#)?;
//! assert_eq!((p.n(), p.m(), p.horizon), (2, 1, 10));
//! assert!(matches!(p.terminal, Terminal::State { .. }));
//! let err = MpcProblem::from_json_str(r#"{"format": "mpc-problem/1", "model": {"A": [[1]], "B": [[1], [2]]}}"#)
//!     .unwrap_err();
//! assert_eq!(err.to_string(), "model.B: expected 1×m matrix (n×m), got 2×1 matrix");
//! # Ok::<(), mpc_qp::MpcError>(())
//! ```

use nalgebra::{DMatrix, DVector};
use serde_json::{Map, Value};

use crate::dare::{solve_dare, DareError};
use crate::error::MpcError;
use crate::model::Model;
pub use crate::model::MAX_DIMENSION;
use crate::offset_free::{Disturbance, OffsetFree};
use crate::problem::validate::{
    check_bound_pair, check_soft, check_soft_used, check_symmetric, check_weight, Definiteness,
};
pub use crate::problem::validate::{EIGEN_REL_TOL, SYMMETRY_REL_TOL};
use crate::problem::{
    output_tracking_weights, symmetrized, Constraints, MpcProblem, SoftWeights, Terminal, Tracking,
};
use crate::terminal_set::{lqr_invariant_set, InvariantSet};

/// The `format` string this reader accepts.
pub const FORMAT: &str = "mpc-problem/1";

pub use qp_backends::json::DOCUMENT_KEY;
use qp_backends::json::{key_text, quote};

/// The keys an `mpc-problem/1` document accepts at its top level; any other
/// is an error naming it. `name`, `description` and `meta` are metadata.
pub const TOP_KEYS: &[&str] = &[
    "format",
    "name",
    "description",
    "meta",
    "model",
    "horizon",
    "cost",
    "constraints",
    "x0",
    "u_prev",
    "reference",
    "u_reference",
    "terminal",
    "offset_free",
    "move_blocking",
];
const MODEL_KEYS: &[&str] = &["time", "sample_time", "A", "B", "C", "D"];
const COST_KEYS: &[&str] = &["track", "Q", "R", "P"];
const CONSTRAINT_KEYS: &[&str] = &[
    "u_min", "u_max", "du_min", "du_max", "x_min", "x_max", "y_min", "y_max", "soft",
];
const SOFT_KEYS: &[&str] = &["x", "y"];
const SOFT_WEIGHT_KEYS: &[&str] = &["l1", "l2"];
const TERMINAL_KEYS: &[&str] = &["set"];
const OFFSET_FREE_KEYS: &[&str] = &["disturbance", "process_noise", "measurement_noise"];

/// The accepted values of `terminal.set`.
pub const TERMINAL_SETS: &[&str] = &["lqr-invariant"];

impl MpcProblem {
    /// Parses an `mpc-problem/1` document (formats.md §1) and validates it.
    ///
    /// Text that is not JSON, or has a key twice in one object, is an
    /// [`MpcError::Invalid`] whose key is the dotted path of the value where
    /// the JSON reader stopped (`x0[1]` for `"x0": [0, 1e999]`, a number out
    /// of the range of f64, or for `NaN`; `cost.Q` for a second `"Q"`),
    /// [`DOCUMENT_KEY`] when that is outside every value; everything else is
    /// as [`MpcProblem::from_json`].
    pub fn from_json_str(text: &str) -> Result<Self, MpcError> {
        let value = qp_backends::json::parse_document(text).map_err(|e| match e {
            qp_backends::QpError::Format { key, reason } => MpcError::Invalid { key, reason },
            other => MpcError::Qp(other),
        })?;
        Self::from_json(&value)
    }

    /// Builds a validated problem from a parsed `mpc-problem/1` document;
    /// the rules are in the [module docs](crate::parse).
    pub fn from_json(value: &Value) -> Result<Self, MpcError> {
        let top = value.as_object().ok_or_else(|| MpcError::Shape {
            key: DOCUMENT_KEY.into(),
            expected: format!("a JSON object with the keys {}", TOP_KEYS.join(", ")),
            got: describe(value),
        })?;

        let format = string(required(top, "", "format")?, "format")?;
        if format != FORMAT {
            return Err(MpcError::Invalid {
                key: "format".into(),
                reason: format!(
                    "unknown format {}; this reader accepts {FORMAT:?}",
                    quote(format)
                ),
            });
        }
        refuse_unknown(top, "", TOP_KEYS)?;
        let name = match optional(top, "name") {
            Some(v) => string(v, "name")?.to_owned(),
            None => "unnamed".to_owned(),
        };
        if let Some(v) = optional(top, "description") {
            string(v, "description")?;
        }
        if let Some(v) = optional(top, "meta") {
            if !v.is_object() {
                return Err(MpcError::Shape {
                    key: "meta".into(),
                    expected: "an object (free metadata, ignored)".into(),
                    got: describe(v),
                });
            }
        }

        let model = parse_model(required(top, "", "model")?)?;
        let (n, m, p) = (model.n(), model.m(), model.p());
        let horizon = parse_horizon(required(top, "", "horizon")?)?;
        let cost_v = required(top, "", "cost")?;
        let cost = object(cost_v, "cost", COST_KEYS)?;

        let track = match optional(cost, "track") {
            None => Tracking::State,
            Some(v) => match string(v, "cost.track")? {
                "state" => Tracking::State,
                "output" => Tracking::Output,
                other => {
                    return Err(unknown_value(
                        "cost.track",
                        other,
                        "\"state\" (default), \"output\"",
                    ))
                }
            },
        };
        let (q_dim, q_sym) = match track {
            Tracking::State => (n, "n×n"),
            Tracking::Output => {
                model.c_or_err("cost.track = \"output\"")?;
                (p, "p×p")
            }
        };
        // Symmetry is checked as read (the weights are stored symmetrized);
        // definiteness once, by `validate` below.
        let q = sized(required(cost, "cost", "Q")?, "cost.Q", q_dim, q_dim, q_sym)?;
        check_symmetric("cost.Q", &q)?;
        let q = symmetrized(&q);
        let r = sized(required(cost, "cost", "R")?, "cost.R", m, m, "m×m")?;
        check_symmetric("cost.R", &r)?;
        let r = symmetrized(&r);

        let terminal = match optional(cost, "P") {
            None => match track {
                Tracking::State => Terminal::State { p: q.clone() },
                Tracking::Output => Terminal::Output { p: q.clone() },
            },
            Some(Value::String(s)) if s == "dare" => {
                // the DARE needs its weights checked first
                check_weight("cost.Q", &q, Definiteness::Semidefinite)?;
                check_weight("cost.R", &r, Definiteness::Definite)?;
                dare_terminal(&model, track, &q, &r)?
            }
            Some(Value::String(s)) => {
                return Err(unknown_value(
                    "cost.P",
                    s,
                    &format!("a {q_dim}×{q_dim} matrix ({q_sym}) or \"dare\""),
                ))
            }
            Some(v) => {
                let pm = sized(v, "cost.P", q_dim, q_dim, q_sym)?;
                check_symmetric("cost.P", &pm)?;
                let pm = symmetrized(&pm);
                match track {
                    Tracking::State => Terminal::State { p: pm },
                    Tracking::Output => Terminal::Output { p: pm },
                }
            }
        };

        let constraints = match optional(top, "constraints") {
            None => Constraints::default(),
            Some(v) => parse_constraints(v, &model)?,
        };

        let x0 = vector(required(top, "", "x0")?, "x0", n, "n")?;
        let u_prev = match optional(top, "u_prev") {
            None => DVector::zeros(m),
            Some(v) => vector(v, "u_prev", m, "m")?,
        };
        let (r_len, r_sym) = match track {
            Tracking::State => (n, "n"),
            Tracking::Output => (p, "p"),
        };
        let reference = match optional(top, "reference") {
            None => Vec::new(),
            Some(v) => vector_list(v, "reference", r_len, r_sym)?,
        };
        let u_reference = match optional(top, "u_reference") {
            None => Vec::new(),
            Some(v) => vector_list(v, "u_reference", m, "m")?,
        };

        let offset_free = parse_offset_free(optional(top, "offset_free"), &model)?;
        let move_blocking = parse_move_blocking(optional(top, "move_blocking"))?;
        let mut problem = MpcProblem {
            name,
            model,
            horizon,
            track,
            q,
            r,
            terminal,
            constraints,
            x0,
            u_prev,
            reference,
            u_reference,
            terminal_set: None,
            offset_free,
            move_blocking,
        };
        problem.terminal_set = parse_terminal(optional(top, "terminal"), &problem)?;
        problem.validate()?;
        Ok(problem)
    }
}

// ---------------------------------------------------------------------------
// sections

fn parse_model(value: &Value) -> Result<Model, MpcError> {
    let obj = object(value, "model", MODEL_KEYS)?;
    let continuous = match optional(obj, "time") {
        None => false,
        Some(v) => match string(v, "model.time")? {
            "discrete" => false,
            "continuous" => true,
            other => {
                return Err(unknown_value(
                    "model.time",
                    other,
                    "\"discrete\" (default), \"continuous\"",
                ))
            }
        },
    };
    let sample_time = match optional(obj, "sample_time") {
        None if continuous => {
            return Err(MpcError::Missing {
                key: "model.sample_time (required by model.time = \"continuous\")".into(),
            })
        }
        None => None,
        Some(v) => {
            let ts = number(v, "model.sample_time")?;
            if ts <= 0.0 {
                return Err(MpcError::Invalid {
                    key: "model.sample_time".into(),
                    reason: format!("expected a number of seconds > 0, got {ts}"),
                });
            }
            Some(ts)
        }
    };

    let a = matrix(required(obj, "model", "A")?, "model.A")?;
    if a.nrows() != a.ncols() {
        return Err(MpcError::Shape {
            key: "model.A".into(),
            expected: "square matrix (n×n)".into(),
            got: a.describe(),
        });
    }
    let n = a.nrows();
    let b = matrix(required(obj, "model", "B")?, "model.B")?;
    if b.nrows() != n {
        return Err(MpcError::Shape {
            key: "model.B".into(),
            expected: format!("{n}×m matrix (n×m)"),
            got: b.describe(),
        });
    }
    let m = b.ncols();
    let c = match optional(obj, "C") {
        None => None,
        Some(v) => {
            let c = matrix(v, "model.C")?;
            if c.ncols() != n {
                return Err(MpcError::Shape {
                    key: "model.C".into(),
                    expected: format!("p×{n} matrix (p×n)"),
                    got: c.describe(),
                });
            }
            Some(c)
        }
    };
    let d = match (optional(obj, "D"), &c) {
        (None, _) => None,
        (Some(_), None) => {
            return Err(MpcError::Invalid {
                key: "model.D".into(),
                reason: "given without model.C (D is the p×m feedthrough of y = Cx + Du)".into(),
            })
        }
        (Some(v), Some(c)) => {
            let p = c.nrows();
            Some(sized(v, "model.D", p, m, "p×m")?)
        }
    };
    let (a, b, c) = (a.dense(), b.dense(), c.map(|c| c.dense()));
    match (continuous, sample_time) {
        (true, Some(ts)) => Model::continuous_zoh(a, b, c, d, ts),
        _ => {
            let mut model = Model::discrete(a, b, c, d)?;
            model.sample_time = sample_time;
            Ok(model)
        }
    }
}

fn parse_horizon(value: &Value) -> Result<usize, MpcError> {
    let bad = || MpcError::Invalid {
        key: "horizon".into(),
        reason: format!("expected an integer N ≥ 1, got {}", describe(value)),
    };
    let Value::Number(num) = value else {
        return Err(bad());
    };
    if let Some(k) = num.as_u64() {
        return match usize::try_from(k) {
            Ok(k) if k >= 1 => Ok(k),
            _ => Err(bad()),
        };
    }
    // an integral float such as 30.0 (exactly representable: below 2⁵³)
    match num.as_f64() {
        Some(f)
            if f.is_finite() && f >= 1.0 && f.fract() == 0.0 && f <= 9_007_199_254_740_992.0 =>
        {
            usize::try_from(f as u64).map_err(|_| bad())
        }
        _ => Err(bad()),
    }
}

fn dare_terminal(
    model: &Model,
    track: Tracking,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<Terminal, MpcError> {
    let (n, m) = (model.n(), model.m());
    let solution = match track {
        Tracking::State => solve_dare(&model.a, &model.b, q, r, None),
        Tracking::Output => {
            model.c_or_err("cost.track = \"output\"")?;
            let (qx, s, ru) = output_tracking_weights(model, q, r);
            solve_dare(&model.a, &model.b, &qx, &ru, Some(&s))
        }
    }
    .map_err(|e| match e {
        DareError::NotStabilizable(why) => MpcError::NoStabilizingSolution {
            key: "cost.P".into(),
            reason: format!("(A, B) is not stabilizable: {why}"),
        },
        DareError::NoStabilizingSolution(why) => MpcError::NoStabilizingSolution {
            key: "cost.P".into(),
            reason: why,
        },
        other => MpcError::NoStabilizingSolution {
            key: "cost.P".into(),
            reason: other.to_string(),
        },
    })?;
    let pm = solution.p;
    if pm.nrows() != n || pm.ncols() != n || pm.iter().any(|v| !v.is_finite()) {
        return Err(MpcError::NoStabilizingSolution {
            key: "cost.P".into(),
            reason: format!(
                "the DARE solver returned a {}×{} matrix with non-finite entries or of the wrong \
                 size (expected {n}×{n}, m = {m})",
                pm.nrows(),
                pm.ncols()
            ),
        });
    }
    let pm = symmetrized(&pm);
    Ok(match track {
        Tracking::State => Terminal::State { p: pm },
        Tracking::Output => Terminal::OutputDare { p: pm },
    })
}

fn parse_constraints(value: &Value, model: &Model) -> Result<Constraints, MpcError> {
    let obj = object(value, "constraints", CONSTRAINT_KEYS)?;
    let (n, m, p) = (model.n(), model.m(), model.p());
    let bound = |name: &str, len: usize, sym: &str, lower: bool| -> Result<_, MpcError> {
        optional(obj, name)
            .map(|v| bound_vector(v, &format!("constraints.{name}"), len, sym, lower))
            .transpose()
    };
    let u_min = bound("u_min", m, "m", true)?;
    let u_max = bound("u_max", m, "m", false)?;
    let du_min = bound("du_min", m, "m", true)?;
    let du_max = bound("du_max", m, "m", false)?;
    let x_min = bound("x_min", n, "n", true)?;
    let x_max = bound("x_max", n, "n", false)?;
    for name in ["y_min", "y_max"] {
        if optional(obj, name).is_some() {
            model.c_or_err(&format!("constraints.{name}"))?;
        }
    }
    let y_min = bound("y_min", p, "p", true)?;
    let y_max = bound("y_max", p, "p", false)?;
    let (soft_x, soft_y) = match optional(obj, "soft") {
        None => (None, None),
        Some(v) => {
            let soft = object(v, "constraints.soft", SOFT_KEYS)?;
            let family = |name: &str| -> Result<_, MpcError> {
                optional(soft, name)
                    .map(|v| soft_weights(v, &format!("constraints.soft.{name}")))
                    .transpose()
            };
            (family("x")?, family("y")?)
        }
    };
    let constraints = Constraints {
        u_min,
        u_max,
        du_min,
        du_max,
        x_min,
        x_max,
        y_min,
        y_max,
        soft_x,
        soft_y,
    };
    // order checks and soft-family checks (shared with `validate`)
    let c = &constraints;
    check_bound_pair(&c.u_min, &c.u_max, "u", m, "m")?;
    check_bound_pair(&c.du_min, &c.du_max, "du", m, "m")?;
    check_bound_pair(&c.x_min, &c.x_max, "x", n, "n")?;
    check_bound_pair(&c.y_min, &c.y_max, "y", p, "p")?;
    check_soft(&c.soft_x, "x")?;
    check_soft(&c.soft_y, "y")?;
    check_soft_used(&c.soft_x, &c.x_min, &c.x_max, "x")?;
    check_soft_used(&c.soft_y, &c.y_min, &c.y_max, "y")?;
    Ok(constraints)
}

/// `terminal`: `{"set": "lqr-invariant"}` computes the invariant set of the
/// LQR closed loop of the rest of the problem (an error naming `terminal.set`
/// when there is none).
fn parse_terminal(
    value: Option<&Value>,
    problem: &MpcProblem,
) -> Result<Option<InvariantSet>, MpcError> {
    let Some(value) = value else { return Ok(None) };
    let obj = object(value, "terminal", TERMINAL_KEYS)?;
    match string(required(obj, "terminal", "set")?, "terminal.set")? {
        "lqr-invariant" => lqr_invariant_set(problem)
            .map(Some)
            .map_err(|e| MpcError::Invalid {
                key: "terminal.set".into(),
                reason: format!("no invariant set of the LQR closed loop: {e}"),
            }),
        other => Err(unknown_value(
            "terminal.set",
            other,
            &TERMINAL_SETS
                .iter()
                .map(|s| format!("{s:?}"))
                .collect::<Vec<_>>()
                .join(", "),
        )),
    }
}

/// `move_blocking`: a non-empty list of positive integers (an integral
/// float such as `2.0` is accepted, like the horizon); the sum is checked
/// against N by the validator.
fn parse_move_blocking(value: Option<&Value>) -> Result<Option<Vec<usize>>, MpcError> {
    let Some(value) = value else { return Ok(None) };
    let items = array(
        value,
        "move_blocking",
        "a list of positive integers summing to N",
    )?;
    if items.is_empty() {
        return Err(MpcError::Invalid {
            key: "move_blocking".into(),
            reason: "expected a non-empty list of positive integers summing to N, got []".into(),
        });
    }
    items
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let key = format!("move_blocking[{i}]");
            let bad = || MpcError::Invalid {
                key: key.clone(),
                reason: format!(
                    "expected a positive integer block length, got {}",
                    describe(v)
                ),
            };
            match v {
                Value::Number(num) => match (num.as_u64(), num.as_f64()) {
                    (Some(k), _) if k >= 1 => usize::try_from(k).map_err(|_| bad()),
                    (None, Some(f))
                        if f.is_finite()
                            && f >= 1.0
                            && f.fract() == 0.0
                            && f <= 9_007_199_254_740_992.0 =>
                    {
                        usize::try_from(f as u64).map_err(|_| bad())
                    }
                    _ => Err(bad()),
                },
                _ => Err(bad()),
            }
        })
        .collect::<Result<Vec<_>, _>>()
        .map(Some)
}

/// `offset_free`: `{"disturbance": "output" | "input", "process_noise": S,
/// "measurement_noise": S}`, S a number (times the identity) or `{"diag":
/// [...]}` (n + n_d and p entries); the design is checked by the validator.
fn parse_offset_free(value: Option<&Value>, model: &Model) -> Result<Option<OffsetFree>, MpcError> {
    let Some(value) = value else { return Ok(None) };
    let obj = object(value, "offset_free", OFFSET_FREE_KEYS)?;
    let disturbance = match string(
        required(obj, "offset_free", "disturbance")?,
        "offset_free.disturbance",
    )? {
        "output" => Disturbance::Output,
        "input" => Disturbance::Input,
        other => {
            return Err(unknown_value(
                "offset_free.disturbance",
                other,
                "\"output\", \"input\"",
            ))
        }
    };
    model.c_or_err("offset_free")?;
    let mut spec = OffsetFree::new(disturbance, model);
    let (nx, p) = (spec.process_noise.len(), spec.measurement_noise.len());
    if let Some(v) = optional(obj, "process_noise") {
        spec.process_noise = noise(v, "offset_free.process_noise", nx, "n + n_d", false)?;
    }
    if let Some(v) = optional(obj, "measurement_noise") {
        spec.measurement_noise = noise(v, "offset_free.measurement_noise", p, "p", true)?;
    }
    Ok(Some(spec))
}

/// A noise covariance S: a number (times the identity of size `len`) or
/// `{"diag": [...]}` of `len` entries; a number must be ≥ 0 (> 0 when `positive`).
fn noise(
    value: &Value,
    key: &str,
    len: usize,
    sym: &str,
    positive: bool,
) -> Result<DVector<f64>, MpcError> {
    match value {
        Value::Number(_) => {
            let s = number(value, key)?;
            if s < 0.0 || (positive && s == 0.0) {
                return Err(MpcError::Invalid {
                    key: key.into(),
                    reason: format!(
                        "expected a variance {}, got {s}",
                        if positive { "> 0" } else { "≥ 0" }
                    ),
                });
            }
            Ok(DVector::from_element(len, s))
        }
        Value::Object(_) => {
            let obj = object(value, key, &["diag"])?;
            vector(
                required(obj, key, "diag")?,
                &format!("{key}.diag"),
                len,
                sym,
            )
        }
        other => Err(MpcError::Shape {
            key: key.into(),
            expected: format!("a number or {{\"diag\": [...]}} of {len} entries ({sym})"),
            got: describe(other),
        }),
    }
}

fn soft_weights(value: &Value, key: &str) -> Result<SoftWeights, MpcError> {
    let obj = object(value, key, SOFT_WEIGHT_KEYS)?;
    let weight = |name: &str| -> Result<Option<f64>, MpcError> {
        let sub = format!("{key}.{name}");
        match optional(obj, name) {
            None => Ok(None),
            Some(v) => {
                let w = number(v, &sub)?;
                if w < 0.0 {
                    Err(MpcError::Invalid {
                        key: sub,
                        reason: format!("expected a weight ≥ 0, got {w}"),
                    })
                } else {
                    Ok(Some(w))
                }
            }
        }
    };
    let (l1, l2) = (weight("l1")?, weight("l2")?);
    if l1.is_none() && l2.is_none() {
        return Err(MpcError::Invalid {
            key: key.into(),
            reason: "give l1, l2 or both (the weights of l1·s + l2·s²); \
                     an omitted weight is 0 but not both may be omitted"
                .into(),
        });
    }
    Ok(SoftWeights {
        l1: l1.unwrap_or(0.0),
        l2: l2.unwrap_or(0.0),
    })
}

// ---------------------------------------------------------------------------
// JSON values

fn join(parent: &str, name: &str) -> String {
    if parent.is_empty() {
        name.to_owned()
    } else {
        format!("{parent}.{name}")
    }
}

/// The value of an optional key; `null` counts as absent.
fn optional<'a>(obj: &'a Map<String, Value>, name: &str) -> Option<&'a Value> {
    obj.get(name).filter(|v| !v.is_null())
}

fn required<'a>(
    obj: &'a Map<String, Value>,
    parent: &str,
    name: &str,
) -> Result<&'a Value, MpcError> {
    optional(obj, name).ok_or_else(|| MpcError::Missing {
        key: join(parent, name),
    })
}

/// An object whose keys are all in `allowed`.
fn object<'a>(
    value: &'a Value,
    key: &str,
    allowed: &[&str],
) -> Result<&'a Map<String, Value>, MpcError> {
    let obj = value.as_object().ok_or_else(|| MpcError::Shape {
        key: key.into(),
        expected: format!("an object with the keys {}", allowed.join(", ")),
        got: describe(value),
    })?;
    refuse_unknown(obj, key, allowed)?;
    Ok(obj)
}

/// An error naming the first key of `obj` (inside `parent`, "" at the top
/// level) that is not in `allowed`, with the list of the accepted ones.
fn refuse_unknown(
    obj: &Map<String, Value>,
    parent: &str,
    allowed: &[&str],
) -> Result<(), MpcError> {
    match obj.keys().find(|k| !allowed.contains(&k.as_str())) {
        None => Ok(()),
        Some(extra) => {
            let owner = if parent.is_empty() {
                "an mpc-problem/1 document"
            } else {
                parent
            };
            Err(MpcError::Invalid {
                key: join(parent, &key_text(extra)),
                reason: format!("unknown key; {owner} accepts {}", allowed.join(", ")),
            })
        }
    }
}

fn string<'a>(value: &'a Value, key: &str) -> Result<&'a str, MpcError> {
    value.as_str().ok_or_else(|| MpcError::Shape {
        key: key.into(),
        expected: "a string".into(),
        got: describe(value),
    })
}

fn unknown_value(key: &str, got: &str, accepted: &str) -> MpcError {
    MpcError::Invalid {
        key: key.into(),
        reason: format!("unknown value {}; accepted: {accepted}", quote(got)),
    }
}

fn number(value: &Value, key: &str) -> Result<f64, MpcError> {
    match value.as_f64() {
        Some(x) if x.is_finite() => Ok(x),
        Some(x) => Err(MpcError::Invalid {
            key: key.into(),
            reason: format!("expected a finite number, got {x}"),
        }),
        None => Err(MpcError::Shape {
            key: key.into(),
            expected: "a number".into(),
            got: describe(value),
        }),
    }
}

/// A JSON array of at most `MAX_DIMENSION` entries.
fn array<'a>(value: &'a Value, key: &str, expected: &str) -> Result<&'a [Value], MpcError> {
    match value.as_array() {
        Some(a) if a.len() <= MAX_DIMENSION => Ok(a.as_slice()),
        Some(a) => Err(MpcError::Shape {
            key: key.into(),
            expected: format!("{expected} with at most {MAX_DIMENSION} entries"),
            got: format!("array of {} entries", a.len()),
        }),
        None => Err(MpcError::Shape {
            key: key.into(),
            expected: expected.into(),
            got: describe(value),
        }),
    }
}

fn vector(value: &Value, key: &str, len: usize, sym: &str) -> Result<DVector<f64>, MpcError> {
    let expected = format!("vector of length {len} ({sym})");
    let items = array(value, key, &expected)?;
    if items.len() != len {
        return Err(MpcError::Shape {
            key: key.into(),
            expected,
            got: format!("array of {} entries", items.len()),
        });
    }
    let mut out = DVector::zeros(len);
    for (i, v) in items.iter().enumerate() {
        out[i] = number(v, &format!("{key}[{i}]"))?;
    }
    Ok(out)
}

fn bound_vector(
    value: &Value,
    key: &str,
    len: usize,
    sym: &str,
    lower: bool,
) -> Result<DVector<f64>, MpcError> {
    let expected = format!("bound vector of length {len} ({sym}): numbers or null");
    let items = array(value, key, &expected)?;
    if items.len() != len {
        return Err(MpcError::Shape {
            key: key.into(),
            expected,
            got: format!("array of {} entries", items.len()),
        });
    }
    let unbounded = if lower {
        f64::NEG_INFINITY
    } else {
        f64::INFINITY
    };
    let mut out = DVector::zeros(len);
    for (i, v) in items.iter().enumerate() {
        out[i] = match v {
            Value::Null => unbounded,
            Value::Number(_) => number(v, &format!("{key}[{i}]"))?,
            other => {
                return Err(MpcError::Shape {
                    key: format!("{key}[{i}]"),
                    expected: "a number or null (unbounded)".into(),
                    got: describe(other),
                })
            }
        };
    }
    Ok(out)
}

fn vector_list(
    value: &Value,
    key: &str,
    len: usize,
    sym: &str,
) -> Result<Vec<DVector<f64>>, MpcError> {
    let items = value.as_array().ok_or_else(|| MpcError::Shape {
        key: key.into(),
        expected: format!("a list of vectors of length {len} ({sym})"),
        got: describe(value),
    })?;
    items
        .iter()
        .enumerate()
        .map(|(k, v)| vector(v, &format!("{key}[{k}]"), len, sym))
        .collect()
}

/// A matrix as written: dense rows, or the diagonal shorthand (kept
/// unexpanded until its size is checked).
enum RawMatrix {
    Dense(DMatrix<f64>),
    Diag(Vec<f64>),
}

impl RawMatrix {
    fn nrows(&self) -> usize {
        match self {
            RawMatrix::Dense(m) => m.nrows(),
            RawMatrix::Diag(d) => d.len(),
        }
    }
    fn ncols(&self) -> usize {
        match self {
            RawMatrix::Dense(m) => m.ncols(),
            RawMatrix::Diag(d) => d.len(),
        }
    }
    fn describe(&self) -> String {
        match self {
            RawMatrix::Dense(m) => format!("{}×{} matrix", m.nrows(), m.ncols()),
            RawMatrix::Diag(d) => format!("{0}×{0} matrix (diag of length {0})", d.len()),
        }
    }
    fn dense(self) -> DMatrix<f64> {
        match self {
            RawMatrix::Dense(m) => m,
            RawMatrix::Diag(d) => DMatrix::from_diagonal(&DVector::from_vec(d)),
        }
    }
}

const MATRIX_DOC: &str = "a matrix (row-major nested array, or {\"diag\": [...]})";

fn matrix(value: &Value, key: &str) -> Result<RawMatrix, MpcError> {
    match value {
        Value::Array(_) => {
            let rows = array(value, key, MATRIX_DOC)?;
            if rows.is_empty() {
                return Err(MpcError::Shape {
                    key: key.into(),
                    expected: format!("{MATRIX_DOC} with at least one row"),
                    got: "empty array".into(),
                });
            }
            let mut ncols = None;
            let mut data = Vec::new();
            for (i, row) in rows.iter().enumerate() {
                let row_key = format!("{key}[{i}]");
                let entries = array(row, &row_key, "a matrix row (array of numbers)")?;
                match ncols {
                    None if entries.is_empty() => {
                        return Err(MpcError::Shape {
                            key: row_key,
                            expected: "a matrix row with at least one entry".into(),
                            got: "empty array".into(),
                        })
                    }
                    None => ncols = Some(entries.len()),
                    Some(c) if c != entries.len() => {
                        return Err(MpcError::Shape {
                            key: row_key,
                            expected: format!("a matrix row of {c} entries (as row 0)"),
                            got: format!("array of {} entries", entries.len()),
                        })
                    }
                    Some(_) => {}
                }
                for (j, v) in entries.iter().enumerate() {
                    data.push(number(v, &format!("{key}[{i}][{j}]"))?);
                }
            }
            let ncols = ncols.unwrap_or(0);
            Ok(RawMatrix::Dense(DMatrix::from_row_slice(
                rows.len(),
                ncols,
                &data,
            )))
        }
        Value::Object(_) => {
            let obj = object(value, key, &["diag"])?;
            let diag_key = format!("{key}.diag");
            let diag = required(obj, key, "diag")?;
            let items = array(diag, &diag_key, "the diagonal (array of numbers)")?;
            if items.is_empty() {
                return Err(MpcError::Shape {
                    key: diag_key,
                    expected: "the diagonal (array of numbers) with at least one entry".into(),
                    got: "empty array".into(),
                });
            }
            let d = items
                .iter()
                .enumerate()
                .map(|(i, v)| number(v, &format!("{diag_key}[{i}]")))
                .collect::<Result<Vec<_>, _>>()?;
            Ok(RawMatrix::Diag(d))
        }
        other => Err(MpcError::Shape {
            key: key.into(),
            expected: MATRIX_DOC.into(),
            got: describe(other),
        }),
    }
}

/// A matrix that must be `rows`×`cols` (`sym` names the symbols, "n×m").
fn sized(
    value: &Value,
    key: &str,
    rows: usize,
    cols: usize,
    sym: &str,
) -> Result<DMatrix<f64>, MpcError> {
    let raw = matrix(value, key)?;
    if raw.nrows() != rows || raw.ncols() != cols {
        return Err(MpcError::Shape {
            key: key.into(),
            expected: format!("{rows}×{cols} matrix ({sym})"),
            got: raw.describe(),
        });
    }
    Ok(raw.dense())
}

/// A short description of a JSON value for error messages.
fn describe(value: &Value) -> String {
    match value {
        Value::Null => "null".into(),
        Value::Bool(b) => format!("boolean {b}"),
        Value::Number(n) => format!("number {n}"),
        Value::String(s) if s.chars().count() <= 40 => format!("string {}", quote(s)),
        Value::String(_) => "a string".into(),
        Value::Array(a) => format!("array of {} entries", a.len()),
        Value::Object(o) if o.len() <= 6 => {
            let keys: Vec<String> = o.keys().map(|k| key_text(k)).collect();
            format!("object with keys {{{}}}", keys.join(", "))
        }
        Value::Object(o) => format!("object with {} keys", o.len()),
    }
}
