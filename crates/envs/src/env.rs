//! The agent-side interface of a goal-conditioned environment.
//!
//! The paper's setting (section III-A) is a goal space *unknown to the agent*: each episode a
//! goal is commanded, the agent gets its goal input and learns only whether the commanded goal
//! is reached. [`GoalEnv`] is exactly that surface. Goal identities live in [`EpisodeRecord`],
//! reached through the separate [`EpisodeLog`] trait that evaluation and logging use; nothing an
//! agent receives ([`GoalEnv`], [`crate::ObservationBatch`]) carries a goal id, the goal set or a
//! test of another goal.

use rand_chacha::ChaCha8Rng;

use crate::spec::{EnvSpec, StepOutcome};

/// pigoal's one kind of random generator, ChaCha8. The name is historical: it draws the
/// episodes (which goal is commanded, which start state), and every other seeded draw too —
/// the agent's exploration, replay sampling, reparameterisation noise and augmentations, the
/// layouts of generated worlds, and evaluation's ε — each from its own seed and stream.
///
/// ChaCha8 is seedable, portable and serialisable, so runs replay bit for bit and each
/// generator can be saved with a checkpoint.
pub type EpisodeRng = ChaCha8Rng;

/// A borrowed observation or goal input, in the environment's [`crate::InputForm`] for it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum InputRow<'a> {
    /// Image pixels, row-major, channels last.
    Image(&'a [u8]),
    /// A vector (a sentence embedding, a state vector).
    Vector(&'a [f32]),
}

impl InputRow<'_> {
    /// Number of scalars: pixels or vector entries.
    pub fn len(&self) -> usize {
        match self {
            InputRow::Image(pixels) => pixels.len(),
            InputRow::Vector(values) => values.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A goal-conditioned environment as the agent sees it.
///
/// `reset` commands a goal and a start state drawn from the given generator; `step` applies
/// an action. The current observation and the goal input are borrowed, so a finite environment
/// can hand out rows of a table it rendered once.
pub trait GoalEnv {
    /// The static description: observation shape, goal form, number of actions, T.
    fn spec(&self) -> &EnvSpec;

    /// Starts an episode: draws the commanded goal and the start state from `rng`.
    fn reset(&mut self, rng: &mut EpisodeRng);

    /// Applies `action` (in `0..spec().num_actions`) and says whether the commanded goal is
    /// reached now or the episode is truncated.
    ///
    /// # Panics
    /// If `action` is out of range or no episode has been started.
    fn step(&mut self, action: usize) -> StepOutcome;

    /// The current observation, in `spec().observation`'s form.
    fn observation(&self) -> InputRow<'_>;

    /// The goal input of the commanded goal.
    fn goal_input(&self) -> InputRow<'_>;
}

/// Identifies a goal of an environment's goal set, for evaluation and logging only.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
pub struct GoalId(pub u32);

impl GoalId {
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// Which part of the goal set an environment commands from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum GoalPool {
    /// The training goals (every goal when nothing is held out).
    #[default]
    Train,
    /// The held-out goals, commanded only in evaluation.
    HeldOut,
}

/// The evaluator's view of an episode: which goal was commanded. Never given to an agent.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct EpisodeRecord {
    pub goal: GoalId,
    pub pool: GoalPool,
}

/// The world-side companion of [`GoalEnv`]: tells evaluation and logging what was commanded.
pub trait EpisodeLog {
    /// The record of the current episode.
    ///
    /// # Panics
    /// If no episode has been started.
    fn episode_record(&self) -> EpisodeRecord;
}

/// An environment whose running episode can be saved and continued, for exact resume.
pub trait ResumableEnv {
    /// All the environment holds of its running episode beyond its world. World-side.
    type Episode: Clone + std::fmt::Debug + PartialEq + serde::Serialize + serde::de::DeserializeOwned;

    /// The running episode, if one has started.
    fn episode_state(&self) -> Option<Self::Episode>;

    /// Continues `episode` (from [`Self::episode_state`] of an environment of the same world
    /// and goals); refuses one that cannot belong to this world.
    fn restore_episode(&mut self, episode: Self::Episode) -> Result<(), RestoreError>;
}

/// A saved episode or environment state that cannot be continued here: it is of another
/// world, or of another number of environments. The message says which.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("{0}")]
pub struct RestoreError(pub String);

/// Which goal each episode commands: drawn uniformly from a pool's goals (training), or a
/// list in turn, cycling (evaluation episodes that cover every goal equally).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GoalSchedule {
    pool: GoalPool,
    in_turn: Option<(Vec<GoalId>, usize)>,
}

impl GoalSchedule {
    /// Goals drawn uniformly from `pool`.
    pub fn uniform(pool: GoalPool) -> Self {
        Self { pool, in_turn: None }
    }

    /// `goals` of `pool` in this order, one per episode.
    ///
    /// # Panics
    /// If `goals` is empty.
    pub fn in_turn(pool: GoalPool, goals: Vec<GoalId>) -> Self {
        assert!(!goals.is_empty(), "at least one goal to command");
        Self { pool, in_turn: Some((goals, 0)) }
    }

    pub fn pool(&self) -> GoalPool {
        self.pool
    }

    /// The goals this schedule may command, of `pool_goals` (the pool's goals).
    pub fn goals<'a>(&'a self, pool_goals: &'a [GoalId]) -> &'a [GoalId] {
        self.in_turn.as_ref().map_or(pool_goals, |(goals, _)| goals)
    }

    /// The next episode's goal: the next in turn, or one of `pool_goals` drawn from `rng`.
    pub fn next(&mut self, pool_goals: &[GoalId], rng: &mut EpisodeRng) -> GoalId {
        use rand::RngExt;
        match &mut self.in_turn {
            Some((goals, next)) => {
                *next += 1;
                goals[(*next - 1) % goals.len()]
            }
            None => pool_goals[rng.random_range(0..pool_goals.len())],
        }
    }
}

/// The world side of a family of environments: what evaluation, logging and checkpoints need
/// to know (the goal set, its pools and labels), and how to make its environments. Training is
/// generic over it; an agent only ever gets the environments, through [`GoalEnv`].
///
/// [`crate::GoalMdp`] is the world of every finite table; a world that computes or renders its
/// observations at each step implements it too (`crates/experiment/examples/point_room.rs`).
pub trait World: Send + Sync {
    type Env: GoalEnv + EpisodeLog + ResumableEnv;

    /// The world's name, e.g. `object-manipulation`.
    fn name(&self) -> &str;

    /// The seed the world was generated from.
    fn layout_seed(&self) -> u64;

    /// What its environments' agents may know.
    fn spec(&self) -> &EnvSpec;

    /// The goals of `pool`, in a fixed order.
    fn goals(&self, pool: GoalPool) -> &[GoalId];

    /// A human-readable name of `goal`, for evaluation reports.
    fn goal_label(&self, goal: GoalId) -> &str;

    /// An environment of `world` commanding goals by `schedule`.
    fn env(world: &std::sync::Arc<Self>, schedule: GoalSchedule) -> Self::Env;
}
