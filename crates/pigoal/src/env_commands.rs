//! `pigoal env …`: list, draw, check and benchmark the environments.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use pigoal_envs::analysis::{self, Reachability};
use pigoal_envs::apartment::{self, PRODUCTS, Task};
use pigoal_envs::{
    Colour, EnvConfig, EpisodeRng, GoalMdp, GoalPool, TabularEnv, VecEnv, env_names, goal_vectors, world_file,
};
use pigoal_text::{EmbeddingCache, ModelFiles, PoolingSettings, SentenceEncoder};
use rand::{RngExt, SeedableRng};

use crate::world_args::WorldArgs;
use pigoal_experiment::overrides;

#[derive(Subcommand)]
pub enum EnvCommand {
    /// List the benchmarks and their presets with their sizes.
    List,
    /// Draw sample goals (top row) beside their goal states (bottom row) into a PNG.
    Show {
        #[command(flatten)]
        env: EnvArgs,
        /// Output PNG file [default: ENV-PRESET.png]
        #[arg(long)]
        out: Option<PathBuf>,
        /// Number of goals to show.
        #[arg(long, default_value_t = 8)]
        columns: usize,
        /// Magnification of each image.
        #[arg(long, default_value_t = 3)]
        zoom: usize,
    },
    /// Verify that a benchmark is well formed and print its figures (every preset unless
    /// --preset names one).
    Check {
        #[command(flatten)]
        env: EnvArgs,
    },
    /// Recompute the shipped SBERT vectors of the built-in text goals (needs the model).
    EmbedGoals {
        /// Output embedding cache [default: the shipped file in the repository]
        #[arg(long, default_value = goal_vectors::SHIPPED_PATH)]
        out: PathBuf,
    },
    /// Write the whole finite MDP as NumPy arrays (.npz), for use from Python (python/pigoal_env).
    Export {
        #[command(flatten)]
        env: EnvArgs,
        /// The .npz file to write.
        #[arg(long, value_name = "FILE.npz")]
        out: PathBuf,
    },
    /// Measure environment steps per second with a random policy, on one thread.
    Bench {
        #[command(flatten)]
        env: EnvArgs,
        /// Number of environments stepped in lock step.
        #[arg(long, default_value_t = 16)]
        envs: usize,
        /// How long to measure, in seconds.
        #[arg(long, default_value_t = 3.0)]
        seconds: f64,
        /// Seed of the episodes and of the random policy.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
}

/// Which benchmark to build, and how.
#[derive(Args)]
pub struct EnvArgs {
    #[command(flatten)]
    world: WorldArgs,
    /// Override a configuration key of the preset, e.g. `--set goals=16` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

impl EnvArgs {
    /// The configurations selected: the named preset, or every preset when `all` and none is named.
    fn configs(&self, all: bool) -> Result<Vec<(String, EnvConfig)>> {
        let env = self.world.env_name();
        let presets: Vec<String> = match &self.world.preset {
            None if all || EnvConfig::only_preset(env).is_some() => {
                EnvConfig::preset_names(env)?.iter().map(|p| p.to_string()).collect()
            }
            _ => vec![self.world.preset_name().to_string()],
        };
        presets
            .into_iter()
            .map(|preset| {
                let mut config =
                    overrides::apply(&EnvConfig::preset(env, &preset)?, &self.overrides, &["env"])?;
                if let Some(seed) = self.world.layout_seed {
                    config.set_layout_seed(seed)?;
                }
                config.validate()?;
                Ok((preset, config))
            })
            .collect()
    }

    fn config(&self) -> Result<(String, EnvConfig)> {
        Ok(self.configs(false)?.remove(0))
    }
}

pub fn run(command: EnvCommand) -> Result<ExitCode> {
    match command {
        EnvCommand::List => list(),
        EnvCommand::Show { env, out, columns, zoom } => show(&env, out, columns, zoom),
        EnvCommand::Check { env } => check(&env),
        EnvCommand::EmbedGoals { out } => embed_goals(&out),
        EnvCommand::Bench { env, envs, seconds, seed } => bench(&env, envs, seconds, seed),
        EnvCommand::Export { env, out } => {
            if out.extension().and_then(|e| e.to_str()) != Some("npz") {
                anyhow::bail!("--out {}: accepted a .npz file", out.display());
            }
            let (preset, config) = env.config()?;
            let world = config.build()?;
            world_file::write(&world, &preset, &out)?;
            println!(
                "wrote {}: {} / {preset}, {} states, {} goals",
                out.display(),
                world.name(),
                world.num_states(),
                world.num_goals()
            );
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn list() -> Result<ExitCode> {
    println!(
        "{:<22} {:<7} {:>7} {:>6} {:>9} {:<14} {:>7} {:>5}",
        "env", "preset", "states", "goals", "held-out", "goal form", "actions", "T"
    );
    for env in env_names() {
        for preset in EnvConfig::preset_names(env)? {
            let config = EnvConfig::preset(env, preset)?;
            let spec = config.spec()?;
            let (goals, held_out) = config.num_goals()?;
            println!(
                "{env:<22} {preset:<7} {:>7} {goals:>6} {held_out:>9} {:<14} {:>7} {:>5}",
                config.num_states()?,
                spec.goal.to_string(),
                spec.num_actions,
                spec.max_steps
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn show(args: &EnvArgs, out: Option<PathBuf>, columns: usize, zoom: usize) -> Result<ExitCode> {
    if !(1..=16).contains(&zoom) {
        bail!("--zoom {zoom} cannot work (accepted 1 to 16)");
    }
    if columns == 0 {
        bail!("--columns 0 cannot work (accepted 1 or more)");
    }
    let (preset, config) = args.config()?;
    let out = out.unwrap_or_else(|| PathBuf::from(format!("{}-{preset}.png", config.name())));
    if out.extension().is_none_or(|ext| !ext.eq_ignore_ascii_case("png")) {
        bail!("--out {} is not a .png file (accepted: a path ending in .png)", out.display());
    }
    let shown = config.show(columns, zoom)?;
    let colour = match shown.colour {
        Colour::Grey => image::ExtendedColorType::L8,
        Colour::Rgb => image::ExtendedColorType::Rgb8,
    };
    write_png(&out, shown.width as u32, shown.height as u32, &shown.pixels, colour)?;
    println!("wrote {} ({}x{}): {}", out.display(), shown.width, shown.height, shown.about);
    for caption in shown.captions {
        println!("  {caption}");
    }
    Ok(ExitCode::SUCCESS)
}

/// Embeds every product name and the goal texts of every preset's default layout of the
/// text-goal benchmarks with the real model, and writes them as the shipped cache.
fn embed_goals(out: &Path) -> Result<ExitCode> {
    let mut texts: Vec<String> = PRODUCTS.iter().map(|p| p.name.to_string()).collect();
    for task in [Task::ObjectSearch, Task::EmbodiedQa] {
        for preset in apartment::PRESETS {
            let (_, goals) = apartment::ApartmentConfig::preset(task, preset)?.generate(task)?;
            texts.extend(goals.into_iter().map(|goal| goal.text));
        }
    }
    let mut seen = std::collections::HashSet::new();
    texts.retain(|text| seen.insert(text.clone()));
    let files = ModelFiles::locate_all_minilm(None)?;
    let encoder = SentenceEncoder::load(&files, PoolingSettings::SENTENCE_TRANSFORMERS)?;
    let vectors = encoder.embed(&texts, 64, |_| {})?;
    let count = texts.len();
    EmbeddingCache::new(texts, vectors, encoder.identity().clone()).save(out)?;
    println!("wrote {} goal-text vectors to {}", count, out.display());
    Ok(ExitCode::SUCCESS)
}

/// Writes a PNG through a temporary file, so a failure leaves any existing file intact.
fn write_png(
    out: &Path,
    width: u32,
    height: u32,
    pixels: &[u8],
    colour: image::ExtendedColorType,
) -> Result<()> {
    let temporary = out.with_extension("png.partial");
    image::save_buffer_with_format(&temporary, pixels, width, height, colour, image::ImageFormat::Png)
        .with_context(|| format!("cannot write {}", temporary.display()))?;
    std::fs::rename(&temporary, out).with_context(|| format!("cannot write {}", out.display()))
}

fn check(args: &EnvArgs) -> Result<ExitCode> {
    let mut all_well_formed = true;
    for (preset, config) in args.configs(true)? {
        let world = config.build()?;
        all_well_formed &= print_check(&world, &preset);
    }
    Ok(if all_well_formed { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}

/// Prints the figures of one world; returns whether it is well formed.
fn print_check(world: &GoalMdp, preset: &str) -> bool {
    let spec = world.spec();
    let (train, held_out) = (world.goals(GoalPool::Train).len(), world.goals(GoalPool::HeldOut).len());
    println!(
        "{} / {preset} (layout seed {}): {} states, {} goals ({train} train, {held_out} held out), observation {}, goal {}, {} actions, T = {}",
        world.name(),
        world.layout_seed(),
        world.num_states(),
        world.num_goals(),
        spec.observation,
        spec.goal,
        spec.num_actions,
        spec.max_steps
    );
    let reach = analysis::reachability(world);
    println!("  reachability: every goal within T from every start: {}", yes_no(reach.all_within_limit()));
    if let Some((goal, start)) = reach.example {
        println!(
            "    e.g. goal {} ({}) from state {start} ({}): {} unreachable pairs, {} beyond T",
            goal.0,
            world.goal_label(goal),
            world.state_label(start),
            reach.unreachable,
            reach.beyond_limit
        );
    }
    println!("  shortest-path lengths over (goal, start) pairs: {}", histogram(&reach));
    let goal_states = analysis::goal_states(world);
    println!(
        "  goal states per goal: min {}, mean {:.2}, max {}; goals sharing a goal state with another goal: {}",
        goal_states.min, goal_states.mean, goal_states.max, goal_states.goals_sharing
    );
    let aliasing = analysis::aliasing(world);
    println!(
        "  observations: {} distinct for {} states; states with an identical twin: {}; goals whose goal state looks like a non-goal state: {}",
        aliasing.distinct_observations,
        world.num_states(),
        aliasing.aliased_states,
        aliasing.goals_with_lookalike
    );
    let random = |pool| {
        if world.goals(pool).is_empty() {
            "-".to_string()
        } else {
            format!("{:.4}", analysis::random_policy_success(world, pool))
        }
    };
    println!(
        "  random policy success rate (exact, absorbing Markov chain): train {}, held-out {}",
        random(GoalPool::Train),
        random(GoalPool::HeldOut)
    );
    let well_formed = reach.all_within_limit() && aliasing.goals_with_lookalike == 0;
    println!("  well formed: {}", yes_no(well_formed));
    well_formed
}

fn yes_no(flag: bool) -> &'static str {
    if flag { "yes" } else { "NO" }
}

fn histogram(reach: &Reachability) -> String {
    let body: Vec<String> = reach
        .histogram
        .iter()
        .enumerate()
        .filter(|(_, n)| **n > 0)
        .map(|(d, n)| format!("{d}: {n}"))
        .collect();
    format!("{} (mean {:.2}, max {})", body.join(", "), reach.mean(), reach.histogram.len().saturating_sub(1))
}

fn bench(args: &EnvArgs, num_envs: usize, seconds: f64, seed: u64) -> Result<ExitCode> {
    if !(1..=65_536).contains(&num_envs) {
        bail!("--envs {num_envs} cannot work (accepted 1 to 65536)");
    }
    if !(seconds > 0.0 && seconds <= 3600.0) {
        bail!("--seconds {seconds} cannot work (accepted more than 0, at most 3600)");
    }
    let (preset, config) = args.config()?;
    let world = config.build()?;
    let spec = *world.spec();
    let envs =
        (0..num_envs).map(|_| TabularEnv::new(world.clone(), GoalPool::Train)).collect::<Result<_, _>>()?;
    let mut vec_env = VecEnv::new(envs, seed)?;
    let mut policy_rng = EpisodeRng::seed_from_u64(seed);
    policy_rng.set_stream(u64::MAX);
    let mut actions = vec![0; num_envs];
    let (mut steps, mut episodes, mut successes) = (0u64, 0u64, 0u64);
    let rounds_per_check = (100_000 / num_envs).max(1);
    let start = Instant::now();
    while start.elapsed().as_secs_f64() < seconds {
        for _ in 0..rounds_per_check {
            for action in &mut actions {
                *action = policy_rng.random_range(0..spec.num_actions);
            }
            let batch = vec_env.step(&actions);
            for env in 0..num_envs {
                episodes += batch.done(env) as u64;
                successes += batch.reached(env) as u64;
            }
        }
        steps += (rounds_per_check * num_envs) as u64;
    }
    let elapsed = start.elapsed().as_secs_f64();
    std::hint::black_box(vec_env.batch().observations());
    println!("{} / {preset} ({}): {:.0} env steps/s", world.name(), spec.observation, steps as f64 / elapsed);
    println!(
        "  method: {steps} steps in {elapsed:.2} s; {num_envs} environments in lock step on one thread, uniformly random actions, \
         each step's {}-byte observation copied into the batch buffer, finished episodes reset automatically",
        spec.observation.bytes()
    );
    println!(
        "  random-policy episodes: {episodes}, success rate {:.4} (compare `pigoal env check`)",
        successes as f64 / episodes.max(1) as f64
    );
    Ok(ExitCode::SUCCESS)
}
