//! Training is generic over the world: PI-Goal learns on the example's point room, a world
//! whose position is continuous and whose view is rendered at every step (no table), and on
//! the same room seen as coordinates (vector observations and goals, the MLP torso). About a
//! minute on a 2-core machine in release mode.

use std::sync::Arc;

use burn::tensor::Device;
use pigoal_envs::GoalPool;
use pigoal_experiment::{Choices, EVAL_SEED, Method, RunConfig, Training, evaluate};

#[allow(dead_code)] // the example's main and printer
#[path = "../examples/point_room.rs"]
mod point_room;

mod common;
use common::Quiet;

/// PI-Goal's greedy success on the room's training goals after `steps`, beside a random
/// policy's on the same evaluation episodes.
fn greedy_and_random(view: point_room::View, steps: usize) -> (f64, f64) {
    let choices = Choices {
        method: Some(Method::PiGoal),
        steps: Some(steps),
        sets: vec!["eval_interval=1000000".into()],
        ..Choices::default()
    };
    let config = RunConfig::from_choices(&choices).unwrap();
    let world = Arc::new(point_room::PointRoom::new(view));
    let mut training = Training::new(world.clone(), config, Device::flex()).unwrap();
    training.run(&mut Quiet).unwrap();
    let success = |epsilon| {
        evaluate(training.agent(), &world, GoalPool::Train, 200, 8, EVAL_SEED, epsilon).unwrap()[0]
            .success_rate()
    };
    (success(0.0), success(1.0))
}

#[test]
fn pi_goal_learns_to_reach_goals_in_a_world_that_is_not_a_table() {
    let (greedy, random) = greedy_and_random(point_room::View::Pixels, 8000);
    println!("greedy success {greedy:.3} vs random policy {random:.3}");
    assert!(greedy > random + 0.1, "greedy success {greedy:.3} vs random policy {random:.3}");
}

#[test]
fn pi_goal_learns_from_vector_observations_with_the_mlp_torso() {
    let (greedy, random) = greedy_and_random(point_room::View::Position, 8000);
    println!("greedy success {greedy:.3} vs random policy {random:.3}");
    assert!(greedy > random + 0.2, "greedy success {greedy:.3} vs random policy {random:.3}");
}
