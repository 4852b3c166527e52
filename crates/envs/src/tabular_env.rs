//! The environment that runs episodes on a [`GoalMdp`]: the agent's side of a finite world.
//!
//! A [`TabularEnv`] holds the shared table and its running episode, and exposes only
//! [`GoalEnv`] and [`EpisodeLog`]; the world it runs on stays private.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::env::{
    EpisodeLog, EpisodeRecord, EpisodeRng, GoalEnv, GoalId, GoalPool, GoalSchedule, InputRow, RestoreError,
    ResumableEnv, World,
};
use crate::spec::{EnvSpec, StepOutcome};
use crate::tabular::GoalMdp;

/// No goal of the requested pool exists (for instance, held-out goals of a world without any).
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("{env} has no {pool:?} goals")]
pub struct EmptyPoolError {
    pub env: String,
    pub pool: GoalPool,
}
/// Runs episodes on a shared [`GoalMdp`], commanding goals by a [`GoalSchedule`].
///
/// It exposes only [`GoalEnv`] and [`EpisodeLog`]: the world it runs on stays private.
#[derive(Clone, Debug)]
pub struct TabularEnv {
    mdp: Arc<GoalMdp>,
    schedule: GoalSchedule,
    episode: Option<Episode>,
}

/// The running episode: all a [`TabularEnv`] holds beyond its world, so it is also what a
/// checkpoint saves of it. World-side; its fields stay private.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    goal: GoalId,
    state: u32,
    steps: usize,
}

impl TabularEnv {
    pub fn new(mdp: Arc<GoalMdp>, pool: GoalPool) -> Result<Self, EmptyPoolError> {
        if mdp.goals(pool).is_empty() {
            return Err(EmptyPoolError { env: mdp.name().to_string(), pool });
        }
        Ok(Self { mdp, schedule: GoalSchedule::uniform(pool), episode: None })
    }

    /// An environment that commands `goals` of `pool` in this order, one per episode, cycling
    /// (start states still drawn at random): evaluation episodes that cover every goal.
    ///
    /// # Panics
    /// If `goals` is empty or holds a goal that is not in `pool`.
    pub fn commanding_in_turn(mdp: Arc<GoalMdp>, pool: GoalPool, goals: Vec<GoalId>) -> Self {
        <GoalMdp as World>::env(&mdp, GoalSchedule::in_turn(pool, goals))
    }

    fn episode(&self) -> &Episode {
        self.episode.as_ref().expect("no episode started: call reset first")
    }
}

impl ResumableEnv for TabularEnv {
    type Episode = Episode;

    fn episode_state(&self) -> Option<Episode> {
        self.episode
    }

    fn restore_episode(&mut self, episode: Episode) -> Result<(), RestoreError> {
        let goal_ok = self.schedule.goals(self.mdp.goals(self.schedule.pool())).contains(&episode.goal);
        if !goal_ok
            || episode.state as usize >= self.mdp.num_states()
            || episode.steps >= self.mdp.spec().max_steps
        {
            return Err(RestoreError(format!(
                "episode (goal {}, state {}, step {}) does not belong to {}",
                episode.goal.0,
                episode.state,
                episode.steps,
                self.mdp.name()
            )));
        }
        self.episode = Some(episode);
        Ok(())
    }
}

impl GoalEnv for TabularEnv {
    fn spec(&self) -> &EnvSpec {
        self.mdp.spec()
    }

    fn reset(&mut self, rng: &mut EpisodeRng) {
        let goal = self.schedule.next(self.mdp.goals(self.schedule.pool()), rng);
        let state = self.mdp.sample_start(goal, rng);
        self.episode = Some(Episode { goal, state, steps: 0 });
    }

    fn step(&mut self, action: usize) -> StepOutcome {
        let num_actions = self.mdp.spec().num_actions;
        assert!(action < num_actions, "action {action} out of range 0..{num_actions}");
        let mdp = &self.mdp;
        let episode = self.episode.as_mut().expect("no episode started: call reset first");
        episode.state = mdp.next_state(episode.state, action);
        episode.steps += 1;
        let reached = mdp.goal_holds(episode.goal, episode.state);
        StepOutcome { reached, truncated: !reached && episode.steps >= mdp.spec().max_steps }
    }

    fn observation(&self) -> InputRow<'_> {
        self.mdp.observation(self.episode().state)
    }

    fn goal_input(&self) -> InputRow<'_> {
        self.mdp.goal_input(self.episode().goal)
    }
}

impl EpisodeLog for TabularEnv {
    fn episode_record(&self) -> EpisodeRecord {
        EpisodeRecord { goal: self.episode().goal, pool: self.schedule.pool() }
    }
}

/// Every finite table is a world: its environments are [`TabularEnv`]s.
impl World for GoalMdp {
    type Env = TabularEnv;

    fn name(&self) -> &str {
        GoalMdp::name(self)
    }

    fn layout_seed(&self) -> u64 {
        GoalMdp::layout_seed(self)
    }

    fn spec(&self) -> &EnvSpec {
        GoalMdp::spec(self)
    }

    fn goals(&self, pool: GoalPool) -> &[GoalId] {
        GoalMdp::goals(self, pool)
    }

    fn goal_label(&self, goal: GoalId) -> &str {
        GoalMdp::goal_label(self, goal)
    }

    /// # Panics
    /// If the schedule commands goals in turn and one is not in its pool.
    fn env(world: &Arc<Self>, schedule: GoalSchedule) -> TabularEnv {
        let pool_goals = world.goals(schedule.pool());
        assert!(
            schedule.goals(pool_goals).iter().all(|g| pool_goals.contains(g)),
            "every goal is in the {:?} pool",
            schedule.pool()
        );
        TabularEnv { mdp: world.clone(), schedule, episode: None }
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;
    use crate::tabular::corridor;

    fn env_on(world: GoalMdp, pool: GoalPool) -> TabularEnv {
        TabularEnv::new(Arc::new(world), pool).unwrap()
    }

    /// The corridor cell the environment is in: its one-pixel observation.
    fn cell(env: &TabularEnv) -> u8 {
        let InputRow::Image([cell]) = env.observation() else {
            panic!("a corridor's observation is one pixel")
        };
        *cell
    }

    #[test]
    fn reward_and_the_end_come_exactly_when_the_commanded_goal_is_reached() {
        let mut env = env_on(corridor(6, &[5], 20, &[]), GoalPool::Train);
        let mut rng = EpisodeRng::seed_from_u64(3);
        env.reset(&mut rng);
        let start = cell(&env);
        assert_ne!(start, 5, "episodes never start in a goal state");
        for position in start + 1..5 {
            let outcome = env.step(0);
            assert_eq!((outcome, outcome.reward()), (StepOutcome { reached: false, truncated: false }, 0.0));
            assert_eq!(cell(&env), position);
        }
        let outcome = env.step(0);
        assert_eq!((outcome, outcome.reward()), (StepOutcome { reached: true, truncated: false }, 1.0));
        assert!(outcome.done());
    }

    #[test]
    fn an_episode_is_truncated_after_t_steps_and_truncation_is_not_success() {
        let mut env = env_on(corridor(6, &[5], 4, &[]), GoalPool::Train);
        env.reset(&mut EpisodeRng::seed_from_u64(0));
        let outcomes: Vec<StepOutcome> = (0..4).map(|_| env.step(1)).collect();
        assert!(outcomes[..3].iter().all(|o| !o.done()));
        assert_eq!(outcomes[3], StepOutcome { reached: false, truncated: true });
        assert_eq!(outcomes[3].reward(), 0.0);
    }

    #[test]
    fn reaching_the_goal_on_the_last_step_is_success_not_truncation() {
        let mut env = env_on(corridor(3, &[2], 2, &[]), GoalPool::Train);
        let mut rng = EpisodeRng::seed_from_u64(0);
        loop {
            env.reset(&mut rng);
            if cell(&env) == 0 {
                break;
            }
        }
        assert!(!env.step(0).done());
        assert_eq!(env.step(0), StepOutcome { reached: true, truncated: false });
    }

    #[test]
    fn another_goal_holding_gives_nothing() {
        // Goals at both ends; with goal 0 (state 0) commanded, passing state 3 is no success.
        let world = corridor(4, &[0, 3], 50, &[1]);
        let mut env = env_on(world, GoalPool::Train);
        env.reset(&mut EpisodeRng::seed_from_u64(1));
        assert_eq!(env.episode_record().goal, GoalId(0));
        for _ in 0..3 {
            assert!(!env.step(0).reached);
        }
        assert_eq!(cell(&env), 3);
        assert!(!env.step(0).reached);
    }

    #[test]
    fn starts_are_uniform_over_the_non_goal_states() {
        let mut env = env_on(corridor(5, &[2], 10, &[]), GoalPool::Train);
        let mut rng = EpisodeRng::seed_from_u64(9);
        let mut counts = [0usize; 5];
        for _ in 0..8000 {
            env.reset(&mut rng);
            counts[cell(&env) as usize] += 1;
        }
        assert_eq!(counts[2], 0);
        for count in [counts[0], counts[1], counts[3], counts[4]] {
            assert!((1800..2200).contains(&count), "{counts:?}");
        }
    }

    #[test]
    fn training_commands_only_training_goals_and_evaluation_only_held_out_ones() {
        let world = Arc::new(corridor(10, &[1, 3, 5, 7, 9], 10, &[3, 1]));
        assert_eq!(world.goals(GoalPool::Train), [GoalId(0), GoalId(2), GoalId(4)]);
        assert_eq!(world.goals(GoalPool::HeldOut), [GoalId(1), GoalId(3)]);
        let mut rng = EpisodeRng::seed_from_u64(5);
        for (pool, expected) in [
            (GoalPool::Train, world.goals(GoalPool::Train)),
            (GoalPool::HeldOut, world.goals(GoalPool::HeldOut)),
        ] {
            let mut env = TabularEnv::new(world.clone(), pool).unwrap();
            let mut seen = std::collections::BTreeSet::new();
            for _ in 0..200 {
                env.reset(&mut rng);
                let record = env.episode_record();
                assert_eq!(record.pool, pool);
                seen.insert(record.goal);
            }
            assert_eq!(seen.into_iter().collect::<Vec<_>>(), expected);
        }
    }

    #[test]
    fn an_empty_pool_is_an_error() {
        let world = Arc::new(corridor(4, &[1], 10, &[]));
        let error = TabularEnv::new(world, GoalPool::HeldOut).unwrap_err();
        assert_eq!(error.to_string(), "corridor has no HeldOut goals");
    }
}
