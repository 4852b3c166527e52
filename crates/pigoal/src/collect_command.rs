//! `pigoal collect`: record trajectories (random, or from a saved agent) to pre-train ψ on.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Result, bail};
use clap::Args;
use pigoal_envs::EnvSpec;
use pigoal_experiment::run_config::physical_memory;
use pigoal_experiment::trajectories::{CollectPolicy, collect};
use pigoal_experiment::{Choices, RunConfig, load_agent};

use crate::device::DeviceChoice;
use crate::saved_run;
use crate::world_args::WorldArgs;

#[derive(Args)]
pub struct CollectArgs {
    #[command(flatten)]
    world: WorldArgs,
    /// Override a benchmark configuration key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Episodes to record.
    #[arg(long)]
    episodes: usize,
    /// Seed of the episodes and the random actions.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Act with the newest checkpoint of this run (ε-greedy) instead of at random; the
    /// benchmark is then the run's.
    #[arg(long)]
    run: Option<PathBuf>,
    /// ε of the saved agent's ε-greedy policy.
    #[arg(long, default_value_t = 0.1)]
    epsilon: f64,
    /// Environments stepped together.
    #[arg(long, default_value_t = 8)]
    num_envs: usize,
    /// The trajectories file to write.
    #[arg(long, value_name = "DATA.safetensors")]
    out: PathBuf,
    /// Where a saved agent's networks run.
    #[arg(long, value_enum, default_value_t = DeviceChoice::Flex)]
    device: DeviceChoice,
}

pub fn run(args: CollectArgs) -> Result<ExitCode> {
    if args.episodes == 0 || args.num_envs == 0 {
        bail!("--episodes and --num-envs must be 1 or more (got {} and {})", args.episodes, args.num_envs);
    }
    if !(0.0..=1.0).contains(&args.epsilon) {
        bail!("--epsilon {} cannot work (accepted 0 to 1)", args.epsilon);
    }
    if args.out.extension().and_then(|e| e.to_str()) != Some("safetensors") {
        bail!("--out {}: accepted a .safetensors file", args.out.display());
    }
    let (config, saved) = match &args.run {
        Some(run) => {
            let saved = saved_run::open(run, None)?;
            (saved.config, Some((saved.checkpoint, run.display().to_string())))
        }
        None => {
            let choices = Choices {
                sets: args.overrides.iter().map(|s| format!("env.{s}")).collect(),
                ..args.world.choices()
            };
            (RunConfig::from_choices(&choices)?, None)
        }
    };
    let world = config.env.build()?;
    check_size(args.episodes, world.spec())?;
    let agent = match saved {
        Some((checkpoint, name)) => {
            Some((load_agent(world.spec(), &config, args.device.device()?, checkpoint)?, name))
        }
        None => None,
    };
    let policy = match &agent {
        Some((agent, name)) => CollectPolicy::Agent { agent, epsilon: args.epsilon, name: name.clone() },
        None => CollectPolicy::Random,
    };
    let data = collect(&world, args.episodes, args.num_envs, args.seed, &policy)?;
    data.write(&args.out).map_err(|e| anyhow::anyhow!("cannot write {}: {e}", args.out.display()))?;
    println!(
        "wrote {}: {} episodes of {} / {} ({} frames), {} environment steps, policy {}",
        args.out.display(),
        data.episode_frames.len(),
        config.env.name(),
        config.preset,
        data.frames.values() / data.frame_len,
        data.env_steps(),
        data.policy
    );
    Ok(ExitCode::SUCCESS)
}

/// Refuses a collection that may not fit in memory, before any of it is recorded: every
/// episode holds at most T + 1 frames of the observation's bytes.
fn check_size(episodes: usize, spec: &EnvSpec) -> Result<()> {
    let frames = episodes.saturating_mul(spec.max_steps + 1);
    let bytes = frames.saturating_mul(spec.observation.bytes());
    let Some(total) = physical_memory() else { return Ok(()) };
    if bytes > total / 2 {
        let gib = |bytes: usize| bytes as f64 / (1u64 << 30) as f64;
        bail!(
            "--episodes {episodes} may record up to {frames} frames, about {:.1} GiB, more than half this machine's {:.1} GiB (accepted here: at most about {} episodes)",
            gib(bytes),
            gib(total),
            total / 2 / ((spec.max_steps + 1) * spec.observation.bytes()).max(1)
        );
    }
    Ok(())
}
