//! Measures the resident memory of a full replay memory: fills a 1M-frame `TrajectoryReplay`
//! with random-policy episodes of Object Manipulation `tiny` (48×48 observations and image
//! goals, as `paper`; the world's size does not change a replay's) and prints the process's
//! peak resident set (VmHWM).
//!
//! cargo run --release -p pigoal-agents --example replay_memory [-- CAPACITY]

use pigoal_agents::replay::TrajectoryReplay;
use pigoal_envs::{EnvConfig, EpisodeRng, GoalPool, TabularEnv, VecEnv};
use rand::{RngExt, SeedableRng};

fn peak_resident_mib() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|line| line.strip_prefix("VmHWM:"))
        .and_then(|kb| kb.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn main() {
    let capacity: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(1_000_000);
    let world = EnvConfig::preset("object-manipulation", "tiny").unwrap().build().unwrap();
    let num_envs = 8;
    let envs = (0..num_envs).map(|_| TabularEnv::new(world.clone(), GoalPool::Train).unwrap()).collect();
    let mut vec_env = VecEnv::new(envs, 0).unwrap();
    let spec = *world.spec();
    let before = peak_resident_mib();
    let mut replay = TrajectoryReplay::new(spec.observation, spec.goal, num_envs, capacity, 10_000);
    for env in 0..num_envs {
        replay.start_episode(env, vec_env.batch().observation(env), vec_env.batch().goal_input(env));
    }
    let mut rng = EpisodeRng::seed_from_u64(1);
    let mut actions = vec![0; num_envs];
    // Twice the capacity, so the ring wraps and every slot holds a frame.
    for _ in 0..2 * capacity / num_envs {
        for action in &mut actions {
            *action = rng.random_range(0..spec.num_actions);
        }
        let batch = vec_env.step(&actions);
        for (env, &action) in actions.iter().enumerate() {
            let done = batch.done(env);
            let next = if done { batch.final_observation(env) } else { batch.observation(env) };
            replay.record_step(env, action, next, batch.reached(env), done);
            if done {
                replay.start_episode(env, batch.observation(env), batch.goal_input(env));
            }
        }
    }
    let frames_mib = (capacity * spec.observation.bytes()) as f64 / (1024.0 * 1024.0);
    println!(
        "replay of {capacity} frames at {}: peak resident {:.0} MiB ({:.0} MiB before the replay; the frames alone are {frames_mib:.0} MiB)",
        spec.observation,
        peak_resident_mib(),
        before
    );
}
