//! `mpc-bench simulate`: the closed loop of the receding-horizon controller
//! ([`mpc_qp::Controller`]) on a plant, with trajectories, a summary and plots.
//!
//! # The closed loop
//! For k = 0..T−1: `u_k = controller.step(x_k)` (the reference window
//! starting at r_k, the problem file's `u_prev` as the input before u_0),
//! then `x_{k+1} = A_d x_k + B_d (u_k + d_in) + w_k`. The plant (A_d, B_d) is
//! the problem's own discrete model, or the model of another `mpc-problem/1`
//! file given with `--plant` (model mismatch; same n and m). `w_k` is zero,
//! or with `--disturbance σ` i.i.d. Gaussian N(0, σ²) per state entry,
//! drawn from ChaCha8 seeded with `--seed` (Box–Muller, entries in order).
//! Outputs are `y_k = C x_k + D u_k + d_out` (k < T) and `y_T = C x_T +
//! d_out`, with the plant's C, D when the plant file has a C, the problem's
//! otherwise. `d_in` (`--input-disturbance`, m values) and `d_out`
//! (`--output-disturbance`, p values) are constant disturbances acting from
//! step `--disturbance-start` on (zero before, and when not given).
//!
//! When the problem has `offset_free`, the controller is the offset-free one
//! ([`mpc_qp::OffsetFreeController`]) and the loop closes through the
//! plant's outputs: `u_k = controller.step(C x_k + D u_{k−1} + d_out)` (the
//! output sampled before u_k is applied, u_{−1} = `u_prev`).
//!
//! # What is written (`--out DIR`, default `sim-out`)
//! * `trajectory.csv`: header `k,x0..x{n−1},u0..u{m−1},y0..y{p−1},r0..r{q−1},status,solve_time_s`
//!   (no `y` columns without C; q = n for state tracking, p for output
//!   tracking). Rows k = 0..T−1 hold x_k, the input u_k applied at k, y_k,
//!   r_k, the status of the solve at k and the seconds of controller step k.
//!   One **last row, k = T**, holds the final state x_T, y_T = C x_T and
//!   r_T; its `u`, `status` and `solve_time_s` fields are empty.
//! * `summary.json` (`mpc-simulation/1`): `format`, `steps` (T), `backend`,
//!   `formulation`, `x` (T + 1 rows, x_0 first), `u` (T rows),
//!   `tracking_rms`, `max_violation`, `solve_time_s` {`median`, `p95`,
//!   `max`}, `iterations` {`median`, `max`}, `statuses` (steps per status
//!   name, only the names that occurred).
//! * `outputs.svg` (the tracked outputs, or states, against the reference)
//!   and `inputs.svg` (the inputs against their bounds).
//!
//! # Definitions
//! * `tracking_rms` = sqrt((1/T) Σ_{k=1}^{T} ‖e_k‖²), e_k = x_k − r_k for
//!   state tracking, y_k − r_k for output tracking (r_k the problem's list
//!   at absolute time k, last entry held).
//! * `max_violation`: the largest violation max(lo − v, v − hi, 0) of the
//!   hard bounds along the closed loop: u_k and u_k − u_{k−1} (u_{−1} = the
//!   file's `u_prev`) for k = 0..T−1, x_k and y_k for k = 1..T. Soft state
//!   or output bounds (`constraints.soft`) are not hard and not counted.
//! * Times are the wall-clock seconds of each whole controller step (QP
//!   update, warm start, solve, failure policy); `median` is the middle
//!   value (the mean of the two middle ones for an even count), `p95` the
//!   nearest-rank 95th percentile (the ⌈0.95·T⌉-th smallest). `iterations`
//!   likewise (median and max of the backend's count per step).
//!
//! # Where it lives
//! [`closed_loop`] runs the loop, [`record`] turns a run into the summary,
//! the CSV and the files, [`plots`] draws the SVGs; this module holds the
//! arguments and the command.

pub mod closed_loop;
pub mod plots;
pub mod record;

use std::path::PathBuf;
use std::process::ExitCode;

use mpc_qp::{ControllerOptions, Formulation};
use qp_backends::Backend;

pub use closed_loop::{
    simulate, simulate_with, ConstantDisturbance, Simulation, SimulationConfig, WindowFn,
};
pub use plots::{plot_inputs, plot_tracking};
pub use record::{IterationStats, SimulationSummary, SIMULATION_FORMAT};

use super::settings::{MemoryArgs, SettingsArgs};
use crate::error::BenchError;
use crate::files::read_problem;

/// Arguments of `mpc-bench simulate`.
#[derive(Debug, Clone, clap::Args)]
pub struct SimulateArgs {
    /// The `mpc-problem/1` file the controller is built from (its x0 is the
    /// initial state, its u_prev the input before the first step).
    pub file: PathBuf,
    /// The backend (default: active-set, the engine's default).
    #[arg(long, value_enum, default_value_t = Backend::default())]
    pub backend: Backend,
    /// The QP formulation (default: the backend's preferred one for the
    /// problem, `mpc_qp::Formulation::preferred_for_problem`).
    #[arg(long, value_enum)]
    pub formulation: Option<Formulation>,
    /// Number of closed-loop steps T.
    #[arg(long, default_value_t = 100)]
    pub steps: usize,
    /// An `mpc-problem/1` file whose model is the plant (default: the problem's own).
    #[arg(long)]
    pub plant: Option<PathBuf>,
    /// Standard deviation σ of the additive Gaussian state disturbance.
    #[arg(long, default_value_t = 0.0)]
    pub disturbance: f64,
    /// Seed of the disturbance.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// A constant disturbance added to the plant's input (m comma-separated values).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub input_disturbance: Vec<f64>,
    /// A constant disturbance added to the plant's output (p comma-separated values).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub output_disturbance: Vec<f64>,
    /// The first step at which the constant disturbances act.
    #[arg(long, default_value_t = 0)]
    pub disturbance_start: usize,
    /// Output folder.
    #[arg(long, default_value = "sim-out")]
    pub out: PathBuf,
    /// Backend settings of every step's solve (`--max-iter` is the
    /// iteration budget per step, `--time-limit` its time limit).
    #[command(flatten)]
    pub settings: SettingsArgs,
    /// Accept the iterate of a solve that ran out of its budget (default:
    /// yes for the subgradient backends, no for the others).
    #[arg(long)]
    pub accept_budget_exhausted: Option<bool>,
    /// Do not write the SVG plots.
    #[arg(long)]
    pub no_plots: bool,
    /// The memory budget (the controller's QP and the records of T steps).
    #[command(flatten)]
    pub memory: MemoryArgs,
}

/// The settings and policy of the command-line arguments.
pub fn config_from_args(args: &SimulateArgs) -> Result<SimulationConfig, BenchError> {
    let settings = args.settings.settings()?;
    let mut options = ControllerOptions::for_backend(args.backend);
    if let Some(a) = args.accept_budget_exhausted {
        options.accept_budget_exhausted = a;
    }
    options.max_memory = args.memory.max_memory;
    let plant = match &args.plant {
        Some(p) => Some(read_problem(p)?.model),
        None => None,
    };
    Ok(SimulationConfig {
        backend: args.backend,
        formulation: args
            .formulation
            .unwrap_or_else(|| Formulation::preferred_for(args.backend)),
        settings,
        options,
        steps: args.steps,
        plant,
        disturbance: args.disturbance,
        seed: args.seed,
        constant_disturbance: ConstantDisturbance {
            input: args.input_disturbance.clone(),
            output: args.output_disturbance.clone(),
            from_step: args.disturbance_start,
        },
    })
}

/// The estimated bytes of a closed loop of `cfg.steps` steps on `problem`:
/// the controller's QP and a backend's setup, and the per-step records
/// (states, inputs, outputs, references, statuses, times; the CSV and the
/// plots hold them again).
pub fn simulation_memory(problem: &mpc_qp::MpcProblem, cfg: &SimulationConfig) -> f64 {
    let per_step = (problem.n() + problem.m() + problem.p() + problem.reference_len() + 4) as f64;
    problem.estimated_memory(cfg.formulation).bytes + 64.0 * per_step * (cfg.steps as f64 + 1.0)
}

/// Refuses a simulation over the memory budget, naming `--steps` (or the
/// problem's `horizon` when one step is already too large).
pub fn check_simulation_memory(
    problem: &mpc_qp::MpcProblem,
    cfg: &SimulationConfig,
    memory: &MemoryArgs,
) -> Result<(), BenchError> {
    problem
        .check_memory(cfg.formulation, memory.max_memory)
        .map_err(BenchError::Mpc)?;
    memory.check(
        simulation_memory(problem, cfg),
        "--steps",
        &format!(
            "{} closed-loop steps of {} states, {} inputs and {} outputs",
            cfg.steps,
            problem.n(),
            problem.m(),
            problem.p()
        ),
    )
}

/// Runs `mpc-bench simulate` and prints a one-line summary on stderr.
pub fn run(args: &SimulateArgs) -> Result<ExitCode, BenchError> {
    let problem = read_problem(&args.file)?;
    let mut cfg = config_from_args(args)?;
    if args.formulation.is_none() {
        cfg.formulation = Formulation::preferred_for_problem(args.backend, &problem);
    }
    check_simulation_memory(&problem, &cfg, &args.memory)?;
    let sim = simulate(&problem, &cfg)?;
    sim.write(&args.out, !args.no_plots)?;
    let t = sim.time_stats();
    crate::files::note(&format!(
        "{} {} T = {}: tracking RMS {:.4e}, max violation {:.2e}, step time median {:.1} µs, p95 {:.1} µs, max {:.1} µs; statuses {:?}; wrote {}",
        sim.backend,
        sim.formulation,
        sim.steps(),
        sim.tracking_rms,
        sim.max_violation,
        t.median * 1e6,
        t.p95.unwrap_or(t.max) * 1e6,
        t.max * 1e6,
        sim.status_counts(),
        args.out.display()
    ));
    Ok(ExitCode::SUCCESS)
}
