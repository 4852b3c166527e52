//! Learning, not only running: on Object Manipulation `tiny`, the greedy policies of DQN and
//! PI-Goal reach their goals clearly more often than the random policy does.
//!
//! Training is deterministic on CPU, so with a fixed seed each test sees the same run every
//! time on the same build. Each trains 5,000 steps: about 2 (DQN) and 5 (PI-Goal) minutes on
//! a 2-core machine in release mode.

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
        // ε falls to its final value over the first 1,000 of the 5,000 steps.
        agent: AgentConfig { exploration_fraction: 0.2, ..AgentConfig::default() },
        seed: 0,
        steps: 5_000,
        log_interval: 1_000,
        eval_interval: 1_000_000,
        eval_episodes: 1,
    };
    let agent = train(&world, &spec, Device::flex(), |_| Ok(())).unwrap();
    let evaluation = evaluate(&agent, &world, GoalPool::Train, 400, 8, EVAL_SEED).unwrap();
    (evaluation.success_rate(), random)
}

/// One test, the two runs one after the other, so each has a core to itself.
#[test]
fn dqn_and_pi_goal_learn_to_reach_goals_on_tiny() {
    for method in [Method::Dqn, Method::PiGoal] {
        let (success, random) = greedy_success_after_training(method);
        println!("{method} greedy success {success:.3} vs random policy {random:.3}");
        assert!(success > random + 0.1, "{method} greedy success {success:.3} vs random policy {random:.3}");
    }
}
