//! `pigoal sweep`: the flags of a sweep, handed to the local launcher
//! ([`pigoal_experiment::launcher`]) or submitted to Slurm as one job array
//! ([`pigoal_experiment::slurm`]); `pigoal sweep status` prints where each run stands, and
//! `pigoal sweep task` is the step a Slurm array task runs for one run.

use std::collections::BTreeMap;
use std::fs;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, Subcommand, ValueEnum};
use pigoal_experiment::launcher::{LaunchObserver, Launcher, cores, threads_per_run, train_one};
use pigoal_experiment::run_dir::{count_states, this_machine};
use pigoal_experiment::slurm::{self, JobArray, SlurmOptions, Submission, TaskState};
use pigoal_experiment::sweep::{
    MeasuredSpeeds, PlannedRun, SlurmView, Standing, SweepDir, SweepSpec, parse_grid, parse_seeds, standing,
};
use pigoal_experiment::{Method, RunConfig, RunDir, RunState};

use crate::device::DeviceChoice;
use crate::stop_signals::StopSignals;
use crate::sweep_progress::{SweepProgress, duration};

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    command: Option<SweepCommand>,
    /// Benchmarks, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "object-manipulation")]
    envs: Vec<String>,
    /// Presets, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "tiny")]
    presets: Vec<String>,
    /// Methods, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "pi-goal,dqn", value_parser = Method::parse)]
    methods: Vec<Method>,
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
    /// Runs at a time, each its own process with cores / jobs threads [default: the cores].
    #[arg(long, default_value_t = cores())]
    jobs: usize,
    /// The sweep directory: manifest.tsv and runs/NAME/ for each run.
    #[arg(long)]
    out: Option<PathBuf>,
    /// List what would run and estimate its machine-hours from measured speeds; run nothing.
    #[arg(long)]
    dry_run: bool,
    /// --dry-run: also take speeds from the runs under DIR (a run, a sweep such as a short
    /// pilot, or a folder of sweeps), before the table shipped with pigoal (repeatable).
    #[arg(long, value_name = "DIR", requires = "dry_run")]
    speeds_from: Vec<PathBuf>,
    /// Where the networks run.
    #[arg(long, value_enum, default_value_t = DeviceChoice::Flex)]
    device: DeviceChoice,
    /// Where the runs run: here, --jobs at a time, or on Slurm as one job array.
    #[arg(long, value_enum, default_value_t = Backend::Local)]
    backend: Backend,
    #[command(flatten)]
    slurm: SlurmArgs,
    /// Slurm: submit again only the runs of the sweep in --out that failed or are missing
    /// (the sweep is read from its manifest; Slurm flags given here override the script's).
    #[arg(long)]
    resubmit_failed: bool,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Backend {
    Local,
    Slurm,
}

/// The job array's `#SBATCH` options (`--backend slurm`).
#[derive(Args)]
struct SlurmArgs {
    /// Slurm partition.
    #[arg(long, help_heading = "Slurm")]
    partition: Option<String>,
    /// Time limit of each task, e.g. 04:00:00 (a task that runs out resumes when resubmitted).
    #[arg(long, value_name = "HH:MM:SS", help_heading = "Slurm")]
    time: Option<String>,
    /// CPUs of each task.
    #[arg(long, help_heading = "Slurm")]
    cpus_per_task: Option<usize>,
    /// Generic resources of each task, e.g. gpu:1.
    #[arg(long, help_heading = "Slurm")]
    gres: Option<String>,
    /// At most K tasks at once.
    #[arg(long, value_name = "K", help_heading = "Slurm")]
    max_parallel: Option<usize>,
    /// Any other sbatch option, one #SBATCH line each, e.g. --sbatch-arg=--mem=8G (repeatable).
    #[arg(long = "sbatch-arg", value_name = "OPTION", allow_hyphen_values = true, help_heading = "Slurm")]
    sbatch_args: Vec<String>,
}

impl SlurmArgs {
    fn options(&self) -> SlurmOptions {
        SlurmOptions {
            partition: self.partition.clone(),
            time: self.time.clone(),
            cpus_per_task: self.cpus_per_task,
            gres: self.gres.clone(),
            max_parallel: self.max_parallel,
            extra: self.sbatch_args.clone(),
        }
    }
}

#[derive(Subcommand)]
enum SweepCommand {
    /// Where each run of a sweep stands: pending, queued, running, interrupted, finished or
    /// failed.
    Status {
        /// The sweep directory.
        dir: PathBuf,
    },
    /// Run (or resume) run INDEX of a sweep's manifest, and record how it ended: what each
    /// Slurm array task runs.
    Task {
        /// The sweep directory.
        dir: PathBuf,
        /// The run's line in manifest.tsv (its first column).
        index: usize,
        /// Where the networks run.
        #[arg(long, value_enum, default_value_t = DeviceChoice::Flex)]
        device: DeviceChoice,
    },
}

impl SweepArgs {
    fn spec(&self) -> Result<SweepSpec> {
        Ok(SweepSpec {
            envs: self.envs.clone(),
            presets: self.presets.clone(),
            methods: self.methods.clone(),
            seeds: parse_seeds(&self.seeds)?,
            grid: self.grid.iter().map(|g| parse_grid(g)).collect::<Result<_, _>>()?,
            steps: self.steps,
            sets: self.overrides.clone(),
            config: self.config.clone(),
        })
    }
}

pub fn run(args: SweepArgs) -> Result<ExitCode> {
    match args.command {
        Some(SweepCommand::Status { dir }) => return status(&SweepDir::new(dir)),
        Some(SweepCommand::Task { dir, index, device }) => return task(&SweepDir::new(dir), index, device),
        None => {}
    }
    let options = args.slurm.options();
    if args.backend == Backend::Local && (options != SlurmOptions::default() || args.resubmit_failed) {
        bail!("the Slurm flags (--partition, --time, --resubmit-failed, …) need --backend slurm");
    }
    options.validate()?;
    if args.jobs == 0 {
        bail!("--jobs 0 cannot work (accepted 1 or more)");
    }
    let Some(out) = args.out.clone() else {
        bail!("--out DIR is needed: the sweep directory (or `pigoal sweep status DIR`)");
    };
    let sweep = SweepDir::new(&out);
    if args.resubmit_failed {
        return submit_to_slurm(&args, &sweep, &sweep.read_manifest()?, &options);
    }
    let spec = args.spec()?;
    let runs = spec.runs();
    // Every run's configuration is checked before anything runs or is written.
    let configs = runs
        .iter()
        .map(|run| spec.config_of(run).map_err(|e| anyhow!("run {}: {e}", run.name)))
        .collect::<Result<Vec<_>>>()?;
    if args.backend == Backend::Slurm && !args.dry_run {
        sweep.prepare(&runs, &configs)?;
        return submit_to_slurm(&args, &sweep, &runs, &options);
    }
    if args.dry_run {
        return dry_run(&args, &sweep, &runs, &configs);
    }
    sweep.prepare(&runs, &configs)?;
    // One launcher per sweep directory: a second would start the runs the first is running.
    let _lock = RunDir::new(sweep.path()).lock()?;
    let todo: Vec<&PlannedRun> = runs.iter().filter(|run| sweep.state(run) != RunState::Finished).collect();
    let threads = threads_per_run(args.jobs);
    println!(
        "sweep {}: {} runs, {} finished already, {} to run, {} at a time with {}",
        out.display(),
        runs.len(),
        runs.len() - todo.len(),
        todo.len(),
        args.jobs,
        threads.map_or("RAYON_NUM_THREADS threads each".to_string(), |t| format!("{t} threads each"))
    );
    let launcher = Launcher {
        pigoal: std::env::current_exe()?,
        device: args.device.name().to_string(),
        jobs: args.jobs,
        threads,
    };
    let progress = SweepProgress::new(todo.len(), args.jobs, StopSignals::catch()?);
    let failures = launcher.run(&sweep, &todo, &progress);
    progress.finish();
    if let Some(signal) = progress.stop() {
        let interrupted = failures.iter().filter(|(_, failure)| failure.interrupted).count();
        eprintln!(
            "sweep {} stopped by {}: {interrupted} running runs checkpointed and interrupted, no further run started; `pigoal sweep` with the same flags resumes it",
            out.display(),
            StopSignals::name(signal)
        );
        return Ok(ExitCode::from(StopSignals::exit_status(signal)));
    }
    if failures.is_empty() {
        println!("all {} runs finished; `pigoal report {}` tabulates them", runs.len(), out.display());
        return Ok(ExitCode::SUCCESS);
    }
    println!("{} of {} runs failed:", failures.len(), todo.len());
    for (run, failure) in &failures {
        println!("  {}: {failure}", run.name);
    }
    Ok(ExitCode::FAILURE)
}

/// The speeds `bench/measure-speeds.sh` measured, one thread per run, each on the machine its
/// `# machine: ` line names; the first is the one a machine none of them names falls back on.
const SHIPPED_SPEEDS: [(&str, &str); 2] = [
    ("measured_speeds/intel-xeon.tsv", include_str!("measured_speeds/intel-xeon.tsv")),
    ("measured_speeds/amd-epyc.tsv", include_str!("measured_speeds/amd-epyc.tsv")),
];

/// The shipped table measured on `machine`, or the first where none was; and whether it was.
/// 2-core machines were measured 2.2-3.6 times apart (docs/performance.md), so the machine's
/// own table is the better guess.
fn shipped_speeds(machine: &str) -> Result<(MeasuredSpeeds, bool)> {
    let mut tables = Vec::new();
    for (name, text) in SHIPPED_SPEEDS {
        tables.push(MeasuredSpeeds::parse_table(text).context(name)?);
    }
    match tables.iter().position(|table| table.machine() == Some(machine)) {
        Some(index) => Ok((tables.swap_remove(index), true)),
        None => Ok((tables.swap_remove(0), false)),
    }
}

/// `--dry-run`: what each run would do and how long it should take, from the speeds this
/// sweep's own runs, any `--speeds-from` runs and the shipped table have measured.
fn dry_run(
    args: &SweepArgs,
    sweep: &SweepDir,
    runs: &[PlannedRun],
    configs: &[RunConfig],
) -> Result<ExitCode> {
    let mut speeds = MeasuredSpeeds::default();
    let mut measured_runs = speeds.add_runs_under(sweep.path());
    for dir in &args.speeds_from {
        let found = speeds.add_runs_under(dir);
        if found == 0 {
            bail!(
                "--speeds-from {}: no run there has written metrics yet (accepted: a run, a sweep or a folder of sweeps)",
                dir.display()
            );
        }
        measured_runs += found;
    }
    let machine = this_machine();
    let (shipped, of_this_machine) = shipped_speeds(&machine)?;
    let measured_here = speeds.clone();
    let speeds = speeds.or(&shipped);
    println!("{} runs in {}:", runs.len(), sweep.path().display());
    let (mut seconds, mut unmeasured, mut from_table) = (0.0, Vec::new(), 0);
    for (run, config) in runs.iter().zip(configs) {
        let (action, done) = match sweep.run_dir(run).read_status() {
            Some(status) if status.state == RunState::Finished => ("skip (finished)", config.steps),
            Some(status) => ("resume", status.env_steps.min(config.steps)),
            None => ("start", 0),
        };
        let left = config.steps - done;
        if left > 0 && measured_here.of(run).is_none() && shipped.of(run).is_some() {
            from_table += 1;
        }
        let time = match speeds.of(run) {
            _ if left == 0 => String::new(),
            Some((sps, borrowed)) => {
                seconds += left as f64 / sps;
                let from = borrowed.map_or(String::new(), |base| format!(" at {base}'s speed"));
                format!("{left} steps, ~{}{from}", duration(left as f64 / sps))
            }
            None => {
                unmeasured.push(run.name.as_str());
                format!("{left} steps, no measured speed")
            }
        };
        println!("  {action:<16} {:<48} {time}", run.name);
    }
    let jobs = args.jobs.min(runs.len()).max(1);
    let table_machine = shipped.machine().unwrap_or("an unnamed machine");
    println!(
        "estimate: {:.2} run-hours, so about {} of wall clock at --jobs {} ({:.2} machine-hours); speeds from {measured_runs} runs measured here and, for {from_table} of {}, the table shipped with pigoal ({table_machine}, one thread per run)",
        seconds / 3600.0,
        duration(seconds / jobs as f64),
        args.jobs,
        seconds / jobs as f64 / 3600.0,
        runs.len()
    );
    if from_table > 0 && !of_this_machine {
        println!(
            "this machine is {machine}, not the table's, and 2-core machines were measured 2.2-3.6 times apart (docs/performance.md): a pilot sweep (--steps 3000 --seeds 0) passed to --speeds-from measures this one"
        );
    }
    if !unmeasured.is_empty() {
        println!(
            "{} runs have no measured speed and are not in the estimate (first: {}); a short pilot sweep (--steps 2000 --seeds 0) measures them for --speeds-from",
            unmeasured.len(),
            unmeasured[0]
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// Submits the runs that are neither finished nor queued or running as one job array, after
/// writing its script; a sweep still queued or running is not submitted twice.
fn submit_to_slurm(
    args: &SweepArgs,
    sweep: &SweepDir,
    runs: &[PlannedRun],
    options: &SlurmOptions,
) -> Result<ExitCode> {
    let dir = fs::canonicalize(sweep.path())
        .with_context(|| format!("{} is not a sweep directory", sweep.path().display()))?;
    let script_path = JobArray::script_path(&dir);
    if args.resubmit_failed {
        if !script_path.exists() {
            bail!(
                "{} has no sweep.sbatch: --resubmit-failed needs a sweep submitted with --backend slurm",
                dir.display()
            );
        }
    } else {
        let array = JobArray {
            sweep_dir: dir.clone(),
            pigoal: std::env::current_exe()?,
            device: args.device.name(),
            runs: runs.len(),
            options: options.clone(),
        };
        let script = array.script()?;
        fs::create_dir_all(dir.join("slurm"))?;
        pigoal_experiment::run_dir::write_atomically(&script_path, script.as_bytes())
            .with_context(|| format!("cannot write {}", script_path.display()))?;
    }
    let standings = standings(sweep, runs)?;
    let todo: Vec<usize> = standings
        .iter()
        .enumerate()
        .filter(|(_, s)| matches!(s.state, RunState::Failed | RunState::Interrupted | RunState::Pending))
        .map(|(index, _)| index)
        .collect();
    if todo.is_empty() {
        println!(
            "nothing to submit in {}: {}",
            dir.display(),
            count_states(standings.iter().map(|s| s.state))
        );
        return Ok(ExitCode::SUCCESS);
    }
    let overrides = if args.resubmit_failed { options.clone() } else { SlurmOptions::default() };
    let job = slurm::submit(&script_path, &todo, options.max_parallel, &overrides)?;
    let array = slurm::array_spec(&todo, None);
    let submitted =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    slurm::record_submission(&dir, &Submission { job: job.clone(), array: array.clone(), submitted })
        .with_context(|| format!("job {job} was submitted, but"))?;
    println!(
        "submitted job {job}: {} of {} runs (array {array}); `pigoal sweep status {}` follows them",
        todo.len(),
        runs.len(),
        sweep.path().display()
    );
    println!("{job}");
    Ok(ExitCode::SUCCESS)
}

/// Where every run stands, from its status file and from Slurm where the sweep was submitted.
fn standings(sweep: &SweepDir, runs: &[PlannedRun]) -> Result<Vec<Standing>> {
    let submissions = slurm::read_submissions(sweep.path())?;
    let tasks = if submissions.is_empty() { None } else { Some(slurm::task_states(&submissions)?) };
    Ok(standings_by(sweep, runs, tasks.as_ref()))
}

/// Where every run stands, given Slurm's task states (`None`: the status files alone).
fn standings_by(
    sweep: &SweepDir,
    runs: &[PlannedRun],
    tasks: Option<&BTreeMap<usize, TaskState>>,
) -> Vec<Standing> {
    runs.iter()
        .enumerate()
        .map(|(index, run)| {
            let view = tasks.map_or(SlurmView::Unknown, |tasks| SlurmView::Known(tasks.get(&index)));
            standing(sweep.run_dir(run).read_status().as_ref(), view)
        })
        .collect()
}

/// `pigoal sweep status DIR`.
fn status(sweep: &SweepDir) -> Result<ExitCode> {
    let runs = sweep.read_manifest()?;
    let standings = match standings(sweep, &runs) {
        Ok(standings) => standings,
        Err(error) => {
            // Slurm cannot be asked: the status files still say most of it.
            eprintln!("note: {error:#}; the states below are the status files' alone");
            standings_by(sweep, &runs, None)
        }
    };
    let width = runs.iter().map(|r| r.name.len()).max().unwrap_or(3).max(3);
    println!("{:>5}  {:<width$}  {:<11}  detail", "index", "run", "state");
    for (index, (run, standing)) in runs.iter().zip(&standings).enumerate() {
        let detail = match (&standing.why, standing.state) {
            (Some(why), _) => why.clone(),
            (None, RunState::Running | RunState::Finished) => sweep
                .run_dir(run)
                .read_status()
                .map_or(String::new(), |s| format!("{} env steps", s.env_steps)),
            (None, _) => String::new(),
        };
        println!("{index:>5}  {:<width$}  {:<11}  {detail}", run.name, standing.state);
    }
    println!("{} runs: {}", runs.len(), count_states(standings.iter().map(|s| s.state)));
    Ok(ExitCode::SUCCESS)
}

/// `pigoal sweep task DIR INDEX`: one run, with the exit status of its `pigoal train`.
fn task(sweep: &SweepDir, index: usize, device: DeviceChoice) -> Result<ExitCode> {
    let runs = sweep.read_manifest()?;
    let Some(run) = runs.get(index) else {
        bail!(
            "index {index} is not in {}'s manifest (accepted: 0 to {})",
            sweep.path().display(),
            runs.len().saturating_sub(1)
        );
    };
    // Slurm signals every process of the task itself (scancel, the time limit), so the run
    // hears it without this process forwarding a second one.
    match train_one(&std::env::current_exe()?, sweep, run, &device.name(), None, &|| None) {
        Ok(()) => {
            println!("finished {}", run.name);
            Ok(ExitCode::SUCCESS)
        }
        Err(failure) => {
            eprintln!("FAILED {}: {}", run.name, failure.message());
            Ok(ExitCode::from(failure.exit_code.and_then(|c| u8::try_from(c).ok()).unwrap_or(1)))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_machine_gets_its_own_shipped_table_and_another_the_first() {
        let run = PlannedRun {
            name: "object-search-small-dqn-s0".into(),
            env: "object-search".into(),
            preset: "small".into(),
            method: Method::Dqn,
            seed: 0,
            grid: vec![],
        };
        let (epyc, matched) = shipped_speeds("AMD EPYC, 2 cores").unwrap();
        assert!(matched);
        assert_eq!(epyc.of(&run), Some((755.4, None)));
        let (fallback, matched) = shipped_speeds("Some CPU, 8 cores").unwrap();
        assert!(!matched);
        assert_eq!(fallback.machine(), Some("Intel(R) Xeon(R) Processor @ 2.00GHz, 2 cores"));
        assert_eq!(fallback.of(&run), Some((45.1, None)));
    }
}
