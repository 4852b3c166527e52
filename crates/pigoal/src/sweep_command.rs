//! `pigoal sweep`: the cross product of runs, J at a time as separate `pigoal train`
//! processes, each in its own run directory with its own log.

use std::fs;
use std::path::PathBuf;
use std::process::{Command, ExitCode, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Result, anyhow, bail};
use clap::Args;
use pigoal_experiment::sweep::{PlannedRun, RunProgress, SweepDir, SweepSpec, parse_grid, parse_seeds};

use crate::train_command::DeviceChoice;

#[derive(Args)]
pub struct SweepArgs {
    /// Benchmarks, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "object-manipulation")]
    envs: Vec<String>,
    /// Presets, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "tiny")]
    presets: Vec<String>,
    /// Methods, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "pi-goal,dqn")]
    methods: Vec<String>,
    /// Seeds: 0..10 (10 excluded), 0..=9, or a list 1,4,9.
    #[arg(long, default_value = "0..3")]
    seeds: String,
    /// One more dimension over any config key, e.g. `--grid beta=0,0.001,0.01` (repeatable).
    #[arg(long = "grid", value_name = "KEY=V1,V2,…")]
    grid: Vec<String>,
    /// Environment steps of every run [default: the config's].
    #[arg(long)]
    steps: Option<usize>,
    /// A base TOML config of every run.
    #[arg(long, value_name = "FILE.toml")]
    config: Option<PathBuf>,
    /// Override a configuration key of every run (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Runs at a time, each its own process.
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// The sweep directory: manifest.tsv and runs/NAME/ for each run.
    #[arg(long)]
    out: PathBuf,
    /// List what would run, and run nothing.
    #[arg(long)]
    dry_run: bool,
    /// Where the networks run.
    #[arg(long, value_enum, default_value_t = DeviceChoice::Flex)]
    device: DeviceChoice,
}

impl SweepArgs {
    fn spec(&self) -> Result<SweepSpec> {
        Ok(SweepSpec {
            envs: self.envs.clone(),
            presets: self.presets.clone(),
            methods: self.methods.clone(),
            seeds: parse_seeds(&self.seeds).map_err(|e| anyhow!(e))?,
            grid: self
                .grid
                .iter()
                .map(|g| parse_grid(g))
                .collect::<Result<_, _>>()
                .map_err(|e| anyhow!(e))?,
            steps: self.steps,
            sets: self.overrides.clone(),
            config: self.config.clone(),
        })
    }
}

pub fn run(args: SweepArgs) -> Result<ExitCode> {
    if args.jobs == 0 {
        bail!("--jobs 0 cannot work (accepted 1 or more)");
    }
    let spec = args.spec()?;
    let runs = spec.runs();
    // Every run's configuration is checked before anything runs or is written.
    let configs = runs
        .iter()
        .map(|run| spec.config_of(run).map_err(|e| anyhow!("run {}: {e}", run.name)))
        .collect::<Result<Vec<_>>>()?;
    let sweep = SweepDir::new(&args.out);
    if args.dry_run {
        println!("{} runs in {}:", runs.len(), args.out.display());
        for run in &runs {
            let action = match sweep.progress(run) {
                RunProgress::Finished => "skip (finished)",
                RunProgress::Started | RunProgress::Failed => "resume",
                RunProgress::Pending => "start",
            };
            println!("  {action:<16} {}", run.name);
        }
        return Ok(ExitCode::SUCCESS);
    }
    sweep.prepare(&runs, &configs).map_err(|e| anyhow!(e))?;
    let todo: Vec<&PlannedRun> =
        runs.iter().filter(|run| sweep.progress(run) != RunProgress::Finished).collect();
    println!(
        "sweep {}: {} runs, {} finished already, {} to run, {} at a time",
        args.out.display(),
        runs.len(),
        runs.len() - todo.len(),
        todo.len(),
        args.jobs
    );
    let exe = std::env::current_exe()?;
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let failures = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..args.jobs.min(todo.len()) {
            scope.spawn(|| {
                while let Some(run) = todo.get(next.fetch_add(1, Ordering::SeqCst)) {
                    let outcome = train(&exe, &sweep, run, args.device);
                    let count = done.fetch_add(1, Ordering::SeqCst) + 1;
                    match outcome {
                        Ok(()) => println!("[{count}/{}] finished {}", todo.len(), run.name),
                        Err(reason) => {
                            println!("[{count}/{}] FAILED {}: {reason}", todo.len(), run.name);
                            failures
                                .lock()
                                .unwrap_or_else(|p| p.into_inner())
                                .push((run.name.clone(), reason));
                        }
                    }
                }
            });
        }
    });
    let failures = failures.into_inner().unwrap_or_else(|p| p.into_inner());
    if failures.is_empty() {
        println!("all {} runs finished; `pigoal report {}` tabulates them", runs.len(), args.out.display());
        return Ok(ExitCode::SUCCESS);
    }
    println!("{} of {} runs failed:", failures.len(), todo.len());
    for (name, reason) in &failures {
        println!("  {name}: {reason}");
    }
    Ok(ExitCode::FAILURE)
}

/// Runs (or resumes) one run as its own process, its output appended to its train.log.
fn train(
    exe: &std::path::Path,
    sweep: &SweepDir,
    run: &PlannedRun,
    device: DeviceChoice,
) -> Result<(), String> {
    let run_dir = sweep.run_dir(run);
    let log_path = run_dir.log_path();
    let log = fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .map_err(|e| format!("cannot open {}: {e}", log_path.display()))?;
    let log_err = log.try_clone().map_err(|e| e.to_string())?;
    let status = Command::new(exe)
        .arg("train")
        .arg("--config")
        .arg(run_dir.config_path())
        .arg("--out")
        .arg(run_dir.path())
        .arg("--resume")
        .arg("--device")
        .arg(device.name())
        .stdin(Stdio::null())
        .stdout(log)
        .stderr(log_err)
        .status()
        .map_err(|e| format!("cannot start {}: {e}", exe.display()))?;
    if status.success() {
        return Ok(());
    }
    let tail = fs::read_to_string(&log_path).unwrap_or_default();
    let last: Vec<&str> = tail.lines().rev().take(3).collect();
    let code = status.code().map_or("a signal".to_string(), |c| format!("status {c}"));
    Err(format!(
        "exit {code}; log {}: {}",
        log_path.display(),
        last.into_iter().rev().collect::<Vec<_>>().join(" / ")
    ))
}
