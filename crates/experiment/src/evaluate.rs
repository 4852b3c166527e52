//! Greedy (or ε-greedy) evaluation on a fixed, seeded set of episodes that commands every goal
//! of a pool equally often.

use std::sync::Arc;

use pigoal_agents::Agent;
use pigoal_envs::{EmptyPoolError, EpisodeRng, GoalId, GoalPool, GoalSchedule, VecEnv, World};
use rand::{RngExt, SeedableRng};
use serde::Serialize;

/// The greedy policy's success over a set of evaluation episodes, overall and per goal.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Evaluation {
    pub episodes: usize,
    pub successes: usize,
    /// One entry per goal of the pool, in the pool's order.
    pub per_goal: Vec<GoalResult>,
}

/// How one goal fared in an evaluation.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GoalResult {
    pub goal: u32,
    pub label: String,
    pub episodes: usize,
    pub successes: usize,
}

impl Evaluation {
    pub fn success_rate(&self) -> f64 {
        self.successes as f64 / self.episodes.max(1) as f64
    }
}

impl GoalResult {
    pub fn success_rate(&self) -> f64 {
        self.successes as f64 / self.episodes.max(1) as f64
    }
}

/// The number of episodes an evaluation of `requested` episodes runs on a pool of `goals`
/// goals: rounded up to a multiple of `goals`, so each goal gets the same number.
pub fn episodes_covering(requested: usize, goals: usize) -> usize {
    requested.div_ceil(goals.max(1)) * goals.max(1)
}

/// Runs at least `episodes` episodes (see [`episodes_covering`]) on the goals of `pool`, each
/// goal commanded equally often, with starts drawn from `seed` — the same set at every call
/// with the same arguments — in `num_envs` environments stepped together, for every seed of
/// the agent's group at once. The policy is greedy, but for a random action with probability
/// `epsilon` (drawn from `seed` too; 0 is purely greedy, 0.05 what DQN's Atari evaluations
/// used). Returns each seed's evaluation, the same as it would get alone: a seed whose
/// episodes are done is stepped on with the others, uncounted.
pub fn evaluate<W: World>(
    agent: &Agent,
    world: &Arc<W>,
    pool: GoalPool,
    episodes: usize,
    num_envs: usize,
    seed: u64,
    epsilon: f64,
) -> Result<Vec<Evaluation>, EmptyPoolError> {
    let goals = world.goals(pool).to_vec();
    if goals.is_empty() {
        return Err(EmptyPoolError { env: world.name().to_string(), pool });
    }
    let episodes = episodes_covering(episodes, goals.len());
    // Episode k commands goal k mod G; environment i runs episodes i, i + N, i + 2N, …
    let num_envs = num_envs.min(episodes);
    let schedules: Vec<Vec<GoalId>> = (0..num_envs)
        .map(|env| (env..episodes).step_by(num_envs).map(|k| goals[k % goals.len()]).collect())
        .collect();
    let quota: Vec<usize> = schedules.iter().map(Vec::len).collect();
    let mut seeds: Vec<SeedEvaluation<W::Env>> = (0..agent.num_seeds())
        .map(|_| {
            let envs = schedules
                .iter()
                .map(|goals| W::env(world, GoalSchedule::in_turn(pool, goals.clone())))
                .collect();
            let mut rng = EpisodeRng::seed_from_u64(seed);
            rng.set_stream(0x0E5_0E5);
            SeedEvaluation {
                vec_env: VecEnv::new(envs, seed).expect("environments of one world share a spec"),
                finished: vec![0; num_envs],
                per_goal: goals
                    .iter()
                    .map(|&goal| GoalResult {
                        goal: goal.0,
                        label: world.goal_label(goal).to_string(),
                        episodes: 0,
                        successes: 0,
                    })
                    .collect(),
                rng,
            }
        })
        .collect();
    let slot = |goal: GoalId| goals.iter().position(|&g| g == goal).expect("a goal of the pool");
    let num_actions = world.spec().num_actions;
    let done = |s: &SeedEvaluation<W::Env>| s.finished.iter().zip(&quota).all(|(done, quota)| done >= quota);
    while !seeds.iter().all(done) {
        let batches: Vec<_> = seeds.iter().map(|s| s.vec_env.batch()).collect();
        let all_actions = agent.greedy(&batches);
        for (evaluation, mut actions) in seeds.iter_mut().zip(all_actions) {
            if epsilon > 0.0 {
                for action in &mut actions {
                    if evaluation.rng.random_bool(epsilon) {
                        *action = evaluation.rng.random_range(0..num_actions);
                    }
                }
            }
            evaluation.vec_env.step(&actions);
            for (env, episode) in evaluation.vec_env.finished_episodes().iter().enumerate() {
                if let Some(episode) = episode
                    && evaluation.finished[env] < quota[env]
                {
                    evaluation.finished[env] += 1;
                    let result = &mut evaluation.per_goal[slot(episode.record.goal)];
                    result.episodes += 1;
                    result.successes += usize::from(episode.reached);
                }
            }
        }
    }
    Ok(seeds
        .into_iter()
        .map(|s| {
            let successes = s.per_goal.iter().map(|g| g.successes).sum();
            Evaluation { episodes, successes, per_goal: s.per_goal }
        })
        .collect())
}

/// One seed's evaluation in progress: its environments, its counts and its ε generator.
struct SeedEvaluation<E> {
    vec_env: VecEnv<E>,
    finished: Vec<usize>,
    per_goal: Vec<GoalResult>,
    rng: EpisodeRng,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn evaluations_are_rounded_up_to_cover_every_goal_equally() {
        assert_eq!(episodes_covering(200, 16), 208);
        assert_eq!(episodes_covering(200, 8), 200);
        assert_eq!(episodes_covering(5, 138), 138);
    }
}
