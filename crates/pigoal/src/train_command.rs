//! `pigoal train`: train one agent on one benchmark and write its metrics.

use std::fs;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use burn::tensor::Device;
use clap::{Args, ValueEnum};
use pigoal_agents::{AgentConfig, Method};
use pigoal_envs::{ENV_NAMES, EnvConfig, GoalPool, analysis};
use pigoal_experiment::{MetricsWriter, TrainSpec, train};
use serde::Serialize;

use crate::overrides;

#[derive(Args)]
pub struct TrainArgs {
    /// Benchmark name (see `pigoal env list`).
    #[arg(long, default_value = ENV_NAMES[0])]
    env: String,
    /// Preset of the benchmark.
    #[arg(long, default_value = "tiny")]
    preset: String,
    /// Seed of the world; each preset has a fixed default.
    #[arg(long)]
    layout_seed: Option<u64>,
    /// Method: pi-goal, dqn, vae, rad, curl, ib, pi-goal-shared, pi-goal-mean,
    /// pi-goal-no-infomin, pi-goal-no-infomax.
    #[arg(long, default_value = "pi-goal")]
    method: String,
    /// Seed of the networks, the agent's generator and the training episodes.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Environment steps to train for.
    #[arg(long, default_value_t = 5_000)]
    steps: usize,
    /// Run directory: gets config.toml and metrics.csv [default: runs/ENV-PRESET-METHOD-sSEED].
    #[arg(long)]
    out: Option<PathBuf>,
    /// Environment steps between metrics rows.
    #[arg(long, default_value_t = 1_000)]
    log_interval: usize,
    /// Environment steps between greedy evaluations.
    #[arg(long, default_value_t = 1_000)]
    eval_interval: usize,
    /// Greedy evaluation episodes.
    #[arg(long, default_value_t = 200)]
    eval_episodes: usize,
    /// Where the networks run.
    #[arg(long, value_enum, default_value_t = DeviceChoice::Flex)]
    device: DeviceChoice,
    /// Override an agent or benchmark configuration key, e.g. `--set beta=0.1` (repeatable).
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
    fn device(self) -> Device {
        match self {
            DeviceChoice::Flex => Device::flex(),
            // burn-tch is deprecated upstream (gone in burn 0.23); kept as an optional feature.
            #[cfg(feature = "libtorch")]
            #[allow(deprecated)]
            DeviceChoice::Libtorch => Device::libtorch(),
        }
    }
}

/// The fully resolved configuration of a run, saved beside its metrics.
#[derive(Serialize)]
struct RunConfig<'a> {
    pigoal_version: &'static str,
    method: &'a str,
    seed: u64,
    steps: usize,
    env: &'a EnvConfig,
    agent: &'a AgentConfig,
}

pub fn run(args: TrainArgs) -> Result<ExitCode> {
    let method = Method::parse(&args.method).map_err(anyhow::Error::msg)?;
    let preset = EnvConfig::preset(&args.env, &args.preset)?;
    let (env_overrides, agent_overrides) =
        overrides::split(&args.overrides, (&preset, &["env"]), (&AgentConfig::default(), &[]))?;
    let mut env = overrides::apply(&preset, &env_overrides, &["env"])?;
    if let Some(seed) = args.layout_seed {
        env.set_layout_seed(seed);
    }
    env.validate()?;
    let agent = overrides::apply(&AgentConfig::default(), &agent_overrides, &[])?;
    agent.validate().map_err(anyhow::Error::msg)?;
    for (flag, value) in [
        ("--steps", args.steps),
        ("--log-interval", args.log_interval),
        ("--eval-interval", args.eval_interval),
        ("--eval-episodes", args.eval_episodes),
    ] {
        if value == 0 {
            bail!("{flag} 0 cannot work (accepted 1 or more)");
        }
    }
    let out = args.out.unwrap_or_else(|| {
        PathBuf::from(format!("runs/{}-{}-{method}-s{}", env.name(), args.preset, args.seed))
    });
    fs::create_dir_all(&out).with_context(|| format!("cannot create run directory {}", out.display()))?;
    let metrics_path = out.join("metrics.csv");
    if metrics_path.exists() {
        bail!("{} exists: choose another --out, or remove it to train again", metrics_path.display());
    }

    let run_config = RunConfig {
        pigoal_version: env!("CARGO_PKG_VERSION"),
        method: method.name(),
        seed: args.seed,
        steps: args.steps,
        env: &env,
        agent: &agent,
    };
    fs::write(out.join("config.toml"), toml::to_string(&run_config)?)
        .with_context(|| format!("cannot write {}", out.display()))?;

    let world = Arc::new(env.build()?);
    println!(
        "training {method} on {} / {} (layout seed {}) for {} steps, seed {}; random policy success {:.4}; run directory {}",
        env.name(),
        args.preset,
        env.layout_seed(),
        args.steps,
        args.seed,
        analysis::random_policy_success(&world, GoalPool::Train),
        out.display()
    );
    let file = fs::File::create(&metrics_path)
        .with_context(|| format!("cannot write {}", metrics_path.display()))?;
    let mut writer = MetricsWriter::new(std::io::BufWriter::new(file), method.loss_names())?;
    let spec = TrainSpec {
        method,
        agent,
        seed: args.seed,
        steps: args.steps,
        log_interval: args.log_interval,
        eval_interval: args.eval_interval,
        eval_episodes: args.eval_episodes,
    };
    train(&world, &spec, args.device.device(), |row| {
        let eval = row.eval_success_rate.map_or(String::new(), |r| format!(" eval {r:.3}"));
        let losses: Vec<String> = row.losses.iter().map(|(n, v)| format!("{n} {v:.4}")).collect();
        println!(
            "steps {:>8} episodes {:>6} train {:.3}{eval} ε {:.3} sps {:.0} | {}",
            row.env_steps,
            row.episodes,
            row.train_success_rate,
            row.epsilon,
            row.sps,
            losses.join(" ")
        );
        writer.write(row)
    })?;
    println!("wrote {}", metrics_path.display());
    Ok(ExitCode::SUCCESS)
}
