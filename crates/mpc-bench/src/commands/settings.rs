//! The backend settings on the command line: the arguments every command
//! that takes them from the user flattens in (`solve`, `simulate`), turned
//! into one [`CommonSettings`] here and nowhere else.

use qp_backends::CommonSettings;

use crate::error::BenchError;

/// `--tol`, `--max-iter`, `--time-limit`, `--no-polish`, `--verbose`: the
/// fields of [`CommonSettings`]; an argument not given keeps its default.
#[derive(Debug, Clone, Default, PartialEq, clap::Args)]
pub struct SettingsArgs {
    /// Accuracy: each backend maps it onto its own tolerances (default 1e-8).
    #[arg(long, allow_negative_numbers = true)]
    pub tol: Option<f64>,
    /// Iteration limit per solve (default: the backend's own).
    #[arg(long)]
    pub max_iter: Option<usize>,
    /// Time limit per solve in seconds (default: none).
    #[arg(long, allow_negative_numbers = true)]
    pub time_limit: Option<f64>,
    /// Do not polish: by default the interior-point backends (clarabel,
    /// newton, newton-pd) refine a solved point by an exact solve on its
    /// active set, and OSQP runs its own polishing.
    #[arg(long)]
    pub no_polish: bool,
    /// Print the backend's own log (Clarabel and OSQP print it on stdout).
    #[arg(long)]
    pub verbose: bool,
}

impl SettingsArgs {
    /// The settings, validated: an invalid value is an input error naming it.
    ///
    /// ```
    /// use mpc_bench::commands::settings::SettingsArgs;
    /// let args = SettingsArgs { tol: Some(1e-10), max_iter: Some(50), ..SettingsArgs::default() };
    /// let s = args.settings().unwrap();
    /// assert_eq!((s.tol, s.max_iter, s.time_limit, s.polish), (1e-10, Some(50), None, true));
    /// let raw = SettingsArgs { no_polish: true, ..SettingsArgs::default() };
    /// assert!(!raw.settings().unwrap().polish);
    /// let bad = SettingsArgs { tol: Some(-1.0), ..SettingsArgs::default() };
    /// assert!(bad.settings().unwrap_err().to_string().contains("tol"));
    /// ```
    pub fn settings(&self) -> Result<CommonSettings, BenchError> {
        let defaults = CommonSettings::default();
        let settings = CommonSettings {
            tol: self.tol.unwrap_or(defaults.tol),
            max_iter: self.max_iter,
            time_limit: self.time_limit,
            verbose: self.verbose,
            polish: !self.no_polish,
        };
        settings
            .validate()
            .map_err(|e| BenchError::Input(e.to_string()))?;
        Ok(settings)
    }
}

/// `--max-memory BYTES`, on every command: the budget of what a command
/// may build (QP, factorizations, simulation records, dense analysis
/// matrices), estimated from the sizes before anything is allocated; over
/// it, the command stops with exit 2 and a message naming the key that sets
/// the size (`horizon`, `--steps`, ...). Default 2 GiB
/// ([`mpc_qp::DEFAULT_MAX_MEMORY`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::Args)]
pub struct MemoryArgs {
    /// Memory budget of the command: bytes, or a number with a unit
    /// (kB, MB, GB, TB, KiB, MiB, GiB, TiB), e.g. `8GiB`.
    #[arg(long, value_name = "BYTES", value_parser = parse_bytes, default_value = "2GiB")]
    pub max_memory: u64,
}

impl Default for MemoryArgs {
    fn default() -> Self {
        Self {
            max_memory: mpc_qp::DEFAULT_MAX_MEMORY,
        }
    }
}

impl MemoryArgs {
    /// An input error when `bytes` (an estimate) is over the budget: `key:
    /// what (about …); the limit is … (set --max-memory to raise it)`.
    pub fn check(&self, bytes: f64, key: &str, what: &str) -> Result<(), BenchError> {
        if bytes.is_finite() && bytes <= self.max_memory as f64 {
            return Ok(());
        }
        Err(BenchError::Input(format!(
            "{key}: {what} (about {}); the limit is {}{MEMORY_HINT}",
            human_bytes(bytes),
            human_bytes(self.max_memory as f64)
        )))
    }

    /// The budget as the library's build options.
    pub fn build_options(&self) -> mpc_qp::BuildOptions {
        mpc_qp::BuildOptions {
            max_memory: self.max_memory,
        }
    }
}

/// What every over-budget message ends with.
pub const MEMORY_HINT: &str = " (set --max-memory to raise it)";

use mpc_qp::formulation::budget::human_bytes;

/// Parses a byte count: an integer or a float (`1e9`), optionally followed
/// by a unit (`B`, `kB`, `MB`, `GB`, `TB` in powers of 1000; `KiB`, `MiB`,
/// `GiB`, `TiB` in powers of 1024), case-insensitive, spaces allowed.
///
/// ```
/// use mpc_bench::commands::settings::parse_bytes;
/// assert_eq!(parse_bytes("2GiB"), Ok(2 << 30));
/// assert_eq!(parse_bytes("1.5 kB"), Ok(1500));
/// assert_eq!(parse_bytes("1e9"), Ok(1_000_000_000));
/// assert!(parse_bytes("-1").is_err() && parse_bytes("lots").is_err());
/// ```
pub fn parse_bytes(text: &str) -> Result<u64, String> {
    let t = text.trim();
    let split = t
        .find(|c: char| c.is_ascii_alphabetic() && c != 'e' && c != 'E')
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let value: f64 = num
        .trim()
        .parse()
        .map_err(|_| format!("expected a number of bytes, e.g. 2GiB or 500MB, got {text:?}"))?;
    let scale = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1.0,
        "kb" => 1e3,
        "mb" => 1e6,
        "gb" => 1e9,
        "tb" => 1e12,
        "kib" => 1024.0,
        "mib" => 1024.0 * 1024.0,
        "gib" => 1024.0 * 1024.0 * 1024.0,
        "tib" => 1024.0 * 1024.0 * 1024.0 * 1024.0,
        other => {
            return Err(format!(
                "unknown unit {other:?}; use B, kB, MB, GB, TB, KiB, MiB, GiB or TiB"
            ))
        }
    };
    let bytes = value * scale;
    if !(bytes.is_finite() && bytes >= 1.0 && bytes < u64::MAX as f64) {
        return Err(format!("expected a positive number of bytes, got {text:?}"));
    }
    Ok(bytes.round() as u64)
}
