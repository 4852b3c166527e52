//! `pigoal report`: Table I, the IQM with its interval, and the figures of a sweep.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Result, anyhow};
use clap::Args;
use pigoal_experiment::sweep::SweepDir;
use pigoal_report::{Metric, ReportOptions, write_report};

#[derive(Args)]
pub struct ReportArgs {
    /// The sweep directory (of `pigoal sweep`).
    sweep: PathBuf,
    /// Environment steps of the tables, comma-separated [default: each run's last evaluation].
    #[arg(long, value_delimiter = ',')]
    steps: Vec<usize>,
    /// Which success rate: eval (greedy, fixed episodes), train (ε-greedy, last 100 episodes)
    /// or held-out (greedy, held-out goals).
    #[arg(long, default_value = "eval")]
    metric: String,
    /// Where report.md and the figures go [default: SWEEP/report].
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(args: ReportArgs) -> Result<ExitCode> {
    let metric = Metric::parse(&args.metric).map_err(|e| anyhow!(e))?;
    let out = args.out.unwrap_or_else(|| args.sweep.join("report"));
    let sweep = SweepDir::new(&args.sweep);
    let written =
        write_report(&sweep, &ReportOptions { steps: args.steps, metric, out }).map_err(|e| anyhow!(e))?;
    println!("wrote {} and {} figures beside it", written.report.display(), written.figures.len());
    Ok(ExitCode::SUCCESS)
}
