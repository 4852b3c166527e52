//! Finite goal-conditioned worlds, rendered once into tables, and the environment that runs
//! episodes on them.
//!
//! Every benchmark of the paper has a finite state set (object poses, robot positions and
//! headings), so a world is a [`GoalMdp`]: an observation per state, a transition table, the
//! goal inputs and each goal's goal states. A step is then a table lookup and a borrowed row,
//! which is what makes millions of steps per second possible. [`GoalMdp`] is the world side and
//! knows the goal space; agents only ever see a [`TabularEnv`] through [`GoalEnv`].

use std::sync::Arc;

use rand::RngExt;
use serde::{Deserialize, Serialize};

use crate::env::{
    EpisodeLog, EpisodeRecord, EpisodeRng, GoalEnv, GoalId, GoalInput, GoalPool, GoalSchedule, ResumableEnv,
    World,
};
use crate::goal_rows::GoalRows;
use crate::spec::{EnvSpec, GoalForm, StepOutcome};

/// The parts a benchmark builder assembles into a [`GoalMdp`]; checked by [`GoalMdp::new`].
#[derive(Clone, Debug)]
pub struct MdpParts {
    /// Benchmark name, e.g. `object-manipulation`.
    pub name: String,
    pub spec: EnvSpec,
    /// The seed the world was generated from.
    pub layout_seed: u64,
    /// `num_states × spec.observation.len()` pixels: the observation of each state.
    pub observations: Vec<u8>,
    /// `num_states × spec.num_actions` next states.
    pub transitions: Vec<u32>,
    /// `num_goals × spec.goal.len()` goal inputs.
    pub goal_inputs: GoalRows,
    /// For each goal, the states where it holds.
    pub goal_states: Vec<Vec<u32>>,
    /// A human-readable name per goal (a pose, an object name, a question).
    pub goal_labels: Vec<String>,
    /// A human-readable name per state.
    pub state_labels: Vec<String>,
    /// Goals commanded only in evaluation; the rest are the training goals.
    pub held_out: Vec<GoalId>,
}

/// A malformed world: the parts do not fit together.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MdpError {
    #[error("{what} has {actual} entries, expected {expected}")]
    Size { what: &'static str, actual: usize, expected: usize },
    #[error("the goal inputs are not in the spec's goal form ({form})")]
    GoalForm { form: GoalForm },
    #[error(
        "transition from state {state} by action {action} leads to state {next}, but there are only {num_states} states"
    )]
    Transition { state: usize, action: usize, next: u32, num_states: usize },
    #[error("goal {goal} ({label}) has no goal state")]
    NoGoalState { goal: usize, label: String },
    #[error("goal {goal} ({label}) holds in every state, so no episode can start")]
    NoStartState { goal: usize, label: String },
    #[error("goal {goal} names state {state}, but there are only {num_states} states")]
    GoalState { goal: usize, state: u32, num_states: usize },
    #[error("held-out goal {goal} is not a goal (there are {num_goals}) or is listed twice")]
    HeldOut { goal: usize, num_goals: usize },
    #[error("every goal is held out, so none is left for training")]
    NoTrainGoal,
}

/// A finite goal-conditioned world: the whole MDP of a benchmark, goal space included.
#[derive(Clone, Debug)]
pub struct GoalMdp {
    name: String,
    spec: EnvSpec,
    layout_seed: u64,
    num_states: usize,
    observations: Vec<u8>,
    transitions: Vec<u32>,
    goal_inputs: GoalRows,
    goal_states: Vec<Vec<u32>>,
    goal_labels: Vec<String>,
    state_labels: Vec<String>,
    train_goals: Vec<GoalId>,
    held_out_goals: Vec<GoalId>,
}

impl GoalMdp {
    /// Checks that the parts fit together and builds the world.
    pub fn new(parts: MdpParts) -> Result<Self, MdpError> {
        let MdpParts {
            name,
            spec,
            layout_seed,
            observations,
            transitions,
            goal_inputs,
            mut goal_states,
            goal_labels,
            state_labels,
            held_out,
        } = parts;
        let num_states = state_labels.len();
        let num_goals = goal_labels.len();
        check_size("observations", observations.len(), num_states * spec.observation.len())?;
        check_size("transitions", transitions.len(), num_states * spec.num_actions)?;
        if !goal_inputs.matches(&spec.goal) {
            return Err(MdpError::GoalForm { form: spec.goal });
        }
        check_size("goal inputs", goal_inputs.values(), num_goals * spec.goal.len())?;
        check_size("goal states", goal_states.len(), num_goals)?;
        if let Some((index, &next)) =
            transitions.iter().enumerate().find(|(_, next)| **next as usize >= num_states)
        {
            return Err(MdpError::Transition {
                state: index / spec.num_actions,
                action: index % spec.num_actions,
                next,
                num_states,
            });
        }
        for (goal, states) in goal_states.iter_mut().enumerate() {
            states.sort_unstable();
            states.dedup();
            let label = || goal_labels[goal].clone();
            if states.is_empty() {
                return Err(MdpError::NoGoalState { goal, label: label() });
            }
            if let Some(&state) = states.iter().find(|&&s| s as usize >= num_states) {
                return Err(MdpError::GoalState { goal, state, num_states });
            }
            if states.len() == num_states {
                return Err(MdpError::NoStartState { goal, label: label() });
            }
        }
        let mut is_held_out = vec![false; num_goals];
        for goal in &held_out {
            match is_held_out.get_mut(goal.index()) {
                Some(flag) if !*flag => *flag = true,
                _ => return Err(MdpError::HeldOut { goal: goal.index(), num_goals }),
            }
        }
        let train_goals: Vec<GoalId> =
            (0..num_goals as u32).map(GoalId).filter(|g| !is_held_out[g.index()]).collect();
        if train_goals.is_empty() {
            return Err(MdpError::NoTrainGoal);
        }
        let mut held_out_goals = held_out;
        held_out_goals.sort_unstable();
        Ok(Self {
            name,
            spec,
            layout_seed,
            num_states,
            observations,
            transitions,
            goal_inputs,
            goal_states,
            goal_labels,
            state_labels,
            train_goals,
            held_out_goals,
        })
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    pub fn layout_seed(&self) -> u64 {
        self.layout_seed
    }

    pub fn num_states(&self) -> usize {
        self.num_states
    }

    pub fn num_goals(&self) -> usize {
        self.goal_labels.len()
    }

    /// The observation of `state`.
    pub fn observation(&self, state: u32) -> &[u8] {
        let len = self.spec.observation.len();
        &self.observations[state as usize * len..][..len]
    }

    /// The state reached from `state` by `action`.
    pub fn next_state(&self, state: u32, action: usize) -> u32 {
        self.transitions[state as usize * self.spec.num_actions + action]
    }

    /// The goal input of `goal`.
    /// Every goal's input, one row per goal in id order (for exports and plots).
    pub fn all_goal_inputs(&self) -> &GoalRows {
        &self.goal_inputs
    }

    pub fn goal_input(&self, goal: GoalId) -> GoalInput<'_> {
        let len = self.spec.goal.len();
        self.goal_inputs.row(goal.index(), len)
    }

    /// The states where `goal` holds, sorted.
    pub fn goal_states(&self, goal: GoalId) -> &[u32] {
        &self.goal_states[goal.index()]
    }

    /// Whether `goal` holds in `state`: the function m(s) = g of Eq. (1), world side only.
    pub fn goal_holds(&self, goal: GoalId, state: u32) -> bool {
        self.goal_states[goal.index()].binary_search(&state).is_ok()
    }

    pub fn goal_label(&self, goal: GoalId) -> &str {
        &self.goal_labels[goal.index()]
    }

    pub fn state_label(&self, state: u32) -> &str {
        &self.state_labels[state as usize]
    }

    /// The goals commanded from `pool`.
    pub fn goals(&self, pool: GoalPool) -> &[GoalId] {
        match pool {
            GoalPool::Train => &self.train_goals,
            GoalPool::HeldOut => &self.held_out_goals,
        }
    }

    /// Every goal, training and held-out.
    pub fn all_goals(&self) -> impl Iterator<Item = GoalId> + use<> {
        (0..self.num_goals() as u32).map(GoalId)
    }

    /// Draws a start state uniformly from the states where `goal` does not hold.
    pub fn sample_start(&self, goal: GoalId, rng: &mut EpisodeRng) -> u32 {
        // Rejection sampling: `new` guarantees a non-goal state, and goal states are few.
        loop {
            let state = rng.random_range(0..self.num_states as u32);
            if !self.goal_holds(goal, state) {
                return state;
            }
        }
    }
}

fn check_size(what: &'static str, actual: usize, expected: usize) -> Result<(), MdpError> {
    if actual == expected { Ok(()) } else { Err(MdpError::Size { what, actual, expected }) }
}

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
            return Err(EmptyPoolError { env: mdp.name.clone(), pool });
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

    fn restore_episode(&mut self, episode: Episode) -> Result<(), String> {
        let goal_ok = self.schedule.goals(self.mdp.goals(self.schedule.pool())).contains(&episode.goal);
        if !goal_ok
            || episode.state as usize >= self.mdp.num_states
            || episode.steps >= self.mdp.spec.max_steps
        {
            return Err(format!(
                "episode (goal {}, state {}, step {}) does not belong to {}",
                episode.goal.0, episode.state, episode.steps, self.mdp.name
            ));
        }
        self.episode = Some(episode);
        Ok(())
    }
}

impl GoalEnv for TabularEnv {
    fn spec(&self) -> &EnvSpec {
        &self.mdp.spec
    }

    fn reset(&mut self, rng: &mut EpisodeRng) {
        let goal = self.schedule.next(self.mdp.goals(self.schedule.pool()), rng);
        let state = self.mdp.sample_start(goal, rng);
        self.episode = Some(Episode { goal, state, steps: 0 });
    }

    fn step(&mut self, action: usize) -> StepOutcome {
        let num_actions = self.mdp.spec.num_actions;
        assert!(action < num_actions, "action {action} out of range 0..{num_actions}");
        let mdp = &self.mdp;
        let episode = self.episode.as_mut().expect("no episode started: call reset first");
        episode.state = mdp.next_state(episode.state, action);
        episode.steps += 1;
        let reached = mdp.goal_holds(episode.goal, episode.state);
        StepOutcome { reached, truncated: !reached && episode.steps >= mdp.spec.max_steps }
    }

    fn observation(&self) -> &[u8] {
        self.mdp.observation(self.episode().state)
    }

    fn goal_input(&self) -> GoalInput<'_> {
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
        &self.name
    }

    fn layout_seed(&self) -> u64 {
        self.layout_seed
    }

    fn spec(&self) -> &EnvSpec {
        &self.spec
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

/// A corridor of `length` states for tests: action 0 steps right, action 1 left (walls at the
/// ends); goal `g` holds at the state listed for it; observations are the state index.
#[cfg(test)]
pub(crate) fn corridor(length: u32, goal_states: &[u32], max_steps: usize, held_out: &[u32]) -> GoalMdp {
    use crate::spec::ImageShape;
    let spec = EnvSpec {
        observation: ImageShape::new(1, 1),
        goal: GoalForm::Vector { dim: 1 },
        num_actions: 2,
        max_steps,
    };
    GoalMdp::new(MdpParts {
        name: "corridor".into(),
        spec,
        layout_seed: 0,
        observations: (0..length).map(|s| s as u8).collect(),
        transitions: (0..length).flat_map(|s| [(s + 1).min(length - 1), s.saturating_sub(1)]).collect(),
        goal_inputs: GoalRows::Vectors(goal_states.iter().map(|&s| s as f32).collect()),
        goal_states: goal_states.iter().map(|&s| vec![s]).collect(),
        goal_labels: goal_states.iter().map(|s| format!("at {s}")).collect(),
        state_labels: (0..length).map(|s| format!("cell {s}")).collect(),
        held_out: held_out.iter().map(|&g| GoalId(g)).collect(),
    })
    .expect("a well-formed corridor")
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    fn env_on(world: GoalMdp, pool: GoalPool) -> TabularEnv {
        TabularEnv::new(Arc::new(world), pool).unwrap()
    }

    #[test]
    fn reward_and_the_end_come_exactly_when_the_commanded_goal_is_reached() {
        let mut env = env_on(corridor(6, &[5], 20, &[]), GoalPool::Train);
        let mut rng = EpisodeRng::seed_from_u64(3);
        env.reset(&mut rng);
        let start = env.observation()[0];
        assert_ne!(start, 5, "episodes never start in a goal state");
        for position in start + 1..5 {
            let outcome = env.step(0);
            assert_eq!((outcome, outcome.reward()), (StepOutcome { reached: false, truncated: false }, 0.0));
            assert_eq!(env.observation(), [position]);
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
            if env.observation() == [0] {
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
        assert_eq!(env.observation(), [3]);
        assert!(!env.step(0).reached);
    }

    #[test]
    fn starts_are_uniform_over_the_non_goal_states() {
        let mut env = env_on(corridor(5, &[2], 10, &[]), GoalPool::Train);
        let mut rng = EpisodeRng::seed_from_u64(9);
        let mut counts = [0usize; 5];
        for _ in 0..8000 {
            env.reset(&mut rng);
            counts[env.observation()[0] as usize] += 1;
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

    #[test]
    fn malformed_worlds_are_rejected_with_the_reason() {
        let good = || MdpParts {
            name: "w".into(),
            spec: EnvSpec {
                observation: crate::spec::ImageShape::new(1, 1),
                goal: GoalForm::Vector { dim: 1 },
                num_actions: 1,
                max_steps: 3,
            },
            layout_seed: 0,
            observations: vec![0, 1],
            transitions: vec![1, 0],
            goal_inputs: GoalRows::Vectors(vec![0.5]),
            goal_states: vec![vec![1]],
            goal_labels: vec!["g".into()],
            state_labels: vec!["a".into(), "b".into()],
            held_out: vec![],
        };
        assert!(GoalMdp::new(good()).is_ok());
        let error = |parts: MdpParts| GoalMdp::new(parts).unwrap_err();
        assert_eq!(
            error(MdpParts { transitions: vec![1, 2], ..good() }),
            MdpError::Transition { state: 1, action: 0, next: 2, num_states: 2 }
        );
        assert_eq!(
            error(MdpParts { goal_states: vec![vec![]], ..good() }),
            MdpError::NoGoalState { goal: 0, label: "g".into() }
        );
        assert_eq!(
            error(MdpParts { goal_states: vec![vec![0, 1]], ..good() }),
            MdpError::NoStartState { goal: 0, label: "g".into() }
        );
        assert_eq!(error(MdpParts { held_out: vec![GoalId(0)], ..good() }), MdpError::NoTrainGoal);
        assert_eq!(
            error(MdpParts { observations: vec![0], ..good() }),
            MdpError::Size { what: "observations", actual: 1, expected: 2 }
        );
        assert_eq!(
            error(MdpParts { goal_inputs: GoalRows::Images(vec![0]), ..good() }),
            MdpError::GoalForm { form: GoalForm::Vector { dim: 1 } }
        );
    }
}
