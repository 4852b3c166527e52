//! `pigoal report`: Table I, the IQM with its interval, the probability of improvement, and the
//! figures of one or more sweeps.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Result, anyhow};
use clap::Args;
use pigoal_experiment::sweep::SweepDir;
use pigoal_report::{Format, Metric, PaperColumn, ReportOptions, TableStep, write_report};

#[derive(Args)]
pub struct ReportArgs {
    /// The sweep directories (of `pigoal sweep`), reported together.
    #[arg(required = true, value_name = "SWEEP")]
    sweeps: Vec<PathBuf>,
    /// Environment steps of the tables, comma-separated [default: each run's last evaluation].
    #[arg(long, value_delimiter = ',', conflicts_with = "fractions")]
    steps: Vec<usize>,
    /// Tables at fractions of each run's planned steps instead, comma-separated: 2/3,1 reads
    /// runs that go to B2 = 1.5 × B1 at B1 and at B2, whatever each benchmark's budget.
    #[arg(long, value_delimiter = ',')]
    fractions: Vec<String>,
    /// The paper's Table I column to set beside each table, comma-separated in the tables'
    /// order: 1M or 5M (e.g. --fractions 2/3,1 --paper 1M,5M).
    #[arg(long, value_delimiter = ',')]
    paper: Vec<String>,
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
    /// The methods, as the tables name them, that the probability of improvement measures every
    /// other against, comma-separated, one table each (e.g. --reference "pi-goal,pi-goal
    /// beta=0.01") [default: pi-goal].
    #[arg(long, value_delimiter = ',')]
    reference: Vec<String>,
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
    let tables = if args.fractions.is_empty() {
        args.steps.into_iter().map(TableStep::At).collect()
    } else {
        args.fractions.iter().map(|f| TableStep::parse_fraction(f)).collect::<Result<Vec<_>, _>>()?
    };
    let paper = args.paper.iter().map(|p| PaperColumn::parse(p)).collect::<Result<Vec<_>, _>>()?;
    let options = ReportOptions { tables, paper, metric, out, formats, references: args.reference };
    let written = write_report(&sweeps, &options)?;
    if let Some(report) = &written.report {
        println!("wrote {} and {} figures beside it", report.display(), written.figures.len());
    }
    for table in &written.tables {
        println!("wrote {}", table.display());
    }
    Ok(ExitCode::SUCCESS)
}
