//! `pigoal report`: Table I, the IQM with its interval, the probability of improvement, and the
//! figures of one or more sweeps.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Result, anyhow};
use clap::Args;
use pigoal_experiment::sweep::SweepDir;
use pigoal_report::{Format, Metric, ReportOptions, write_report};

#[derive(Args)]
pub struct ReportArgs {
    /// The sweep directories (of `pigoal sweep`), reported together.
    #[arg(required = true, value_name = "SWEEP")]
    sweeps: Vec<PathBuf>,
    /// Environment steps of the tables, comma-separated [default: each run's last evaluation].
    #[arg(long, value_delimiter = ',')]
    steps: Vec<usize>,
    /// Which success rate: eval (greedy, fixed episodes), train (ε-greedy, last 100 episodes)
    /// or held-out (greedy, held-out goals).
    #[arg(long, default_value = "eval")]
    metric: String,
    /// Where report.md and the figures go [default: SWEEP/report; needed with several sweeps].
    #[arg(long)]
    out: Option<PathBuf>,
    /// What to write, comma-separated: md (report.md and figures), csv (results.csv, tidy: run,
    /// benchmark, method, seed, step, metric, value), latex (table1.tex, Table I as a tabular).
    #[arg(long, value_delimiter = ',', default_value = "md")]
    format: Vec<String>,
}

pub fn run(args: ReportArgs) -> Result<ExitCode> {
    let metric = Metric::parse(&args.metric)?;
    let out = match (args.out, args.sweeps.as_slice()) {
        (Some(out), _) => out,
        (None, [sweep]) => sweep.join("report"),
        (None, _) => return Err(anyhow!("a report of {} sweeps needs --out DIR", args.sweeps.len())),
    };
    let formats = args.format.iter().map(|f| Format::parse(f)).collect::<Result<Vec<_>, _>>()?;
    let sweeps: Vec<SweepDir> = args.sweeps.iter().map(SweepDir::new).collect();
    let options = ReportOptions { steps: args.steps, metric, out, formats };
    let written = write_report(&sweeps, &options)?;
    if let Some(report) = &written.report {
        println!("wrote {} and {} figures beside it", report.display(), written.figures.len());
    }
    for table in &written.tables {
        println!("wrote {}", table.display());
    }
    Ok(ExitCode::SUCCESS)
}
