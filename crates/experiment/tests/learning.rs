//! Learning, not only running: on Object Manipulation `tiny`, the greedy policies of DQN and
//! PI-Goal reach their goals clearly more often than the random policy does.
//!
//! Training is deterministic on CPU, so with a fixed seed each test sees the same run every
//! time on the same build. DQN trains 5,000 steps, PI-Goal (slower per update) 8,000: 2 and 7
//! minutes on a 2-core machine in release mode.

use std::sync::Arc;

use burn::tensor::Device;
use pigoal_agents::{AgentConfig, Method};
use pigoal_envs::{EnvConfig, GoalPool, analysis};
use pigoal_experiment::{EVAL_SEED, TrainSpec, evaluate, train};

fn greedy_success_after_training(method: Method) -> (f64, f64) {
    let world = Arc::new(EnvConfig::preset("object-manipulation", "tiny").unwrap().build().unwrap());
    let random = analysis::random_policy_success(&world, GoalPool::Train);
    let spec = TrainSpec {
        method,
        agent: AgentConfig::default(),
        seed: 0,
        steps: match method {
            Method::Dqn => 5_000,
            _ => 8_000,
        },
        log_interval: 1_000,
        eval_interval: 1_000_000,
        eval_episodes: 1,
    };
    let agent = train(&world, &spec, Device::flex(), |_| Ok(())).unwrap();
    let evaluation = evaluate(&agent, &world, GoalPool::Train, 400, 8, EVAL_SEED).unwrap();
    (evaluation.success_rate(), random)
}

#[test]
fn dqn_learns_to_reach_goals_on_tiny() {
    let (success, random) = greedy_success_after_training(Method::Dqn);
    println!("dqn greedy success {success:.3} vs random policy {random:.3}");
    assert!(success > random + 0.1, "dqn greedy success {success:.3} vs random policy {random:.3}");
}

#[test]
fn pi_goal_learns_to_reach_goals_on_tiny() {
    let (success, random) = greedy_success_after_training(Method::PiGoal);
    println!("pi-goal greedy success {success:.3} vs random policy {random:.3}");
    assert!(success > random + 0.1, "pi-goal greedy success {success:.3} vs random policy {random:.3}");
}
