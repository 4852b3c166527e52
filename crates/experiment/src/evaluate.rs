//! Greedy evaluation on a fixed, seeded set of episodes.

use std::sync::Arc;

use pigoal_agents::Agent;
use pigoal_envs::{EmptyPoolError, GoalMdp, GoalPool, TabularEnv, VecEnv};

/// The greedy policy's success over a set of evaluation episodes.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    pub episodes: usize,
    pub successes: usize,
}

impl Evaluation {
    pub fn success_rate(&self) -> f64 {
        self.successes as f64 / self.episodes.max(1) as f64
    }
}

/// Runs `episodes` greedy episodes on goals of `pool`, drawn from `seed` (so every call with
/// the same seed evaluates the same goals and starts), in `num_envs` environments.
pub fn evaluate(
    agent: &Agent,
    world: &Arc<GoalMdp>,
    pool: GoalPool,
    episodes: usize,
    num_envs: usize,
    seed: u64,
) -> Result<Evaluation, EmptyPoolError> {
    let envs = (0..num_envs).map(|_| TabularEnv::new(world.clone(), pool)).collect::<Result<_, _>>()?;
    let mut vec_env = VecEnv::new(envs, seed).expect("environments of one world share a spec");
    // Each environment runs its share of the episodes, so the set does not depend on timing.
    let quota: Vec<usize> =
        (0..num_envs).map(|i| episodes / num_envs + usize::from(i < episodes % num_envs)).collect();
    let mut finished = vec![0; num_envs];
    let mut successes = 0;
    while finished.iter().zip(&quota).any(|(done, quota)| done < quota) {
        let actions = agent.greedy(vec_env.batch());
        vec_env.step(&actions);
        for (env, episode) in vec_env.finished_episodes().iter().enumerate() {
            if let Some(episode) = episode
                && finished[env] < quota[env]
            {
                finished[env] += 1;
                successes += usize::from(episode.reached);
            }
        }
    }
    Ok(Evaluation { episodes, successes })
}
