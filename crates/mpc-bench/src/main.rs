//! The `mpc-bench` command. See the crate docs of `mpc_bench` for the subcommands.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use mpc_bench::{files, BenchError, SolveOptions};
use qp_backends::{Backend, CommonSettings};

#[derive(Parser)]
#[command(
    name = "mpc-bench",
    version,
    about = "Solve and benchmark linear MPC problems and convex QPs"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Solve one mpc-problem/1 or qp/1 file and print its solution document.
    Solve {
        /// The problem file (its `format` key chooses mpc-problem/1 or qp/1).
        file: PathBuf,
        /// The backend.
        #[arg(long, value_enum, default_value_t = Backend::Clarabel)]
        backend: Backend,
        /// The formulation of an MPC problem.
        #[arg(long, value_enum, default_value_t = mpc_qp::Formulation::Sparse)]
        formulation: mpc_qp::Formulation,
        /// Accuracy: each backend maps it onto its own tolerances.
        #[arg(long, allow_negative_numbers = true)]
        tol: Option<f64>,
        /// Iteration limit (default: the backend's own).
        #[arg(long)]
        max_iter: Option<usize>,
        /// Polish the solution where the backend can (OSQP).
        #[arg(long)]
        polish: bool,
        /// Write the document here instead of stdout.
        #[arg(long)]
        output: Option<PathBuf>,
    },
    /// Run the benchmark suites and write a report.
    Bench(mpc_bench::bench::BenchArgs),
    /// Re-run a baseline's cases; exit 1 when a status or an optimality gap got worse.
    Regress(mpc_bench::bench::RegressArgs),
    /// Fit the data-driven predictor (§6.1) to simulated data of a problem's model and validate it.
    Predict(mpc_bench::predict::PredictArgs),
    /// Stability analysis (§4) of a problem's model: DARE, LQR gain, Lyapunov, LMI.
    Stability(mpc_bench::stability::StabilityArgs),
    /// Closed-loop simulation of the receding-horizon controller on a problem file.
    Simulate(mpc_bench::simulate::SimulateArgs),
    /// The paper's §6 scenarios (uav-tracking, aircraft) with every built backend.
    Scenario(mpc_bench::scenario::ScenarioArgs),
}

fn run(cli: Cli) -> Result<ExitCode, BenchError> {
    match cli.command {
        Command::Solve {
            file,
            backend,
            formulation,
            tol,
            max_iter,
            polish,
            output,
        } => {
            let mut settings = CommonSettings {
                max_iter,
                polish,
                ..CommonSettings::default()
            };
            if let Some(t) = tol {
                settings.tol = t;
            }
            settings
                .validate()
                .map_err(|e| BenchError::Input(e.to_string()))?;
            if !backend.is_built() {
                // Setup says why (and how to enable it).
                backend
                    .setup(&trivial_qp(), &settings)
                    .map(|_| ())
                    .map_err(BenchError::Solver)?;
            }
            let opts = SolveOptions {
                backend,
                formulation,
                settings,
            };
            let text = files::read_text(&file)?;
            let doc = mpc_bench::solve_text(&text, &opts)?;
            files::write_out(output.as_deref(), &files::pretty_json(&doc)?)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench(args) => mpc_bench::bench::run(&args),
        Command::Regress(args) => mpc_bench::bench::run_regress(&args),
        Command::Simulate(args) => mpc_bench::simulate::run(&args),
        Command::Scenario(args) => mpc_bench::scenario::run(&args),
        Command::Predict(args) => mpc_bench::predict::run_predict(&args).map(|_| ExitCode::SUCCESS),
        Command::Stability(args) => {
            let doc = mpc_bench::stability::run(&args)?;
            files::write_out(args.output.as_deref(), &files::pretty_json(&doc)?)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// A 1-variable QP used only to ask a backend that is not built for its error.
fn trivial_qp() -> qp_backends::Qp {
    qp_backends::Qp::new(
        qp_backends::CscMatrix::identity(1),
        vec![0.0],
        0.0,
        qp_backends::CscMatrix::zeros(0, 1),
        vec![],
        vec![],
    )
    .expect("a valid constant QP")
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
