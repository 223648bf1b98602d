//! The `mpc-bench` command: the clap definition, the dispatch to
//! [`mpc_bench::commands`], and the exit status (2 with a one-line message on
//! stderr for any error). See the crate docs of `mpc_bench`.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use mpc_bench::commands::{bench, predict, regress, scenario, simulate, solve, stability};
use mpc_bench::BenchError;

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
    Solve(solve::SolveArgs),
    /// Run the benchmark suites and write a report.
    Bench(bench::BenchArgs),
    /// Re-run a baseline's cases; exit 1 when a status or an optimality gap got worse.
    Regress(regress::RegressArgs),
    /// Fit the data-driven predictor (§6.1) to simulated data of a problem's model and validate it.
    Predict(predict::PredictArgs),
    /// Stability analysis (§4) of a problem's model: DARE, LQR gain, Lyapunov, LMI.
    Stability(stability::StabilityArgs),
    /// Closed-loop simulation of the receding-horizon controller on a problem file.
    Simulate(simulate::SimulateArgs),
    /// The paper's §6 scenarios (uav-tracking, aircraft) with every built backend.
    Scenario(scenario::ScenarioArgs),
}

fn run(cli: Cli) -> Result<ExitCode, BenchError> {
    match cli.command {
        Command::Solve(args) => solve::run(&args),
        Command::Bench(args) => bench::run(&args),
        Command::Regress(args) => regress::run(&args),
        Command::Predict(args) => predict::run(&args),
        Command::Stability(args) => stability::run(&args),
        Command::Simulate(args) => simulate::run(&args),
        Command::Scenario(args) => scenario::run(&args),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            // one line, written even if stderr is a closed pipe (no panic)
            let message = e.to_string().replace(['\n', '\r'], " ");
            mpc_bench::files::note(&format!("error: {message}"));
            ExitCode::from(2)
        }
    }
}
