//! Finite goal-conditioned worlds, rendered once into tables.
//!
//! Every benchmark of the paper has a finite state set (object poses, robot positions and
//! headings), so a world is a [`GoalMdp`]: an observation per state, a transition table, the
//! goal inputs and each goal's goal states. A step is then a table lookup and a borrowed row,
//! which is what makes millions of steps per second possible. [`GoalMdp`] is the world side and
//! knows the goal space; agents only ever see its environments ([`crate::TabularEnv`]) through
//! [`crate::GoalEnv`].

use rand::RngExt;

use crate::env::{EpisodeRng, GoalId, GoalPool, InputRow};
use crate::input_rows::InputRows;
use crate::spec::{EnvSpec, InputForm};

/// The most a world's images may take, observations and image goals together: 4 GiB (a
/// million states of 64×64 pixels). A benchmark's sizes are checked against it before anything
/// is rendered, and a world file's arrays before they are inflated.
pub const MAX_WORLD_BYTES: u64 = 4 << 30;

/// The parts a benchmark builder assembles into a [`GoalMdp`]; checked by [`GoalMdp::new`].
#[derive(Clone, Debug)]
pub struct MdpParts {
    /// Benchmark name, e.g. `object-manipulation`.
    pub name: String,
    pub spec: EnvSpec,
    /// The seed the world was generated from.
    pub layout_seed: u64,
    /// `num_states × spec.observation.len()` pixels or floats: the observation of each state.
    pub observations: InputRows,
    /// `num_states × spec.num_actions` next states.
    pub transitions: Vec<u32>,
    /// `num_goals × spec.goal.len()` goal inputs.
    pub goal_inputs: InputRows,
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
    #[error("the {what} are not in the spec's form for them ({form})")]
    Form { what: &'static str, form: InputForm },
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
    observations: InputRows,
    transitions: Vec<u32>,
    goal_inputs: InputRows,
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
        if !observations.matches(&spec.observation) {
            return Err(MdpError::Form { what: "observations", form: spec.observation });
        }
        check_size("observations", observations.values(), num_states * spec.observation.len())?;
        check_size("transitions", transitions.len(), num_states * spec.num_actions)?;
        if !goal_inputs.matches(&spec.goal) {
            return Err(MdpError::Form { what: "goal inputs", form: spec.goal });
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
    pub fn observation(&self, state: u32) -> InputRow<'_> {
        self.observations.row(state as usize, self.spec.observation.len())
    }

    /// The state reached from `state` by `action`.
    pub fn next_state(&self, state: u32, action: usize) -> u32 {
        self.transitions[state as usize * self.spec.num_actions + action]
    }

    /// Every state's observation, one row per state in state order (for exports and plots).
    pub fn all_observations(&self) -> &InputRows {
        &self.observations
    }

    /// Every state's next states, one per action, state after state.
    pub fn all_transitions(&self) -> &[u32] {
        &self.transitions
    }

    /// Every goal's input, one row per goal in id order (for exports and plots).
    pub fn all_goal_inputs(&self) -> &InputRows {
        &self.goal_inputs
    }

    /// The goal input of `goal`.
    pub fn goal_input(&self, goal: GoalId) -> InputRow<'_> {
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

/// A corridor of `length` states for tests: action 0 steps right, action 1 left (walls at the
/// ends); goal `g` holds at the state listed for it; observations are the state index.
#[cfg(test)]
pub(crate) fn corridor(length: u32, goal_states: &[u32], max_steps: usize, held_out: &[u32]) -> GoalMdp {
    use crate::spec::ImageShape;
    let spec = EnvSpec {
        observation: InputForm::Image(ImageShape::new(1, 1)),
        goal: InputForm::Vector { dim: 1 },
        num_actions: 2,
        max_steps,
    };
    GoalMdp::new(MdpParts {
        name: "corridor".into(),
        spec,
        layout_seed: 0,
        observations: InputRows::Images((0..length).map(|s| s as u8).collect()),
        transitions: (0..length).flat_map(|s| [(s + 1).min(length - 1), s.saturating_sub(1)]).collect(),
        goal_inputs: InputRows::Vectors(goal_states.iter().map(|&s| s as f32).collect()),
        goal_states: goal_states.iter().map(|&s| vec![s]).collect(),
        goal_labels: goal_states.iter().map(|s| format!("at {s}")).collect(),
        state_labels: (0..length).map(|s| format!("cell {s}")).collect(),
        held_out: held_out.iter().map(|&g| GoalId(g)).collect(),
    })
    .expect("a well-formed corridor")
}
/// The corridor with vector observations: state `s` is seen as `[s, 1 - s / length]`.
#[cfg(test)]
pub(crate) fn vector_corridor(
    length: u32,
    goal_states: &[u32],
    max_steps: usize,
    held_out: &[u32],
) -> GoalMdp {
    let mut world = corridor(length, goal_states, max_steps, held_out);
    world.spec.observation = InputForm::Vector { dim: 2 };
    world.observations =
        InputRows::Vectors((0..length).flat_map(|s| [s as f32, 1.0 - s as f32 / length as f32]).collect());
    world
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn malformed_worlds_are_rejected_with_the_reason() {
        let good = || MdpParts {
            name: "w".into(),
            spec: EnvSpec {
                observation: InputForm::Vector { dim: 1 },
                goal: InputForm::Vector { dim: 1 },
                num_actions: 1,
                max_steps: 3,
            },
            layout_seed: 0,
            observations: InputRows::Vectors(vec![0.0, 1.0]),
            transitions: vec![1, 0],
            goal_inputs: InputRows::Vectors(vec![0.5]),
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
            error(MdpParts { observations: InputRows::Vectors(vec![0.0]), ..good() }),
            MdpError::Size { what: "observations", actual: 1, expected: 2 }
        );
        assert_eq!(
            error(MdpParts { observations: InputRows::Images(vec![0, 1]), ..good() }),
            MdpError::Form { what: "observations", form: InputForm::Vector { dim: 1 } }
        );
        assert_eq!(
            error(MdpParts { goal_inputs: InputRows::Images(vec![0]), ..good() }),
            MdpError::Form { what: "goal inputs", form: InputForm::Vector { dim: 1 } }
        );
    }
}
