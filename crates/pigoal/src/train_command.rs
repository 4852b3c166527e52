//! `pigoal train`: train one agent on one benchmark into a run directory, with metrics,
//! evaluations and checkpoints; `--resume` continues it from its last checkpoint. With
//! `--seeds`, the runs of several seeds train as one computation, each into its own run
//! directory, each writing what it would write alone. The run itself is the experiment
//! crate's ([`pigoal_experiment::run`]); this file parses the flags into its request and
//! shows it on the console.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use pigoal_envs::{GoalPool, analysis};
use pigoal_experiment::{
    Choices, Ended, Method, MetricsRow, Opened, Origin, PretrainSummary, Run, RunConfig, RunDir, RunError,
    RunRequest, RunWatcher, TrainError,
};

use crate::device::DeviceChoice;
use crate::stop_signals::StopSignals;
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
    #[arg(long, value_parser = Method::parse)]
    method: Option<Method>,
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
        if RunDir::new(&parent).config_path().exists() {
            anyhow::bail!(
                "--out {} is a run directory (it has config.toml); with --seeds, --out is the folder that holds one run directory per seed (accepted: a folder that is not a run)",
                parent.display()
            );
        }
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
            method: self.method,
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
    let request = RunRequest {
        runs: args.runs()?,
        resume: args.resume,
        device: args.device.device()?,
        origin: Origin {
            pigoal_version: env!("CARGO_PKG_VERSION").into(),
            git_commit: GIT_COMMIT.into(),
            command: std::env::args().collect(),
        },
    };
    let mut run = match Run::open(request)? {
        Opened::Ready(run) => run,
        Opened::Finished(dirs) => {
            for dir in &dirs {
                println!("{} is finished: nothing to resume", dir.path().display());
            }
            return Ok(ExitCode::SUCCESS);
        }
    };
    if let Some(summary) = run.pretrained() {
        say_pretrained(summary);
    }
    say_started(&run)?;
    let (configs, dirs) = (run.configs(), run.dirs());
    let labels = configs
        .iter()
        .map(|c| if dirs.len() > 1 { format!("seed {} ", c.seed) } else { String::new() })
        .collect();
    let progress = progress_bar(configs[0].steps, run.training().env_steps());
    let mut console = Console { labels, progress, stop: StopSignals::catch()? };
    let ended = run.train(&mut console);
    console.progress.finish_and_clear();
    match ended {
        Ok(Ended::Finished) => {
            say_finished(&run);
            Ok(ExitCode::SUCCESS)
        }
        Ok(Ended::Interrupted { message, .. }) => {
            eprintln!("{message}");
            Ok(ExitCode::from(console.stop.caught().map_or(1, StopSignals::exit_status)))
        }
        // A run that failed while training, not a bad input: status 1.
        Err(RunError::Train(
            error @ (TrainError::NonFinite { .. } | TrainError::Diverged { .. } | TrainError::Io(_)),
        )) => {
            eprintln!("error: {error}");
            Ok(ExitCode::FAILURE)
        }
        Err(error) => Err(error.into()),
    }
}

fn say_pretrained(summary: &PretrainSummary) {
    let losses =
        |l: &[(String, f32)]| l.iter().map(|(n, v)| format!("{n} {v:.4}")).collect::<Vec<_>>().join(" ");
    println!(
        "pre-trained ψ for {} steps on {} environment steps of trajectories ({}), not counted in the run's steps: {} → {}",
        summary.steps,
        summary.data_env_steps,
        summary.data_policy,
        losses(&summary.first_losses),
        losses(&summary.last_losses)
    );
}

fn say_started(run: &Run) -> Result<()> {
    let (configs, dirs) = (run.configs(), run.dirs());
    let config = &configs[0];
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
        match run.training().env_steps() {
            0 => String::new(),
            step => format!(", resumed at step {step}"),
        },
        analysis::random_policy_success(run.world(), GoalPool::Train),
        if dirs.len() > 1 { "ies" } else { "y" },
        paths(dirs)
    );
    Ok(())
}

fn say_finished(run: &Run) {
    let dirs = run.dirs();
    let t = run.training().timings();
    println!(
        "finished: {} ({:.1} s: {:.1} env steps/s, {:.1} updates/s, action selection {:.2} ms{})",
        paths(dirs),
        t.seconds,
        t.env_steps_per_second,
        t.updates_per_second,
        t.action_latency_ms,
        if dirs.len() > 1 {
            format!("; per seed, {} seeds as one computation", dirs.len())
        } else {
            String::new()
        }
    );
    if let Some(line) = round_costs(&t) {
        println!("{line}");
    }
}

fn paths(dirs: &[RunDir]) -> String {
    dirs.iter().map(|d| d.path().display().to_string()).collect::<Vec<_>>().join(", ")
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

/// What a run shows on the console: each metrics row as a line (on the progress bar where
/// there is one), and SIGINT or SIGTERM as the request to stop.
struct Console {
    /// "seed S " in a group, so that the plain lines tell the runs apart.
    labels: Vec<String>,
    progress: ProgressBar,
    stop: StopSignals,
}

impl RunWatcher for Console {
    fn row(&mut self, seed: usize, row: &MetricsRow) {
        let rate = |label: &str, r: Option<f64>| r.map_or(String::new(), |r| format!(" {label} {r:.3}"));
        let losses: Vec<String> = row.losses.iter().map(|(n, v)| format!("{n} {v:.4}")).collect();
        let line = format!(
            "{}steps {:>8} episodes {:>6} train {:.3}{}{} ε {:.3} sps {:.0} | {}",
            self.labels[seed],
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
    }

    fn progress(&mut self, env_steps: usize) {
        self.progress.set_position(env_steps as u64);
    }

    fn stop(&self) -> Option<String> {
        self.stop.caught().map(|signal| StopSignals::name(signal).to_string())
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
