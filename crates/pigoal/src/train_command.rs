//! `pigoal train`: train one agent on one benchmark into a run directory, with metrics,
//! evaluations and checkpoints; `--resume` continues it from its last checkpoint. With
//! `--seeds`, the runs of several seeds train as one computation, each into its own run
//! directory, each writing what it would write alone.

use std::fs;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use burn::tensor::Device;
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use pigoal_envs::{GoalPool, analysis};
use pigoal_experiment::run_dir::{EvaluationRecord, Provenance, unix_now, write_atomically};
use pigoal_experiment::{
    Checkpoint, Choices, Evaluation, MetricsRow, MetricsWriter, Observer, RunConfig, RunDir, RunState,
    TrainError, Training,
};

/// The git commit pigoal was built from (build.rs), "unknown" outside a git checkout.
pub const GIT_COMMIT: &str = env!("PIGOAL_GIT_COMMIT");

#[derive(Args)]
pub struct TrainArgs {
    /// A TOML config: any part of a run's config.toml; the flags below override it.
    #[arg(long, value_name = "FILE.toml")]
    config: Option<PathBuf>,
    /// Benchmark name (see `pigoal env list`) [default: object-manipulation].
    #[arg(long)]
    env: Option<String>,
    /// Preset of the benchmark [default: tiny].
    #[arg(long)]
    preset: Option<String>,
    /// Seed of the world; each preset has a fixed default.
    #[arg(long)]
    layout_seed: Option<u64>,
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

/// The burn backends this build can run on.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum DeviceChoice {
    /// burn's pure-Rust CPU backend (deterministic, needs nothing but Rust).
    Flex,
    /// burn's LibTorch backend on the CPU (a build with `--features libtorch`).
    #[cfg(feature = "libtorch")]
    Libtorch,
}

impl DeviceChoice {
    /// The flag's value, as `--device` takes it.
    pub fn name(self) -> String {
        self.to_possible_value().expect("no variant is skipped").get_name().to_string()
    }

    pub fn device(self) -> Device {
        match self {
            DeviceChoice::Flex => Device::flex(),
            // burn-tch is deprecated upstream (gone in burn 0.23); kept as an optional feature.
            #[cfg(feature = "libtorch")]
            #[allow(deprecated)]
            DeviceChoice::Libtorch => Device::libtorch(),
        }
    }
}

/// The seeds of `--seeds`: `A..B` (B excluded) or a comma-separated list, at least one, none
/// twice.
fn parse_seeds(text: &str) -> Result<Vec<u64>> {
    let bad = || {
        anyhow::anyhow!(
            "--seeds {text:?} is not a range A..B or a list of seeds (accepted: e.g. 0..10 or 0,3,7)"
        )
    };
    let seeds: Vec<u64> = match text.split_once("..") {
        Some((a, b)) => {
            let (a, b): (u64, u64) =
                (a.trim().parse().map_err(|_| bad())?, b.trim().parse().map_err(|_| bad())?);
            (a..b).collect()
        }
        None => text.split(',').map(|s| s.trim().parse().map_err(|_| bad())).collect::<Result<_>>()?,
    };
    let mut sorted = seeds.clone();
    sorted.sort_unstable();
    sorted.dedup();
    if seeds.is_empty() || sorted.len() != seeds.len() {
        bail!("--seeds {text:?} names no seed or one seed twice (accepted: distinct seeds, e.g. 0..10)");
    }
    Ok(seeds)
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
        parse_seeds(seeds)?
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
            env: self.env.clone(),
            preset: self.preset.clone(),
            method: self.method.clone(),
            seed,
            steps: self.steps,
            layout_seed: self.layout_seed,
            sets,
            pretrain: self
                .pretrain_psi
                .clone()
                .zip(self.pretrain_steps)
                .map(|(data, steps)| pigoal_experiment::Pretrain { data, steps }),
        };
        Ok(match &self.config {
            Some(path) => RunConfig::from_file(path, &choices)?,
            None => RunConfig::from_choices(&choices)?,
        })
    }
}

pub fn run(args: TrainArgs) -> Result<ExitCode> {
    let runs = args.runs()?;
    let mut starts = Vec::new();
    for (config, run_dir) in &runs {
        starts.push(prepare(run_dir, config, args.resume)?);
    }
    if starts.iter().all(Option::is_none) {
        for (_, run_dir) in &runs {
            println!("{} is finished: nothing to resume", run_dir.path().display());
        }
        return Ok(ExitCode::SUCCESS);
    }
    let (configs, run_dirs): (Vec<RunConfig>, Vec<RunDir>) = runs.into_iter().unzip();
    let config = configs[0].clone();
    let world = Arc::new(config.env.build()?);
    let device = args.device.device();
    let fresh = starts.iter().all(|s| matches!(s, Some(Resume::Fresh)));
    let mut training = if fresh {
        let mut training = Training::group(world.clone(), configs.clone(), device)?;
        if let Some(summary) = training.pretrain()? {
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
            let path = run_dirs[0].path().join("pretrain.json");
            write_atomically(&path, serde_json::to_string_pretty(&summary)?.as_bytes())?;
        }
        training
    } else {
        let checkpoints = starts
            .into_iter()
            .zip(&run_dirs)
            .map(|(start, run_dir)| match start {
                Some(Resume::FromCheckpoint(checkpoint)) => Ok(*checkpoint),
                _ => bail!(
                    "{} is {}, beside runs that resume from a checkpoint: resume the runs of this group one by one (--seed)",
                    run_dir.path().display(),
                    if start.is_none() { "finished" } else { "not started" }
                ),
            })
            .collect::<Result<Vec<_>>>()?;
        Training::resume_group(world.clone(), configs.clone(), device, checkpoints)?
    };
    let seeds: Vec<String> = configs.iter().map(|c| c.seed.to_string()).collect();
    println!(
        "training {} on {} / {} (layout seed {}) for {} steps, seed{} {}{}; random policy success {:.4}; run director{} {}",
        config.method,
        config.env.name(),
        config.preset,
        config.env.layout_seed(),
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
        files.push(RunFiles {
            run_dir,
            metrics: MetricsWriter::appending(std::io::BufWriter::new(metrics), config.method.loss_names()),
            label: if run_dirs.len() > 1 { format!("seed {} ", config.seed) } else { String::new() },
        });
        run_dir.write_status(RunState::Running, training.env_steps(), None)?;
    }
    let mut observer =
        RunObserver { runs: files, progress: progress_bar(config.steps, training.env_steps()) };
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
            Ok(ExitCode::SUCCESS)
        }
        Err(error) => {
            let message = error.to_string();
            for run_dir in &run_dirs {
                run_dir.write_status(RunState::Failed, training.env_steps(), Some(message.clone()))?;
            }
            match error {
                // A run that failed while training, not a bad input: status 1.
                TrainError::NonFinite { .. } | TrainError::Io(_) => {
                    eprintln!("error: {message}");
                    Ok(ExitCode::FAILURE)
                }
                _ => bail!(message),
            }
        }
    }
}

/// How a run starts: afresh, or from a checkpoint.
enum Resume {
    Fresh,
    FromCheckpoint(Box<Checkpoint>),
}

/// Checks the run directory against the request and prepares its files; `None` for a
/// finished run asked to resume. Nothing already written is lost on a refusal.
fn prepare(run_dir: &RunDir, config: &RunConfig, resume: bool) -> Result<Option<Resume>> {
    let dir = run_dir.path();
    let exists = run_dir.config_path().exists();
    if exists && !resume {
        bail!("{} holds a run already: add --resume to continue it, or choose another --out", dir.display());
    }
    if exists {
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
        if let Some(path) = Checkpoint::latest(&run_dir.checkpoints_dir())? {
            let checkpoint = Checkpoint::read(&path)?;
            if !checkpoint.is_of(config) {
                bail!("checkpoint {} belongs to a different config than {}", path.display(), dir.display());
            }
            run_dir.truncate_after(checkpoint.env_steps)?;
            return Ok(Some(Resume::FromCheckpoint(Box::new(checkpoint))));
        }
    }
    fs::create_dir_all(dir).with_context(|| format!("cannot create run directory {}", dir.display()))?;
    write_atomically(&run_dir.config_path(), config.to_toml().as_bytes())
        .with_context(|| format!("cannot write {}", run_dir.config_path().display()))?;
    let provenance = Provenance {
        pigoal_version: env!("CARGO_PKG_VERSION").into(),
        git_commit: GIT_COMMIT.into(),
        command: std::env::args().collect(),
        started: unix_now(),
    };
    write_atomically(&run_dir.provenance_path(), serde_json::to_string_pretty(&provenance)?.as_bytes())?;
    let header = pigoal_experiment::metrics_header(config.method.loss_names()) + "\n";
    write_atomically(&run_dir.metrics_path(), header.as_bytes())?;
    write_atomically(&run_dir.evaluations_path(), b"")?;
    Ok(Some(Resume::Fresh))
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
    /// "seed S " in a group, so that the plain lines tell the runs apart.
    label: String,
}

/// Writes each run's files as training reports, with one progress bar for the group.
struct RunObserver<'a> {
    runs: Vec<RunFiles<'a>>,
    progress: ProgressBar,
}

impl Observer for RunObserver<'_> {
    fn row(
        &mut self,
        seed: usize,
        row: &MetricsRow,
        evaluations: &[(GoalPool, Evaluation)],
    ) -> std::io::Result<()> {
        let run = &mut self.runs[seed];
        run.metrics.write(row)?;
        for (pool, evaluation) in evaluations {
            run.run_dir.append_evaluation(&EvaluationRecord::new(row.env_steps, *pool, evaluation))?;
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

    fn checkpoint(&mut self, seed: usize, training: &Training) -> std::io::Result<()> {
        let run_dir = self.runs[seed].run_dir;
        training.checkpoint(seed).write_into(&run_dir.checkpoints_dir())?;
        run_dir.write_status(RunState::Running, training.env_steps(), None)
    }

    fn progress(&mut self, env_steps: usize) {
        self.progress.set_position(env_steps as u64);
    }
}
