//! `pigoal viz goals`: a saved agent's goal representations φ(g) in 2-D (the paper's Fig. 4).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Result, bail};
use clap::{Args, Subcommand};
use pigoal_envs::analysis;
use pigoal_experiment::load_agent;
use pigoal_report::goal_map::{GoalPoint, goal_map, group_by_distance, silhouette};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

use crate::device::DeviceChoice;
use crate::saved_run::{self, SavedRun};

#[derive(Subcommand)]
pub enum VizCommand {
    /// The learned goal representations, PCA-projected: means filled, Gaussian samples faded,
    /// coloured by groups of goals whose goal states are close.
    Goals(GoalsArgs),
}

#[derive(Args)]
pub struct GoalsArgs {
    /// The run directory (of `pigoal train`).
    #[arg(long)]
    run: PathBuf,
    /// The checkpoint [default: the run's newest].
    #[arg(long, value_name = "FILE.safetensors")]
    checkpoint: Option<PathBuf>,
    /// Samples of each goal's Gaussian to draw (at most 1000); none for a method that does not
    /// train σ (DQN, RAD, CURL).
    #[arg(long, default_value_t = 6, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(0..=1000))]
    samples: usize,
    /// Colour groups of goals with close goal states.
    #[arg(long, default_value_t = 6)]
    groups: usize,
    /// The figure [default: RUN/goals-step-N.png, with an SVG beside it].
    #[arg(long, value_name = "FILE.png")]
    out: Option<PathBuf>,
    /// Where the networks run.
    #[arg(long, value_enum, default_value_t = DeviceChoice::Flex)]
    device: DeviceChoice,
}

pub fn run(command: VizCommand) -> Result<ExitCode> {
    let VizCommand::Goals(args) = command;
    if args.groups == 0 {
        bail!("--groups 0 cannot work (accepted 1 or more)");
    }
    let SavedRun { run_dir, config, checkpoint, .. } = saved_run::open(&args.run, args.checkpoint)?;
    let env_steps = checkpoint.env_steps;
    let world = config.env.build()?;
    let agent = load_agent(world.spec(), &config, args.device.device()?, checkpoint)?;
    let goals: Vec<_> = world.all_goals().collect();
    let (means, stds) = agent.goal_representations(0, world.all_goal_inputs());
    let d_z = config.agent.latent_dim;
    // A method whose losses never reach σ (DQN, RAD, CURL) has φ's mean for its goal code and σ
    // at its initial value: samples of it would show the initialisation, not the learning.
    let samples = if config.method.trains_goal_std() { args.samples } else { 0 };
    let groups = group_by_distance(&analysis::goal_distances(&world), args.groups);
    // Samples z = μ + σ ε with ε from a fixed seed: the same figure every time.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x0F16_0004);
    let points: Vec<GoalPoint> = goals
        .iter()
        .enumerate()
        .map(|(i, &goal)| {
            let (mean, std) = (&means[i * d_z..][..d_z], &stds[i * d_z..][..d_z]);
            let samples = (0..samples)
                .map(|_| {
                    mean.iter()
                        .zip(std)
                        .map(|(m, s)| {
                            let e: f32 = StandardNormal.sample(&mut rng);
                            m + s * e
                        })
                        .collect::<Vec<f32>>()
                })
                .collect();
            let held_out = if world.goals(pigoal_envs::GoalPool::HeldOut).contains(&goal) { "*" } else { "" };
            GoalPoint {
                label: format!("{}{held_out}", goal.0),
                group: groups[i],
                mean: mean.to_vec(),
                samples,
            }
        })
        .collect();
    let out = args.out.unwrap_or_else(|| run_dir.path().join(format!("goals-step-{env_steps}.png")));
    let title =
        format!("φ(g) of {} on {} / {} at step {env_steps}", config.method, config.env.name(), config.preset);
    let (png, svg) = goal_map(&out.with_extension(""), &title, &points)?;
    let drawn = if samples == args.samples {
        format!("{samples} samples each")
    } else {
        format!("means only: {} does not train σ of φ(g)", config.method)
    };
    println!(
        "wrote {} and {} ({} goals, {drawn}; colours: {} groups of close goal states; * held out)",
        png.display(),
        svg.display(),
        points.len(),
        groups.iter().max().map_or(0, |m| m + 1)
    );
    if let Some(score) = silhouette(&points) {
        println!(
            "silhouette of the groups in φ's means: {score:.3} (1: tight separate groups; 0: no grouping)"
        );
    }
    Ok(ExitCode::SUCCESS)
}
