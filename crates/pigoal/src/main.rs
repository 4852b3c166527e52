//! `pigoal`: the command line of pigoal, sample-efficient goal-conditioned RL with PI-Goal.
//!
//! Every error ends with one line on stderr; a user error (an unknown name, a bad flag or
//! value, a file that does not read) names the bad value and what is accepted. The exit
//! statuses (docs/experiments.md, "Exit statuses"): 0 done, 1 a run that failed (a NaN, a
//! divergence, a full disk), 2 a usage or input error, 3 a run that cannot be resumed (a
//! corrupt or foreign checkpoint, or result files that disagree with it), 128 + N stopped by
//! signal N after a checkpoint.

mod collect_command;
mod device;
mod embed_command;
mod env_commands;
mod eval_command;
mod report_command;
mod saved_run;
mod stop_signals;
mod sweep_command;
mod sweep_progress;
mod train_command;
mod viz_command;
mod world_args;

use std::process::ExitCode;

use clap::error::{ContextKind, ContextValue, ErrorKind};
use clap::{CommandFactory, Parser, Subcommand};
use pigoal_experiment::{CheckpointError, ResumeError, RunError, RunFilesError, TrainError};

/// mimalloc instead of glibc's malloc: a training round allocates and frees a few hundred
/// tensors of up to a few MB each, which glibc hands back to the kernel and faults in again
/// (`brk` trims and page faults took about a tenth of a DQN run's time under perf; measured in
/// docs/performance.md).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// `pigoal --version`: the version and the git commit of the build, as provenance.json has them.
const VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), " (commit ", env!("PIGOAL_GIT_COMMIT"), ")");

/// Sample-efficient goal-conditioned reinforcement learning with PI-Goal.
#[derive(Parser)]
#[command(name = "pigoal", version = VERSION, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Inspect, check and benchmark the environments.
    Env {
        #[command(subcommand)]
        command: env_commands::EnvCommand,
    },
    /// Embed texts (one per line) with SBERT all-MiniLM-L6-v2, as the text-goal benchmarks do.
    Embed(embed_command::EmbedArgs),
    /// Train an agent on a benchmark into a run directory (config, metrics, evaluations, checkpoints).
    Train(train_command::TrainArgs),
    /// Evaluate a saved agent greedily, per goal; prints a table and writes JSON.
    Eval(eval_command::EvalArgs),
    /// Record trajectories (random, or a saved agent's) to pre-train ψ on (`train --pretrain-psi`).
    Collect(collect_command::CollectArgs),
    /// Run the cross product of benchmarks, presets, methods, seeds and a grid, J at a time.
    Sweep(sweep_command::SweepArgs),
    /// Tabulate and plot a sweep: Table I, IQM with 95% intervals, learning curves, β and ablations.
    Report(report_command::ReportArgs),
    /// Plot what an agent learned.
    Viz {
        #[command(subcommand)]
        command: viz_command::VizCommand,
    },
}

/// A run that failed: a NaN or a divergence while training, or a failure of the machine
/// rather than of the input (a full disk, a quota, a read-only filesystem).
const RUN_FAILED: u8 = 1;
/// A bad command line, config, name, value or input file.
const USER_ERROR: u8 = 2;
/// A run that cannot be resumed as it is: corrupt or foreign checkpoints, or result files
/// that disagree with its checkpoint.
const CANNOT_RESUME: u8 = 3;

/// The exit status of an error that reached `main`, by the types in its chain.
fn exit_status(error: &anyhow::Error) -> u8 {
    use std::io::ErrorKind::*;
    let cannot_resume = error.chain().any(|e| {
        e.is::<CheckpointError>()
            || e.is::<ResumeError>()
            || e.is::<RunFilesError>()
            || e.downcast_ref::<TrainError>().is_some_and(TrainError::cannot_resume)
            || e.downcast_ref::<RunError>().is_some_and(RunError::cannot_resume)
    });
    let disk_failed = error.chain().filter_map(io_error).any(|e| {
        matches!(e.kind(), StorageFull | QuotaExceeded | FileTooLarge | ReadOnlyFilesystem | WriteZero)
    });
    if cannot_resume {
        CANNOT_RESUME
    } else if disk_failed {
        RUN_FAILED
    } else {
        USER_ERROR
    }
}

/// The I/O error a link of an error chain is: an `io::Error`, or the one a transparent
/// `TrainError::Io` or `RunError` holds (transparent, so it is not a source of its own).
fn io_error<'a>(e: &'a (dyn std::error::Error + 'static)) -> Option<&'a std::io::Error> {
    if let Some(run) = e.downcast_ref::<RunError>() {
        return run.io();
    }
    match e.downcast_ref::<TrainError>() {
        Some(TrainError::Io(io)) => Some(io),
        _ => e.downcast_ref::<std::io::Error>(),
    }
}

fn main() -> ExitCode {
    quit_quietly_on_closed_pipe();
    configure_candle_threads();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(error) if matches!(error.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) => {
            let _ = error.print();
            return ExitCode::SUCCESS;
        }
        Err(error) if error.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            let _ = error.print();
            return ExitCode::from(USER_ERROR);
        }
        Err(error) => {
            eprintln!("{}", one_line(&error));
            return ExitCode::from(USER_ERROR);
        }
    };
    let result = match cli.command {
        Command::Embed(args) => embed_command::run(args),
        Command::Env { command } => env_commands::run(command),
        Command::Train(args) => train_command::run(args),
        Command::Eval(args) => eval_command::run(args),
        Command::Collect(args) => collect_command::run(args),
        Command::Sweep(args) => sweep_command::run(args),
        Command::Report(args) => report_command::run(args),
        Command::Viz { command } => viz_command::run(command),
    };
    match result {
        Ok(code) => code,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::from(exit_status(&error))
        }
    }
}

/// `pigoal env list | head -3` ends pigoal the way it ends other Unix tools, instead of a panic
/// in `println!` once the reader has gone.
fn quit_quietly_on_closed_pipe() {
    #[cfg(unix)]
    // SAFETY: restoring the default action of one signal, before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// pigoal-text runs its batches in parallel on rayon's threads; candle's own pool for
/// element-wise ops would spin against them (measured on 2 cores: 960 against 560 texts/s).
/// A user's own CANDLE_NUM_THREADS wins.
fn configure_candle_threads() {
    if std::env::var_os("CANDLE_NUM_THREADS").is_none() {
        // SAFETY: the first thing main does, before any other thread exists.
        unsafe { std::env::set_var("CANDLE_NUM_THREADS", "1") };
    }
}

/// Clap's error as one line: its first line, then the accepted values or where to find them.
fn one_line(error: &clap::Error) -> String {
    let rendered = error.render().to_string();
    let missing = match (error.kind(), error.get(ContextKind::InvalidArg)) {
        (ErrorKind::MissingRequiredArgument, Some(ContextValue::Strings(args))) => {
            Some(format!("error: missing {}", args.join(", ")))
        }
        _ => None,
    };
    let first =
        missing.as_deref().unwrap_or(rendered.lines().next().unwrap_or("error: invalid command line"));
    let values = |kind| match error.get(kind) {
        Some(ContextValue::Strings(values)) => Some(values.join(", ")),
        Some(ContextValue::String(value)) => Some(value.clone()),
        _ => None,
    };
    let mut notes = Vec::new();
    if let Some(suggestion) =
        values(ContextKind::SuggestedArg).or_else(|| values(ContextKind::SuggestedSubcommand))
    {
        notes.push(format!("did you mean {suggestion}?"));
    }
    let accepted = match error.kind() {
        ErrorKind::InvalidSubcommand => Some(subcommands_at(std::env::args().skip(1)).join(", ")),
        _ => values(ContextKind::ValidValue),
    };
    match accepted {
        Some(accepted) => notes.push(format!("accepted: {accepted}")),
        None => notes.push("--help lists the accepted ones".to_string()),
    }
    format!("{first} ({})", notes.join("; "))
}

/// The subcommands of the deepest command that `args` name.
fn subcommands_at(args: impl Iterator<Item = String>) -> Vec<String> {
    let mut command = Cli::command();
    for arg in args {
        match command.find_subcommand(&arg) {
            Some(sub) => command = sub.clone(),
            None => break,
        }
    }
    command.get_subcommands().map(|c| c.get_name().to_string()).filter(|name| name != "help").collect()
}

#[cfg(test)]
mod tests {
    use std::io::{Error, ErrorKind};
    use std::path::PathBuf;

    use pigoal_experiment::FileError;

    use super::*;

    #[test]
    fn the_exit_status_follows_the_errors_type() {
        let full = || Error::from(ErrorKind::StorageFull);
        let written = FileError { action: "write", path: PathBuf::from("m.csv"), source: full() };
        assert_eq!(exit_status(&anyhow::Error::from(written)), RUN_FAILED);
        assert_eq!(exit_status(&anyhow::Error::from(TrainError::Io(full()))), RUN_FAILED);
        let corrupt = CheckpointError {
            path: PathBuf::from("step.safetensors"),
            reason: "truncated".into(),
            cause: None,
        };
        assert_eq!(exit_status(&anyhow::Error::from(corrupt).context("resume")), CANNOT_RESUME);
        assert_eq!(exit_status(&anyhow::Error::from(TrainError::Resume("x".into()))), CANNOT_RESUME);
        assert_eq!(exit_status(&anyhow::anyhow!("unknown method 'sac'")), USER_ERROR);
        assert_eq!(exit_status(&anyhow::Error::from(Error::from(ErrorKind::NotFound))), USER_ERROR);
        // The same errors as a run's owner returns them.
        let run = |error: RunError| exit_status(&anyhow::Error::from(error));
        assert_eq!(run(RunError::Train(TrainError::Io(full()))), RUN_FAILED);
        assert_eq!(run(RunError::Write { path: PathBuf::from("config.toml"), source: full() }), RUN_FAILED);
        assert_eq!(run(RunError::Io(full())), RUN_FAILED);
        assert_eq!(run(RunError::Train(TrainError::Resume("x".into()))), CANNOT_RESUME);
        let restored = pigoal_envs::RestoreError("4 environments, not 2".into());
        assert_eq!(run(RunError::Train(TrainError::Environments(restored))), CANNOT_RESUME);
        let foreign = ResumeError::Foreign { checkpoint: PathBuf::from("c"), dir: PathBuf::from("d") };
        assert_eq!(run(RunError::Resume(foreign)), CANNOT_RESUME);
        assert_eq!(run(RunError::HoldsRun { dir: PathBuf::from("runs/x") }), USER_ERROR);
    }
}
