//! Learning, not only running: on Object Manipulation `tiny`, the greedy policies of DQN and
//! PI-Goal reach their goals clearly more often than the random policy does.
//!
//! Training is deterministic on CPU, so with a fixed seed each test sees the same run every
//! time on the same build. Each trains 5,000 steps: about 2 (DQN) and 5 (PI-Goal) minutes on
//! a 2-core machine in release mode.

use burn::tensor::Device;
use pigoal_agents::Method;
use pigoal_envs::{GoalPool, analysis};
use pigoal_experiment::{Choices, EVAL_SEED, RunConfig, Training, evaluate};

mod common;
use common::Quiet;

fn greedy_success_after_training(method: Method) -> (f64, f64) {
    // The built-in default run (Object Manipulation `tiny`, 5,000 steps), evaluated once.
    let choices =
        Choices { method: Some(method), sets: vec!["eval_interval=1000000".into()], ..Choices::default() };
    let config = RunConfig::from_choices(&choices).unwrap();
    let world = config.env.build().unwrap();
    let random = analysis::random_policy_success(&world, GoalPool::Train);
    let mut training = Training::new(world.clone(), config, Device::flex()).unwrap();
    training.run(&mut Quiet).unwrap();
    let evaluation =
        evaluate(training.agent(), &world, GoalPool::Train, 400, 8, EVAL_SEED, 0.0).unwrap().swap_remove(0);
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
