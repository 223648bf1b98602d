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
