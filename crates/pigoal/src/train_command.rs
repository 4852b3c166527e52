//! `pigoal train`: train one agent on one benchmark into a run directory, with metrics,
//! evaluations and checkpoints; `--resume` continues it from its last checkpoint. With
//! `--seeds`, the runs of several seeds train as one computation, each into its own run
//! directory, each writing what it would write alone.

use std::fs;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use anyhow::{Context, Result, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use pigoal_envs::{GoalMdp, GoalPool, World, analysis};
use pigoal_experiment::run_dir::{EvaluationRecord, Provenance, unix_now, write_atomically};
use pigoal_experiment::tensorboard::{EventWriter, row_scalars};
use pigoal_experiment::{
    Checkpoint, Choices, Evaluation, MetricsRow, MetricsWriter, Observer, ResumeError, RunConfig, RunDir,
    RunState, TrainError, Training,
};
use signal_hook::consts::{SIGINT, SIGTERM};

use crate::device::DeviceChoice;
use crate::world_args::WorldArgs;

/// The git commit pigoal was built from (build.rs), "unknown" outside a git checkout.
pub const GIT_COMMIT: &str = env!("PIGOAL_GIT_COMMIT");

#[derive(Args)]
pub struct TrainArgs {
    /// A TOML config: any part of a run's config.toml; the flags below override it.
    #[arg(long, value_name = "FILE.toml")]
    config: Option<PathBuf>,
    #[command(flatten)]
    world: WorldArgs,
    /// Method: pi-goal, one of its baselines (dqn, vae, rad, curl, ib) or variants
    /// (pi-goal-shared, ...); an unknown name lists them all [default: pi-goal].
    #[arg(long)]
    method: Option<String>,
    /// Seed of the networks, the agent's generator and the training episodes [default: 0].
    #[arg(long, conflicts_with = "seeds")]
    seed: Option<u64>,
    /// Seeds to train as one batched computation, one run directory each: `A..B` (B
    /// excluded) or a list `0,3,7`. Each run is what `--seed` would train alone.
    #[arg(long, value_name = "A..B|LIST")]
    seeds: Option<String>,
    /// Environment steps to train for [default: 5000].
    #[arg(long)]
    steps: Option<usize>,
    /// Run directory [default: runs/ENV-PRESET-METHOD-sSEED]; with --seeds, the directory
    /// that holds the runs' directories [default: runs].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Continue the run in the run directory from its last checkpoint (start it if it has
    /// none); the configuration must be the run's own. A finished run is left as it is.
    #[arg(long)]
    resume: bool,
    /// Environment steps between metrics rows [default: 1000].
    #[arg(long)]
    log_interval: Option<usize>,
    /// Environment steps between greedy evaluations [default: 1000].
    #[arg(long)]
    eval_interval: Option<usize>,
    /// Greedy evaluation episodes, rounded up to cover every goal equally [default: 200].
    #[arg(long)]
    eval_episodes: Option<usize>,
    /// Environment steps between checkpoints [default: 10000].
    #[arg(long)]
    checkpoint_interval: Option<usize>,
    /// Pre-train ψ by Eq. (3) on these trajectories (`pigoal collect`) before RL starts.
    #[arg(long, value_name = "DATA.safetensors", requires = "pretrain_steps")]
    pretrain_psi: Option<PathBuf>,
    /// Gradient steps of the pre-training.
    #[arg(long, requires = "pretrain_psi")]
    pretrain_steps: Option<usize>,
    /// Where the networks run.
    #[arg(long, value_enum, default_value_t = DeviceChoice::Flex)]
    device: DeviceChoice,
    /// Override a configuration key, e.g. `--set beta=0.1` or `--set agent.beta=0.1` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

impl TrainArgs {
    /// Each run's configuration and run directory: one, or one per seed of `--seeds`.
    fn runs(&self) -> Result<Vec<(RunConfig, RunDir)>> {
        let Some(seeds) = &self.seeds else {
            let config = self.resolve(self.seed)?;
            let dir = self.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(config.run_name()));
            return Ok(vec![(config, RunDir::new(dir))]);
        };
        let parent = self.out.clone().unwrap_or_else(|| PathBuf::from("runs"));
        pigoal_experiment::sweep::parse_seeds(seeds)?
            .into_iter()
            .map(|seed| {
                let config = self.resolve(Some(seed))?;
                let dir = RunDir::new(parent.join(config.run_name()));
                Ok((config, dir))
            })
            .collect()
    }

    fn resolve(&self, seed: Option<u64>) -> Result<RunConfig> {
        let mut sets = Vec::new();
        for (key, value) in [
            ("schedule.log_interval", self.log_interval),
            ("schedule.eval_interval", self.eval_interval),
            ("schedule.eval_episodes", self.eval_episodes),
            ("schedule.checkpoint_interval", self.checkpoint_interval),
        ] {
            if let Some(value) = value {
                sets.push(format!("{key}={value}"));
            }
        }
        sets.extend(self.overrides.iter().cloned());
        let choices = Choices {
            method: self.method.clone(),
            seed,
            steps: self.steps,
            sets,
            pretrain: self
                .pretrain_psi
                .clone()
                .zip(self.pretrain_steps)
                .map(|(data, steps)| pigoal_experiment::Pretrain { data, steps }),
            ..self.world.choices()
        };
        Ok(match &self.config {
            Some(path) => RunConfig::from_file(path, &choices)?,
            None => RunConfig::from_choices(&choices)?,
        })
    }
}

pub fn run(args: TrainArgs) -> Result<ExitCode> {
    let runs = args.runs()?;
    let mut claimed = Claimed::default();
    let started = claimed.claim(&runs).and_then(|()| start(&args, &runs));
    let (mut training, world) = match started {
        Ok(Some(started)) => started,
        Ok(None) => {
            for (_, run_dir) in &runs {
                println!("{} is finished: nothing to resume", run_dir.path().display());
            }
            return Ok(ExitCode::SUCCESS);
        }
        Err(error) => {
            claimed.abandon();
            return Err(error);
        }
    };
    let (configs, run_dirs): (Vec<RunConfig>, Vec<RunDir>) = runs.into_iter().unzip();
    let config = configs[0].clone();
    let seeds: Vec<String> = configs.iter().map(|c| c.seed.to_string()).collect();
    println!(
        "training {} on {} / {} (layout seed {}) for {} steps, seed{} {}{}; random policy success {:.4}; run director{} {}",
        config.method,
        config.env.name(),
        config.preset,
        config.env.layout_seed()?,
        config.steps,
        if seeds.len() > 1 { "s" } else { "" },
        seeds.join(", "),
        match training.env_steps() {
            0 => String::new(),
            step => format!(", resumed at step {step}"),
        },
        analysis::random_policy_success(&world, GoalPool::Train),
        if run_dirs.len() > 1 { "ies" } else { "y" },
        run_dirs.iter().map(|d| d.path().display().to_string()).collect::<Vec<_>>().join(", ")
    );
    let mut files = Vec::new();
    for (run_dir, config) in run_dirs.iter().zip(&configs) {
        let metrics = fs::OpenOptions::new().append(true).open(run_dir.metrics_path())?;
        let events = EventWriter::create(run_dir.path(), training.env_steps()).map_err(|e| {
            std::io::Error::new(
                e.kind(),
                format!("cannot write a TensorBoard file in {}: {e}", run_dir.path().display()),
            )
        })?;
        files.push(RunFiles {
            run_dir,
            metrics: MetricsWriter::appending(std::io::BufWriter::new(metrics), config.method.loss_names()),
            events,
            label: if run_dirs.len() > 1 { format!("seed {} ", config.seed) } else { String::new() },
        });
        run_dir.write_status(RunState::Running, training.env_steps(), None)?;
    }
    let stop = StopSignals::catch()?;
    let mut observer =
        RunObserver { runs: files, progress: progress_bar(config.steps, training.env_steps()), stop: &stop };
    let result = training.run(&mut observer);
    observer.progress.finish_and_clear();
    match result {
        Ok(()) => {
            for run_dir in &run_dirs {
                run_dir.write_status(RunState::Finished, training.env_steps(), None)?;
            }
            let t = training.timings();
            println!(
                "finished: {} ({:.1} s: {:.1} env steps/s, {:.1} updates/s, action selection {:.2} ms{})",
                run_dirs.iter().map(|d| d.path().display().to_string()).collect::<Vec<_>>().join(", "),
                t.seconds,
                t.env_steps_per_second,
                t.updates_per_second,
                t.action_latency_ms,
                if run_dirs.len() > 1 {
                    format!("; per seed, {} seeds as one computation", run_dirs.len())
                } else {
                    String::new()
                }
            );
            if let Some(line) = round_costs(&t) {
                println!("{line}");
            }
            Ok(ExitCode::SUCCESS)
        }
        Err(TrainError::Interrupted { step }) => {
            let signal = stop.caught();
            let message = format!(
                "interrupted at step {step} by {}; `pigoal train --resume` continues it",
                if signal == SIGINT { "SIGINT" } else { "SIGTERM" }
            );
            for (seed, run_dir) in run_dirs.iter().enumerate() {
                training.checkpoint(seed).write_into(&run_dir.checkpoints_dir())?;
                run_dir.write_status(RunState::Interrupted, step, Some(message.clone()))?;
            }
            eprintln!("{message}");
            Ok(ExitCode::from(128 + signal as u8))
        }
        Err(error) => {
            let message = error.to_string();
            for run_dir in &run_dirs {
                run_dir.write_status(RunState::Failed, training.env_steps(), Some(message.clone()))?;
            }
            match error {
                // A run that failed while training, not a bad input: status 1.
                TrainError::NonFinite { .. } | TrainError::Diverged { .. } | TrainError::Io(_) => {
                    eprintln!("error: {message}");
                    Ok(ExitCode::FAILURE)
                }
                _ => bail!(message),
            }
        }
    }
}

/// The run directories this process holds the locks of, and which of them it made.
#[derive(Default)]
struct Claimed {
    locks: Vec<pigoal_experiment::run_dir::RunLock>,
    made: Vec<PathBuf>,
}

impl Claimed {
    /// Locks every run directory (making those that do not exist), or says who holds one.
    fn claim(&mut self, runs: &[(RunConfig, RunDir)]) -> Result<()> {
        for (_, run_dir) in runs {
            if !run_dir.path().exists() {
                self.made.push(run_dir.path().to_path_buf());
            }
            self.locks.push(run_dir.lock()?);
        }
        Ok(())
    }

    /// Undoes a start that failed before writing anything: the directories made for it go
    /// (they hold only their lock file), so the corrected command starts cleanly.
    fn abandon(self) {
        drop(self.locks);
        for dir in &self.made {
            let _ = fs::remove_file(RunDir::new(dir).lock_path());
            let _ = fs::remove_dir(dir);
        }
    }
}

/// Checks every run directory against the request, builds the training (afresh, pre-training
/// ψ where asked, or from the runs' checkpoints), and only then writes the runs' files: a
/// start that fails on any input leaves nothing behind. `None` when every run is finished.
fn start(args: &TrainArgs, runs: &[(RunConfig, RunDir)]) -> Result<Option<(Training, Arc<GoalMdp>)>> {
    let mut starts = Vec::new();
    for (config, run_dir) in runs {
        starts.push(check(run_dir, config, args.resume)?);
    }
    if starts.iter().all(Option::is_none) {
        return Ok(None);
    }
    let configs: Vec<RunConfig> = runs.iter().map(|(config, _)| config.clone()).collect();
    let world = configs[0].env.build()?;
    let device = args.device.device();
    if starts.iter().all(|s| matches!(s, Some(Resume::Fresh))) {
        let mut training = Training::group(world.clone(), configs, device)?;
        let summary = training.pretrain()?;
        for (config, run_dir) in runs {
            write_fresh(run_dir, config)?;
        }
        if let Some(summary) = summary {
            let losses = |l: &[(String, f32)]| {
                l.iter().map(|(n, v)| format!("{n} {v:.4}")).collect::<Vec<_>>().join(" ")
            };
            println!(
                "pre-trained ψ for {} steps on {} environment steps of trajectories ({}), not counted in the run's steps: {} → {}",
                summary.steps,
                summary.data_env_steps,
                summary.data_policy,
                losses(&summary.first_losses),
                losses(&summary.last_losses)
            );
            let path = runs[0].1.path().join("pretrain.json");
            write_atomically(&path, serde_json::to_string_pretty(&summary)?.as_bytes())?;
        }
        return Ok(Some((training, world)));
    }
    let mut checkpoints = Vec::new();
    for (start, (_, run_dir)) in starts.into_iter().zip(runs) {
        match start {
            Some(Resume::FromCheckpoint(checkpoint)) => checkpoints.push(*checkpoint),
            _ => bail!(
                "{} is {}, beside runs that resume from a checkpoint: resume the runs of this group one by one (--seed)",
                run_dir.path().display(),
                if start.is_none() { "finished" } else { "not started" }
            ),
        }
    }
    let steps: Vec<usize> = checkpoints.iter().map(|c| c.env_steps).collect();
    for ((config, run_dir), &step) in runs.iter().zip(&steps) {
        run_dir.check_files_until(step, &config.schedule.rows(config.steps, config.agent.num_envs))?;
    }
    let training = Training::resume_group(world.clone(), configs, device, checkpoints)?;
    for ((_, run_dir), step) in runs.iter().zip(steps) {
        run_dir.truncate_after(step)?;
    }
    Ok(Some((training, world)))
}

/// How a run starts: afresh, or from a checkpoint.
enum Resume {
    Fresh,
    FromCheckpoint(Box<Checkpoint>),
}

/// Checks the run directory against the request, writing nothing: how the run starts, or
/// `None` for a finished run asked to resume. A damaged newest checkpoint gives way to the
/// older one kept, with a warning.
fn check(run_dir: &RunDir, config: &RunConfig, resume: bool) -> Result<Option<Resume>> {
    let dir = run_dir.path();
    if !run_dir.config_path().exists() {
        return Ok(Some(Resume::Fresh));
    }
    if !resume {
        bail!("{} holds a run already: add --resume to continue it, or choose another --out", dir.display());
    }
    let saved = run_dir.read_config()?;
    if let Some(difference) = saved.first_difference(config) {
        bail!(
            "{} belongs to a different config: its {difference} here (accepted: the run's own config, or another --out)",
            dir.display(),
        );
    }
    if run_dir.read_status().is_some_and(|s| s.state == RunState::Finished) {
        return Ok(None);
    }
    let mut refused = Vec::new();
    for path in Checkpoint::newest_first(&run_dir.checkpoints_dir())? {
        match Checkpoint::read(&path) {
            Ok(checkpoint) if !checkpoint.is_of(config) => {
                return Err(ResumeError::Foreign { checkpoint: path, dir: dir.to_path_buf() }.into());
            }
            Ok(checkpoint) => {
                for error in &refused {
                    eprintln!("warning: {error}; resuming from the older {} instead", path.display());
                }
                return Ok(Some(Resume::FromCheckpoint(Box::new(checkpoint))));
            }
            Err(error) => refused.push(error),
        }
    }
    let older_too = refused.len() > 1;
    if let Some(newest) = refused.into_iter().next() {
        return Err(ResumeError::NoneReadable { dir: dir.to_path_buf(), newest, older_too }.into());
    }
    Ok(Some(Resume::Fresh))
}

/// The files of a run that starts afresh (its directory exists and is locked).
fn write_fresh(run_dir: &RunDir, config: &RunConfig) -> Result<()> {
    write_atomically(&run_dir.config_path(), config.to_toml().as_bytes())
        .with_context(|| format!("cannot write {}", run_dir.config_path().display()))?;
    let provenance = Provenance {
        pigoal_version: env!("CARGO_PKG_VERSION").into(),
        git_commit: GIT_COMMIT.into(),
        command: std::env::args().collect(),
        started: unix_now(),
        machine: Some(pigoal_experiment::run_dir::this_machine()),
    };
    write_atomically(&run_dir.provenance_path(), serde_json::to_string_pretty(&provenance)?.as_bytes())?;
    let header = pigoal_experiment::metrics_header(config.method.loss_names()) + "\n";
    write_atomically(&run_dir.metrics_path(), header.as_bytes())?;
    write_atomically(&run_dir.evaluations_path(), b"")?;
    Ok(())
}

/// A bar on a terminal; hidden elsewhere (CI, Slurm), where each metrics row is a plain line.
fn progress_bar(steps: usize, done: usize) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(steps as u64).with_position(done as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} steps  {per_sec}  ETA {eta}  {msg}")
            .expect("a valid template"),
    );
    bar.reset_eta();
    bar
}

/// One run's files, written as training reports.
struct RunFiles<'a> {
    run_dir: &'a RunDir,
    metrics: MetricsWriter<std::io::BufWriter<fs::File>>,
    /// TensorBoard's view of the same rows.
    events: EventWriter,
    /// "seed S " in a group, so that the plain lines tell the runs apart.
    label: String,
}

/// SIGINT and SIGTERM, caught so that the run stops between steps with a checkpoint; a
/// second one ends the process at once, as it would without pigoal's handler.
struct StopSignals {
    /// The number of the signal caught; 0 before any.
    caught: Arc<AtomicUsize>,
}

impl StopSignals {
    fn catch() -> Result<Self> {
        let caught = Arc::new(AtomicUsize::new(0));
        let once = Arc::new(AtomicBool::new(false));
        for signal in [SIGINT, SIGTERM] {
            // Registered first, so it sees `once` as it was before this signal set it.
            signal_hook::flag::register_conditional_default(signal, once.clone())?;
            signal_hook::flag::register(signal, once.clone())?;
            signal_hook::flag::register_usize(signal, caught.clone(), signal as usize)?;
        }
        Ok(Self { caught })
    }

    fn caught(&self) -> i32 {
        self.caught.load(Ordering::SeqCst) as i32
    }
}

/// Writes each run's files as training reports, with one progress bar for the group.
struct RunObserver<'a> {
    runs: Vec<RunFiles<'a>>,
    progress: ProgressBar,
    stop: &'a StopSignals,
}

impl Observer for RunObserver<'_> {
    fn row(
        &mut self,
        seed: usize,
        row: &MetricsRow,
        evaluations: &[(GoalPool, Evaluation)],
    ) -> std::io::Result<()> {
        let run = &mut self.runs[seed];
        let naming = |path: PathBuf| {
            move |e: std::io::Error| {
                std::io::Error::new(e.kind(), format!("cannot write {}: {e}", path.display()))
            }
        };
        run.metrics.write(row).map_err(naming(run.run_dir.metrics_path()))?;
        run.events
            .scalars(row.env_steps, &row_scalars(row))
            .map_err(naming(run.events.path().to_path_buf()))?;
        for (pool, evaluation) in evaluations {
            run.run_dir
                .append_evaluation(&EvaluationRecord::new(row.env_steps, *pool, evaluation))
                .map_err(naming(run.run_dir.evaluations_path()))?;
        }
        let rate = |label: &str, r: Option<f64>| r.map_or(String::new(), |r| format!(" {label} {r:.3}"));
        let losses: Vec<String> = row.losses.iter().map(|(n, v)| format!("{n} {v:.4}")).collect();
        let line = format!(
            "{}steps {:>8} episodes {:>6} train {:.3}{}{} ε {:.3} sps {:.0} | {}",
            run.label,
            row.env_steps,
            row.episodes,
            row.train_success_rate,
            rate("eval", row.eval_success_rate),
            rate("held-out", row.held_out_success_rate),
            row.epsilon,
            row.sps,
            losses.join(" ")
        );
        if self.progress.is_hidden() {
            println!("{line}");
        } else {
            self.progress.println(line);
            self.progress.set_message(format!("recent success {:.3}", row.train_success_rate));
        }
        Ok(())
    }

    fn checkpoint<W: World>(&mut self, seed: usize, training: &Training<W>) -> std::io::Result<()> {
        let run_dir = self.runs[seed].run_dir;
        training.checkpoint(seed).write_into(&run_dir.checkpoints_dir())?;
        run_dir.write_status(RunState::Running, training.env_steps(), None)
    }

    fn progress(&mut self, env_steps: usize) {
        self.progress.set_position(env_steps as u64);
    }

    fn stop_requested(&self) -> bool {
        self.stop.caught() != 0
    }
}

/// One round of updates on average (all seeds of a group together): its matmul FLOPs, Adam's
/// bytes and the time of each part, for bench/roofline.sh; `None` before the first round.
fn round_costs(timings: &pigoal_experiment::Timings) -> Option<String> {
    let work = &timings.rounds;
    let rounds = work.rounds.max(1) as f64;
    let per_round_ms = |d: std::time::Duration| 1e3 * d.as_secs_f64() / rounds;
    (work.rounds > 0).then(|| {
        format!(
            "rounds: {} | per round: forward {:.2} MFLOP, backward {:.2} MFLOP, Adam {:.3} MB | losses {:.3} ms, backward {:.3} ms, Adam {:.3} ms",
            work.rounds,
            work.flops.forward as f64 / rounds / 1e6,
            work.flops.backward as f64 / rounds / 1e6,
            work.adam_bytes as f64 / rounds / 1e6,
            per_round_ms(work.losses),
            per_round_ms(work.backward),
            per_round_ms(work.adam),
        )
    })
}
