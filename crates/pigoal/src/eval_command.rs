//! `pigoal eval`: the greedy evaluation of a saved agent, per goal, as a table and as JSON.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Result, bail};
use clap::Args;
use pigoal_envs::GoalPool;
use pigoal_experiment::run_config::MAX_EVAL_EPISODES;
use pigoal_experiment::run_dir::{EvaluationRecord, write_atomically};
use pigoal_experiment::{EVAL_SEED, evaluate, load_agent};
use serde::Serialize;

use crate::device::DeviceChoice;
use crate::saved_run::{self, SavedRun};

#[derive(Args)]
pub struct EvalArgs {
    /// The run directory (of `pigoal train`).
    #[arg(long)]
    run: PathBuf,
    /// The checkpoint to evaluate [default: the run's newest].
    #[arg(long, value_name = "FILE.safetensors")]
    checkpoint: Option<PathBuf>,
    /// Episodes per goal pool, rounded up to cover every goal equally, 1 to 100,000 [default:
    /// the run's eval_episodes].
    #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=MAX_EVAL_EPISODES as u64))]
    episodes: Option<usize>,
    /// ε of the evaluation policy, 0 greedy [default: the run's schedule.eval_epsilon].
    #[arg(long)]
    epsilon: Option<f64>,
    /// Where to write the JSON [default: RUN/eval-step-N.json].
    #[arg(long, value_name = "FILE.json")]
    out: Option<PathBuf>,
    /// Where the networks run.
    #[arg(long, value_enum, default_value_t = DeviceChoice::Flex)]
    device: DeviceChoice,
}

/// The JSON `pigoal eval` writes.
#[derive(Serialize)]
struct EvalReport {
    run: String,
    checkpoint: String,
    env_steps: usize,
    eval_seed: u64,
    epsilon: f64,
    evaluations: Vec<EvaluationRecord>,
}

pub fn run(args: EvalArgs) -> Result<ExitCode> {
    let SavedRun { run_dir, config, checkpoint_path: path, checkpoint } =
        saved_run::open(&args.run, args.checkpoint)?;
    let env_steps = checkpoint.env_steps;
    let episodes = args.episodes.unwrap_or(config.schedule.eval_episodes);
    let epsilon = args.epsilon.unwrap_or(config.schedule.eval_epsilon);
    if !(0.0..=1.0).contains(&epsilon) {
        bail!("--epsilon {epsilon} cannot work (accepted 0 to 1)");
    }
    let world = config.env.build()?;
    let agent = load_agent(world.spec(), &config, args.device.device()?, checkpoint)?;
    let mut evaluations = Vec::new();
    for pool in [GoalPool::Train, GoalPool::HeldOut] {
        if world.goals(pool).is_empty() {
            continue;
        }
        let evaluation = evaluate(&agent, &world, pool, episodes, config.agent.num_envs, EVAL_SEED, epsilon)?
            .swap_remove(0);
        evaluations.push(EvaluationRecord::new(env_steps, pool, &evaluation));
    }
    println!(
        "{} {} on {} / {}, checkpoint at step {env_steps}",
        args.run.display(),
        config.method,
        config.env.name(),
        config.preset
    );
    for record in &evaluations {
        print_table(record);
    }
    let out = args.out.unwrap_or_else(|| run_dir.path().join(format!("eval-step-{env_steps}.json")));
    let report = EvalReport {
        run: args.run.display().to_string(),
        checkpoint: path.display().to_string(),
        env_steps,
        eval_seed: EVAL_SEED,
        epsilon,
        evaluations,
    };
    write_atomically(&out, serde_json::to_string_pretty(&report)?.as_bytes())
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", out.display()))?;
    println!("wrote {}", out.display());
    Ok(ExitCode::SUCCESS)
}

fn print_table(record: &EvaluationRecord) {
    let rate = |s: usize, e: usize| s as f64 / e.max(1) as f64;
    println!();
    println!(
        "{} goals: success {:.3} ({} of {} episodes)",
        record.pool,
        rate(record.successes, record.episodes),
        record.successes,
        record.episodes
    );
    let width = record.per_goal.iter().map(|g| g.label.chars().count()).max().unwrap_or(4).clamp(4, 60);
    println!("{:>5}  {:<width$}  {:>8}  {:>7}", "goal", "label", "episodes", "success");
    for goal in &record.per_goal {
        let label: String = goal.label.chars().take(width).collect();
        println!(
            "{:>5}  {label:<width$}  {:>8}  {:>7.3}",
            goal.goal,
            goal.episodes,
            rate(goal.successes, goal.episodes)
        );
    }
}
