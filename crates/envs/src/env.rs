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

/// The random generator of episodes (which goal is commanded, which start state).
///
/// ChaCha8 is seedable, portable and serialisable, so episodes replay bit for bit and the
/// generator can be saved with a checkpoint.
pub type EpisodeRng = ChaCha8Rng;

/// A borrowed goal input in the environment's [`crate::GoalForm`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GoalInput<'a> {
    /// Grey image pixels, row-major.
    Image(&'a [u8]),
    /// A goal vector (a sentence embedding).
    Vector(&'a [f32]),
}

impl GoalInput<'_> {
    /// Number of scalars: pixels or vector entries.
    pub fn len(&self) -> usize {
        match self {
            GoalInput::Image(pixels) => pixels.len(),
            GoalInput::Vector(values) => values.len(),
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

    /// The current observation, `spec().observation.len()` grey pixels.
    fn observation(&self) -> &[u8];

    /// The goal input of the commanded goal.
    fn goal_input(&self) -> GoalInput<'_>;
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
