//! Why a report cannot be written: a bad choice of metric or format, a sweep that does not
//! read, a run's metrics that do not parse, or a file that cannot be written.

use std::path::PathBuf;

use pigoal_experiment::FileError;
use pigoal_experiment::sweep::SweepError;

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// An unknown `--metric` or `--format`: the message names it and what is accepted.
    #[error("{0}")]
    Invalid(String),
    #[error(transparent)]
    Sweep(#[from] SweepError),
    /// A run's `metrics.csv` that does not parse, lacks a column, or holds a rate outside
    /// [0, 1]; or its `evaluations.jsonl` that does not parse.
    #[error("{}: {reason}", path.display())]
    Metrics { path: PathBuf, reason: String },
    /// A run the manifest lists whose directory is gone.
    #[error(
        "{} lists run {run}, but {} is missing (accepted: a sweep whose listed runs are there; `pigoal sweep` with the same flags makes them again)",
        manifest.display(),
        dir.display()
    )]
    MissingRun { manifest: PathBuf, run: String, dir: PathBuf },
    /// A sweep whose manifest lists no runs.
    #[error("{} lists no runs", manifest.display())]
    NoRuns { manifest: PathBuf },
    #[error(transparent)]
    File(#[from] FileError),
    /// A figure that cannot be drawn or written: the message names it.
    #[error(transparent)]
    Figure(std::io::Error),
}
