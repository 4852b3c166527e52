//! N environments stepped in lock step into one preallocated batch.
//!
//! The batch layout follows the vectorised environments of Gymnasium and Stable-Baselines3:
//! after [`VecEnv::step`], slot `i` holds the observation to act on next. When that step ended
//! the episode (reached or truncated), the environment was reset at once: slot `i` then holds
//! the new episode's first observation and goal, and the last observation of the finished
//! episode is in [`ObservationBatch::final_observation`]. Nothing is allocated per step.

use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use crate::env::{EpisodeLog, EpisodeRecord, EpisodeRng, GoalEnv, InputRow, RestoreError, ResumableEnv};
use crate::input_rows::InputRows;
use crate::spec::{EnvSpec, InputForm};
use crate::tabular_env::Episode;

/// What the agent receives from N environments: observations, goal inputs and, per
/// environment, whether the last step reached the commanded goal or was truncated.
///
/// It carries no goal ids; those are in [`VecEnv::finished_episodes`] for the evaluator.
#[derive(Clone, Debug)]
pub struct ObservationBatch {
    num_envs: usize,
    spec: EnvSpec,
    observations: InputRows,
    final_observations: InputRows,
    goal_inputs: InputRows,
    reached: Vec<bool>,
    truncated: Vec<bool>,
}

impl ObservationBatch {
    fn new(spec: EnvSpec, num_envs: usize) -> Self {
        Self {
            num_envs,
            spec,
            observations: InputRows::zeros(spec.observation, num_envs),
            final_observations: InputRows::zeros(spec.observation, num_envs),
            goal_inputs: InputRows::zeros(spec.goal, num_envs),
            reached: vec![false; num_envs],
            truncated: vec![false; num_envs],
        }
    }

    /// A batch of `num_envs` environments stepped elsewhere (a Python environment): each
    /// environment's observation (`num_envs` rows of the spec's form), the last observation of the
    /// episodes that just ended (read only where `reached` or `truncated`), the goal inputs of
    /// the episodes now running, and how each environment's last step ended.
    pub fn from_parts(spec: EnvSpec, parts: BatchParts) -> Result<Self, BatchError> {
        let num_envs = parts.reached.len();
        if parts.truncated.len() != num_envs {
            let (actual, expected) = (parts.truncated.len(), num_envs);
            return Err(BatchError { what: "truncated", kind: "flags", actual, expected });
        }
        check_rows("observation", &parts.observations, spec.observation, num_envs)?;
        check_rows("final observation", &parts.final_observations, spec.observation, num_envs)?;
        check_rows("goal input", &parts.goal_inputs, spec.goal, num_envs)?;
        Ok(Self {
            num_envs,
            spec,
            observations: parts.observations,
            final_observations: parts.final_observations,
            goal_inputs: parts.goal_inputs,
            reached: parts.reached,
            truncated: parts.truncated,
        })
    }

    pub fn num_envs(&self) -> usize {
        self.num_envs
    }

    pub fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    /// All observations, one row per environment: the input of one batched forward pass.
    pub fn observations(&self) -> &InputRows {
        &self.observations
    }

    /// The observation environment `env` acts on next.
    pub fn observation(&self, env: usize) -> InputRow<'_> {
        self.observations.row(env, self.spec.observation.len())
    }

    /// The last observation of the episode that environment `env` just finished; meaningful
    /// only where [`Self::done`] is true (it then holds s_T, or the goal state s_g).
    pub fn final_observation(&self, env: usize) -> InputRow<'_> {
        self.final_observations.row(env, self.spec.observation.len())
    }

    /// All goal inputs, one row per environment.
    pub fn goal_inputs(&self) -> &InputRows {
        &self.goal_inputs
    }

    /// The goal input of environment `env`'s current episode.
    pub fn goal_input(&self, env: usize) -> InputRow<'_> {
        self.goal_inputs.row(env, self.spec.goal.len())
    }

    /// The last step of environment `env` reached its commanded goal (reward 1, terminal).
    pub fn reached(&self, env: usize) -> bool {
        self.reached[env]
    }

    /// The last step of environment `env` ran out of time without reaching the goal.
    pub fn truncated(&self, env: usize) -> bool {
        self.truncated[env]
    }

    /// The last step of environment `env` ended its episode, which was then reset.
    pub fn done(&self, env: usize) -> bool {
        self.reached[env] || self.truncated[env]
    }

    fn write_observation(&mut self, env: usize, observation: InputRow<'_>) {
        let len = self.spec.observation.len();
        assert_eq!(
            observation.len(),
            len,
            "environment {env} gave an observation that does not match its spec"
        );
        self.observations.put(env, observation);
    }

    fn write_final_observation(&mut self, env: usize) {
        let len = self.spec.observation.len();
        self.final_observations.put(env, self.observations.row(env, len));
    }

    fn write_goal_input(&mut self, env: usize, goal: InputRow<'_>) {
        let len = self.spec.goal.len();
        assert_eq!(goal.len(), len, "environment {env} gave a goal input that does not match its spec");
        self.goal_inputs.put(env, goal);
    }
}

/// The contents of an [`ObservationBatch`] made elsewhere, row after row per environment.
#[derive(Clone, Debug)]
pub struct BatchParts {
    pub observations: InputRows,
    pub final_observations: InputRows,
    pub goal_inputs: InputRows,
    pub reached: Vec<bool>,
    pub truncated: Vec<bool>,
}

/// Refuses `rows` unless they are `num_envs` rows of `form`.
fn check_rows(
    what: &'static str,
    rows: &InputRows,
    form: InputForm,
    num_envs: usize,
) -> Result<(), BatchError> {
    let expected = num_envs * form.len();
    if !rows.matches(&form) {
        return Err(BatchError { what, kind: "values of the spec's form", actual: 0, expected });
    }
    let actual = rows.values();
    if actual == expected { Ok(()) } else { Err(BatchError { what, kind: "values", actual, expected }) }
}

/// Parts of a batch that disagree with its spec or with each other.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("a batch of {what} {kind}: {actual} where the spec and the number of environments make {expected}")]
pub struct BatchError {
    pub what: &'static str,
    pub kind: &'static str,
    pub actual: usize,
    pub expected: usize,
}

/// How an episode that just finished ended, for evaluation and logging.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FinishedEpisode {
    pub record: EpisodeRecord,
    pub reached: bool,
    /// Number of steps taken.
    pub length: usize,
}

/// Errors in building a [`VecEnv`].
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum VecEnvError {
    #[error("a vectorised environment needs at least one environment")]
    Empty,
    #[error("environment {index} has spec {actual:?}, unlike environment 0's {expected:?}")]
    SpecMismatch { index: usize, expected: Box<EnvSpec>, actual: Box<EnvSpec> },
}

/// Steps N environments of one spec in lock step, resetting finished ones automatically.
pub struct VecEnv<E> {
    envs: Vec<E>,
    rngs: Vec<EpisodeRng>,
    batch: ObservationBatch,
    lengths: Vec<usize>,
    finished: Vec<Option<FinishedEpisode>>,
}

impl<E: GoalEnv + EpisodeLog> VecEnv<E> {
    /// Builds the vectorised environment and resets every environment.
    ///
    /// Environment `i` draws its episodes from ChaCha8 stream `i` of `seed`, so runs replay bit
    /// for bit and adding environments does not change the episodes of the first ones.
    pub fn new(envs: Vec<E>, seed: u64) -> Result<Self, VecEnvError> {
        let spec = *envs.first().ok_or(VecEnvError::Empty)?.spec();
        if let Some((index, env)) = envs.iter().enumerate().find(|(_, env)| *env.spec() != spec) {
            return Err(VecEnvError::SpecMismatch {
                index,
                expected: Box::new(spec),
                actual: Box::new(*env.spec()),
            });
        }
        let rngs = (0..envs.len())
            .map(|index| {
                let mut rng = EpisodeRng::seed_from_u64(seed);
                rng.set_stream(index as u64);
                rng
            })
            .collect();
        let num_envs = envs.len();
        let mut vec_env = Self {
            envs,
            rngs,
            batch: ObservationBatch::new(spec, num_envs),
            lengths: vec![0; num_envs],
            finished: vec![None; num_envs],
        };
        for index in 0..num_envs {
            vec_env.start_episode(index);
        }
        Ok(vec_env)
    }

    pub fn num_envs(&self) -> usize {
        self.envs.len()
    }

    pub fn spec(&self) -> &EnvSpec {
        &self.batch.spec
    }

    /// The current batch.
    pub fn batch(&self) -> &ObservationBatch {
        &self.batch
    }

    /// Applies `actions[i]` to environment `i` and returns the batch of the results.
    ///
    /// # Panics
    /// If `actions.len()` differs from the number of environments or an action is out of range.
    pub fn step(&mut self, actions: &[usize]) -> &ObservationBatch {
        assert_eq!(actions.len(), self.envs.len(), "one action per environment");
        for (index, &action) in actions.iter().enumerate() {
            let outcome = self.envs[index].step(action);
            self.lengths[index] += 1;
            self.batch.reached[index] = outcome.reached;
            self.batch.truncated[index] = outcome.truncated;
            self.batch.write_observation(index, self.envs[index].observation());
            if outcome.done() {
                self.finished[index] = Some(FinishedEpisode {
                    record: self.envs[index].episode_record(),
                    reached: outcome.reached,
                    length: self.lengths[index],
                });
                self.batch.write_final_observation(index);
                self.start_episode(index);
            } else {
                self.finished[index] = None;
            }
        }
        &self.batch
    }

    /// For each environment, the episode its last step finished, if it finished one.
    /// World-side information: for evaluation and logging, not for the agent.
    pub fn finished_episodes(&self) -> &[Option<FinishedEpisode>] {
        &self.finished
    }

    /// The records of the episodes now running. World-side, like [`Self::finished_episodes`].
    pub fn episode_records(&self) -> impl Iterator<Item = EpisodeRecord> + '_ {
        self.envs.iter().map(EpisodeLog::episode_record)
    }

    fn start_episode(&mut self, index: usize) {
        let env = &mut self.envs[index];
        env.reset(&mut self.rngs[index]);
        self.lengths[index] = 0;
        self.batch.write_observation(index, env.observation());
        self.batch.write_goal_input(index, env.goal_input());
    }
}

/// What a [`VecEnv`] holds beyond its world, for a checkpoint: each environment's generator,
/// running episode (`P`, [`ResumableEnv::Episode`]) and episode length. World-side and opaque.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound = "P: Serialize + serde::de::DeserializeOwned")]
pub struct VecEnvState<P = Episode> {
    rngs: Vec<EpisodeRng>,
    episodes: Vec<P>,
    lengths: Vec<usize>,
}

impl<E: GoalEnv + EpisodeLog + ResumableEnv> VecEnv<E> {
    /// The state to continue from, taken between steps.
    pub fn state(&self) -> VecEnvState<E::Episode> {
        VecEnvState {
            rngs: self.rngs.clone(),
            episodes: self
                .envs
                .iter()
                .map(|env| env.episode_state().expect("episodes start in new"))
                .collect(),
            lengths: self.lengths.clone(),
        }
    }

    /// Continues from `state`, taken of a vectorised environment of the same world and size:
    /// the next [`Self::step`] is the one the saved environment would have taken. The batch
    /// holds each running episode's observation and goal input, as after a step that ended none.
    pub fn restore(&mut self, state: VecEnvState<E::Episode>) -> Result<(), RestoreError> {
        let num_envs = self.envs.len();
        if state.rngs.len() != num_envs || state.episodes.len() != num_envs || state.lengths.len() != num_envs
        {
            return Err(RestoreError(format!(
                "the state is of {} environments, not {num_envs}",
                state.rngs.len()
            )));
        }
        for (index, episode) in state.episodes.into_iter().enumerate() {
            self.envs[index].restore_episode(episode)?;
            self.batch.write_observation(index, self.envs[index].observation());
            self.batch.write_goal_input(index, self.envs[index].goal_input());
            self.batch.reached[index] = false;
            self.batch.truncated[index] = false;
            self.finished[index] = None;
        }
        self.rngs = state.rngs;
        self.lengths = state.lengths;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::env::{GoalId, GoalPool};
    use crate::tabular::corridor;
    use crate::tabular_env::TabularEnv;

    /// The corridor cell of a one-pixel observation.
    fn cell(observation: InputRow<'_>) -> u8 {
        let InputRow::Image([cell]) = observation else { panic!("a corridor's observation is one pixel") };
        *cell
    }

    fn vec_env(world: &Arc<crate::GoalMdp>, num_envs: usize, seed: u64) -> VecEnv<TabularEnv> {
        let envs = (0..num_envs).map(|_| TabularEnv::new(world.clone(), GoalPool::Train).unwrap()).collect();
        VecEnv::new(envs, seed).unwrap()
    }

    #[test]
    fn finished_environments_reset_and_keep_their_final_observation() {
        let world = Arc::new(corridor(8, &[7, 0], 30, &[]));
        let mut envs = vec_env(&world, 3, 11);
        let mut finished = 0;
        for _ in 0..200 {
            let starts: Vec<u8> = (0..3).map(|i| cell(envs.batch().observation(i))).collect();
            let records: Vec<_> = envs.episode_records().collect();
            envs.step(&[0, 0, 0]);
            for i in 0..3 {
                if !envs.batch().done(i) {
                    assert_eq!(cell(envs.batch().observation(i)), (starts[i] + 1).min(7));
                    continue;
                }
                finished += 1;
                let episode = envs.finished_episodes()[i].expect("a finished episode is recorded");
                assert_eq!(episode.record, records[i]);
                let goal_state = world.goal_states(episode.record.goal)[0] as u8;
                if episode.reached {
                    assert_eq!(cell(envs.batch().final_observation(i)), goal_state);
                } else {
                    assert!(envs.batch().truncated(i));
                    assert_eq!(episode.length, 30);
                }
                // The slot now holds the new episode: its start and its goal input.
                let new_goal = envs.episode_records().nth(i).unwrap().goal;
                assert_eq!(envs.batch().goal_input(i), world.goal_input(new_goal));
                assert!(!world.goal_holds(new_goal, cell(envs.batch().observation(i)) as u32));
            }
        }
        assert!(finished > 20, "only {finished} episodes finished");
    }

    #[test]
    fn same_seeds_give_the_same_episodes_bit_for_bit() {
        let world = Arc::new(corridor(9, &[0, 4, 8], 6, &[]));
        let trace = |seed| {
            let mut envs = vec_env(&world, 4, seed);
            let mut trace: Vec<u8> = Vec::new();
            for step in 0..300 {
                let actions: Vec<usize> = (0..4).map(|i| (step * 7 + i * 3) % 2).collect();
                let batch = envs.step(&actions);
                if let InputRows::Images(cells) = batch.observations() {
                    trace.extend_from_slice(cells);
                }
                if let InputRows::Vectors(goals) = batch.goal_inputs() {
                    trace.extend(goals.iter().flat_map(|g| g.to_le_bytes()));
                }
                trace.extend((0..4).map(|i| batch.reached(i) as u8 | (batch.truncated(i) as u8) << 1));
            }
            trace
        };
        assert_eq!(trace(42), trace(42));
        assert_ne!(trace(42), trace(43));
    }

    #[test]
    fn adding_environments_leaves_the_episodes_of_the_first_unchanged() {
        let world = Arc::new(corridor(9, &[0, 4, 8], 6, &[]));
        let goals = |num_envs| {
            let mut envs = vec_env(&world, num_envs, 5);
            let mut goals: Vec<GoalId> = Vec::new();
            for _ in 0..50 {
                envs.step(&vec![1; num_envs]);
                goals.push(envs.episode_records().next().unwrap().goal);
            }
            goals
        };
        assert_eq!(goals(1), goals(5));
    }

    #[test]
    fn environments_of_different_specs_cannot_be_batched() {
        let a = TabularEnv::new(Arc::new(corridor(4, &[1], 5, &[])), GoalPool::Train).unwrap();
        let b = TabularEnv::new(Arc::new(corridor(4, &[1], 6, &[])), GoalPool::Train).unwrap();
        assert!(matches!(VecEnv::new(vec![a, b], 0), Err(VecEnvError::SpecMismatch { index: 1, .. })));
        assert!(matches!(VecEnv::<TabularEnv>::new(vec![], 0), Err(VecEnvError::Empty)));
    }

    #[test]
    fn a_restored_state_continues_the_very_same_episodes() {
        let world = Arc::new(corridor(8, &[7, 0, 4], 10, &[]));
        let actions = |t: usize| [t % 2, (t / 3) % 2, 0];
        let mut original = vec_env(&world, 3, 5);
        for t in 0..37 {
            original.step(&actions(t));
        }
        let state = original.state();
        let mut resumed = vec_env(&world, 3, 99);
        resumed.restore(state).unwrap();
        assert_eq!(resumed.batch().observations(), original.batch().observations());
        assert_eq!(resumed.batch().goal_inputs(), original.batch().goal_inputs());
        for t in 37..200 {
            original.step(&actions(t));
            resumed.step(&actions(t));
            assert_eq!(resumed.batch().observations(), original.batch().observations(), "step {t}");
            assert_eq!(resumed.finished_episodes(), original.finished_episodes(), "step {t}");
        }
        let wrong_size = vec_env(&world, 2, 5).state();
        assert_eq!(
            resumed.restore(wrong_size).unwrap_err().to_string(),
            "the state is of 2 environments, not 3"
        );
    }

    #[test]
    fn environments_commanding_in_turn_cycle_through_their_goals() {
        let world = Arc::new(corridor(8, &[7, 0, 4], 3, &[]));
        let goals = vec![GoalId(2), GoalId(0)];
        let envs = vec![TabularEnv::commanding_in_turn(world.clone(), GoalPool::Train, goals)];
        let mut envs = VecEnv::new(envs, 1).unwrap();
        let mut commanded = vec![envs.episode_records().next().unwrap().goal];
        while commanded.len() < 5 {
            envs.step(&[1]);
            if envs.batch().done(0) {
                commanded.push(envs.episode_records().next().unwrap().goal);
            }
        }
        assert_eq!(commanded, [GoalId(2), GoalId(0), GoalId(2), GoalId(0), GoalId(2)]);
    }
}
