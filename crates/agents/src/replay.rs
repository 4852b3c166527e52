//! The replay memory: whole trajectories, stored once, as the sources of every loss.
//!
//! One memory serves the TD loss (s, a, r, s'), the temporally adjacent pairs (s_t, s_{t+1})
//! of Eq. (3) and — through the goal-state buffer — the (g, s_g) pairs of Eq. (4). Each frame
//! is stored once, as `u8` pixels or `f32` values, and linked to the next frame of its
//! trajectory, so there is no
//! separate copy of next observations; each episode's goal input is stored once, not per step.
//! Frames live in a ring: when a frame is overwritten, the transitions that pointed at it are
//! recognised as stale by a write stamp and never sampled.

use rand::RngExt;
use rand::seq::index;
use serde::{Deserialize, Serialize};

use pigoal_envs::{EpisodeRng, InputForm, InputRow, InputRows};

use crate::inputs::extend_with_input;
use crate::snapshot::SnapshotError;

const NO_ACTION: u8 = u8::MAX;

/// Appends row `row` of `rows` (observations or goal inputs) as network input.
fn read_row_into(rows: &InputRows, row: usize, len: usize, out: &mut Vec<f32>) {
    extend_with_input(out, rows.row(row, len));
}

/// Rows stored in `rows`, given `len` values a row; `None` when the store is not whole rows.
fn whole_rows(rows: &InputRows, len: usize) -> Option<usize> {
    let values = rows.values();
    (len > 0 && values.is_multiple_of(len)).then_some(values / len)
}

/// One stored frame and, once the next frame of its trajectory is in, the step out of it.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
struct Slot {
    /// When the frame was written (count of frames before it); tells stale links apart.
    stamp: u64,
    /// The episode's row in the goal store.
    episode: u32,
    /// The action taken from this frame, or `NO_ACTION` for the last frame of a trajectory.
    action: u8,
    /// The step reached the commanded goal: reward 1, terminal.
    reached: bool,
    next: u32,
    next_stamp: u64,
}

/// Where an environment's running trajectory ends in the ring.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
struct Cursor {
    slot: u32,
    stamp: u64,
    episode: u32,
}

/// Sampled transitions as network inputs, in reused buffers.
#[derive(Clone, Debug, Default)]
pub struct TransitionBatch {
    /// s_t, [batch × observation values]: pixels in [0, 1], vectors as they are.
    pub states: Vec<f32>,
    /// s_{t+1}, the next frame of the same trajectory.
    pub next_states: Vec<f32>,
    /// The episode's goal input g.
    pub goals: Vec<f32>,
    pub actions: Vec<i64>,
    /// 1 where the step reached the commanded goal, else 0 (Eq. 1).
    pub rewards: Vec<f32>,
    /// 1 where the step ended the episode by success; truncation is not terminal.
    pub terminal: Vec<f32>,
}

/// Sampled (g, s_g) pairs of episodes that reached their commanded goal.
#[derive(Clone, Debug, Default)]
pub struct GoalStateBatch {
    pub goals: Vec<f32>,
    pub goal_states: Vec<f32>,
}

/// The replay memory of trajectories, with its goal-state buffer. Serialisable whole, for
/// checkpoints.
#[derive(Serialize, Deserialize)]
pub struct TrajectoryReplay {
    obs_len: usize,
    goal_len: usize,
    capacity: usize,
    frames: InputRows,
    slots: Vec<Slot>,
    frames_written: u64,
    episode_goals: InputRows,
    episode_capacity: usize,
    episodes_written: u64,
    cursors: Vec<Option<Cursor>>,
    goal_state_buffer: GoalStateBuffer,
}

impl TrajectoryReplay {
    /// A memory of `capacity` frames (≈ transitions) for `num_envs` environments, and a
    /// goal-state buffer of `goal_state_capacity` pairs. Storage grows as it fills.
    pub fn new(
        observation: InputForm,
        goal: InputForm,
        num_envs: usize,
        capacity: usize,
        goal_state_capacity: usize,
    ) -> Self {
        // Every episode has at least two frames (s_0 and s_1), so half as many goal rows as
        // frames always covers the episodes still in the ring.
        let episode_capacity = capacity.div_ceil(2) + num_envs;
        Self {
            obs_len: observation.len(),
            goal_len: goal.len(),
            capacity,
            frames: InputRows::with_capacity(observation, 0),
            slots: Vec::new(),
            frames_written: 0,
            episode_goals: InputRows::with_capacity(goal, episode_capacity.min(4096)),
            episode_capacity,
            episodes_written: 0,
            cursors: vec![None; num_envs],
            goal_state_buffer: GoalStateBuffer::new(observation, goal, goal_state_capacity),
        }
    }

    /// Checks that this memory, decoded from a checkpoint, is one that `fresh` (built for the
    /// run) could have become: the same sizes, and every index within what is stored. A
    /// checkpoint that passes its checksums but was built inconsistently is refused here,
    /// rather than failing later at an index.
    pub fn check_against(&self, fresh: &TrajectoryReplay) -> Result<(), SnapshotError> {
        let sizes =
            |r: &TrajectoryReplay| (r.obs_len, r.goal_len, r.capacity, r.episode_capacity, r.cursors.len());
        let kinds = |r: &TrajectoryReplay| {
            r.episode_goals.same_kind(&fresh.episode_goals) && r.frames.same_kind(&fresh.frames)
        };
        if sizes(self) != sizes(fresh) || !kinds(self) {
            return Err(SnapshotError::Mismatch(
                "its replay memory has other sizes than this run's configuration makes".into(),
            ));
        }
        let bad =
            |what: &str| Err(SnapshotError::Mismatch(format!("its replay memory is inconsistent ({what})")));
        let frames = self.slots.len();
        if whole_rows(&self.frames, self.obs_len) != Some(frames)
            || frames as u64 != self.frames_written.min(self.capacity as u64)
        {
            return bad("frames");
        }
        let episodes = self.episodes_written.min(self.episode_capacity as u64) as usize;
        if whole_rows(&self.episode_goals, self.goal_len) != Some(episodes) {
            return bad("episode goals");
        }
        let slot_ok = |s: &Slot| {
            (s.episode as usize) < episodes.max(1)
                && s.stamp < self.frames_written
                && (s.action == NO_ACTION || (s.next as usize) < frames)
        };
        if !self.slots.iter().all(slot_ok) {
            return bad("a frame's link");
        }
        let cursor_ok = |c: &Cursor| (c.slot as usize) < frames && (c.episode as usize) < episodes;
        if !self.cursors.iter().flatten().all(cursor_ok) {
            return bad("a running trajectory");
        }
        self.goal_state_buffer.check_against(&fresh.goal_state_buffer)
    }

    /// Begins environment `env`'s trajectory with its first observation and goal input.
    pub fn start_episode(&mut self, env: usize, observation: InputRow<'_>, goal: InputRow<'_>) {
        let episode = (self.episodes_written % self.episode_capacity as u64) as u32;
        self.episodes_written += 1;
        self.episode_goals.put(episode as usize, goal);
        let slot = self.write_frame(observation, episode);
        self.cursors[env] = Some(Cursor { slot, stamp: self.slots[slot as usize].stamp, episode });
    }

    /// Records environment `env`'s step: `action` led to `next_observation`, which
    /// `reached` the commanded goal or not. A step that ends the episode closes the trajectory.
    pub fn record_step(
        &mut self,
        env: usize,
        action: usize,
        next_observation: InputRow<'_>,
        reached: bool,
        done: bool,
    ) {
        let cursor = self.cursors[env].expect("record_step before start_episode");
        let next = self.write_frame(next_observation, cursor.episode);
        let next_stamp = self.slots[next as usize].stamp;
        let slot = &mut self.slots[cursor.slot as usize];
        // The frame the step leaves from may have been overwritten meanwhile (a ring shorter
        // than the trajectory): then there is nothing to link.
        if slot.stamp == cursor.stamp {
            *slot = Slot { action: action as u8, reached, next, next_stamp, ..*slot };
        }
        if reached {
            self.goal_state_buffer.push_from(&self.episode_goals, cursor.episode as usize, next_observation);
        }
        self.cursors[env] =
            if done { None } else { Some(Cursor { slot: next, stamp: next_stamp, episode: cursor.episode }) };
    }

    /// Transitions that can be sampled now (frames with a step out of them, roughly).
    pub fn len(&self) -> usize {
        self.slots.len().saturating_sub(self.cursors.len())
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn goal_state_buffer(&self) -> &GoalStateBuffer {
        &self.goal_state_buffer
    }

    /// Samples `batch_size` transitions uniformly (with replacement) into `out`.
    pub fn sample(&self, batch_size: usize, rng: &mut EpisodeRng, out: &mut TransitionBatch) {
        assert!(!self.is_empty(), "sampling from an empty replay memory");
        out.states.clear();
        out.next_states.clear();
        out.goals.clear();
        out.actions.clear();
        out.rewards.clear();
        out.terminal.clear();
        while out.actions.len() < batch_size {
            let index = rng.random_range(0..self.slots.len());
            let slot = self.slots[index];
            let linked = slot.action != NO_ACTION && self.slots[slot.next as usize].stamp == slot.next_stamp;
            if !linked {
                continue;
            }
            read_row_into(&self.frames, index, self.obs_len, &mut out.states);
            read_row_into(&self.frames, slot.next as usize, self.obs_len, &mut out.next_states);
            read_row_into(&self.episode_goals, slot.episode as usize, self.goal_len, &mut out.goals);
            out.actions.push(slot.action as i64);
            out.rewards.push(if slot.reached { 1.0 } else { 0.0 });
            out.terminal.push(if slot.reached { 1.0 } else { 0.0 });
        }
    }

    fn write_frame(&mut self, observation: InputRow<'_>, episode: u32) -> u32 {
        let index = (self.frames_written % self.capacity as u64) as usize;
        let slot = Slot {
            stamp: self.frames_written,
            episode,
            action: NO_ACTION,
            reached: false,
            next: 0,
            next_stamp: 0,
        };
        self.frames_written += 1;
        self.frames.put(index, observation);
        if index == self.slots.len() {
            self.slots.push(slot);
        } else {
            self.slots[index] = slot;
        }
        index as u32
    }
}

/// (g, s_g) pairs: the goal input of an episode that reached its commanded goal, and the goal
/// state where it did. The agent learns goal states only of commanded goals (section IV-D).
#[derive(Serialize, Deserialize)]
pub struct GoalStateBuffer {
    obs_len: usize,
    goal_len: usize,
    capacity: usize,
    goals: InputRows,
    goal_states: InputRows,
    written: usize,
}

impl GoalStateBuffer {
    fn new(observation: InputForm, goal: InputForm, capacity: usize) -> Self {
        Self {
            obs_len: observation.len(),
            goal_len: goal.len(),
            capacity,
            goals: InputRows::with_capacity(goal, capacity.min(4096)),
            goal_states: InputRows::with_capacity(observation, 0),
            written: 0,
        }
    }

    fn check_against(&self, fresh: &GoalStateBuffer) -> Result<(), SnapshotError> {
        let sizes = |b: &GoalStateBuffer| (b.obs_len, b.goal_len, b.capacity);
        let len = self.len();
        if sizes(self) != sizes(fresh)
            || !self.goals.same_kind(&fresh.goals)
            || !self.goal_states.same_kind(&fresh.goal_states)
            || whole_rows(&self.goals, self.goal_len) != Some(len)
            || whole_rows(&self.goal_states, self.obs_len) != Some(len)
        {
            return Err(SnapshotError::Mismatch("its goal-state buffer is inconsistent".into()));
        }
        Ok(())
    }

    fn push_from(&mut self, episode_goals: &InputRows, row: usize, goal_state: InputRow<'_>) {
        let index = self.written % self.capacity;
        self.written += 1;
        self.goals.put(index, episode_goals.row(row, self.goal_len));
        self.goal_states.put(index, goal_state);
    }

    /// Pairs stored now.
    pub fn len(&self) -> usize {
        self.written.min(self.capacity)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Samples `batch_size` pairs into `out`: distinct ones while the buffer holds that many;
    /// before, every stored pair once and the rest drawn again at random. A minibatch always
    /// has `batch_size` rows, so that the seeds of a group have equal minibatches (the seed
    /// axis of [`crate::networks`]); the repeats are masked out of each other's negatives
    /// ([`crate::losses::FalseNegatives`]).
    pub fn sample(&self, batch_size: usize, rng: &mut EpisodeRng, out: &mut GoalStateBatch) {
        out.goals.clear();
        out.goal_states.clear();
        let len = self.len();
        let indices: Vec<usize> = if len >= batch_size {
            index::sample(rng, len, batch_size).into_vec()
        } else {
            (0..len).chain((len..batch_size).map(|_| rng.random_range(0..len))).collect()
        };
        for i in indices {
            read_row_into(&self.goals, i, self.goal_len, &mut out.goals);
            read_row_into(&self.goal_states, i, self.obs_len, &mut out.goal_states);
        }
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    /// Frames of one pixel.
    const PIXEL: InputForm = InputForm::Image(pigoal_envs::ImageShape::new(1, 1));

    /// One-pixel frames that encode (episode, step) as 10·episode + step.
    fn frame(episode: u8, step: u8) -> [u8; 1] {
        [10 * episode + step]
    }

    fn decode(value: f32) -> u8 {
        (value * 255.0).round() as u8
    }

    /// Two environments: episode e of env 0 reaches its goal after 3 steps; env 1's is
    /// truncated after 4. Goal inputs are the episode number.
    fn filled(capacity: usize) -> TrajectoryReplay {
        let mut replay = TrajectoryReplay::new(PIXEL, InputForm::Vector { dim: 1 }, 2, capacity, 16);
        for round in 0..3u8 {
            let (a, b) = (2 * round, 2 * round + 1);
            replay.start_episode(0, InputRow::Image(&frame(a, 0)), InputRow::Vector(&[a as f32]));
            replay.start_episode(1, InputRow::Image(&frame(b, 0)), InputRow::Vector(&[b as f32]));
            for step in 1..=4u8 {
                if step <= 3 {
                    replay.record_step(
                        0,
                        step as usize,
                        InputRow::Image(&frame(a, step)),
                        step == 3,
                        step == 3,
                    );
                }
                replay.record_step(1, step as usize, InputRow::Image(&frame(b, step)), false, step == 4);
            }
        }
        replay
    }

    #[test]
    fn sampled_transitions_are_consecutive_frames_of_one_trajectory() {
        let replay = filled(1000);
        let mut batch = TransitionBatch::default();
        replay.sample(500, &mut EpisodeRng::seed_from_u64(0), &mut batch);
        for i in 0..500 {
            let (state, next) = (decode(batch.states[i]), decode(batch.next_states[i]));
            let (episode, step) = (state / 10, state % 10);
            assert_eq!(next, state + 1, "s' follows s in its own trajectory");
            assert_eq!(batch.goals[i], episode as f32, "the goal is the episode's");
            assert_eq!(batch.actions[i], step as i64 + 1);
            let reached = episode % 2 == 0 && step + 1 == 3;
            assert_eq!((batch.rewards[i], batch.terminal[i]), if reached { (1.0, 1.0) } else { (0.0, 0.0) });
        }
    }

    #[test]
    fn only_reached_goals_enter_the_goal_state_buffer() {
        let replay = filled(1000);
        assert_eq!(replay.goal_state_buffer().len(), 3);
        let mut pairs = GoalStateBatch::default();
        replay.goal_state_buffer().sample(8, &mut EpisodeRng::seed_from_u64(0), &mut pairs);
        assert_eq!(pairs.goals.len(), 8, "a whole minibatch of pairs");
        let mut first: Vec<f32> = pairs.goals[..3].to_vec();
        first.sort_by(f32::total_cmp);
        first.dedup();
        assert_eq!(first.len(), 3, "every stored pair once, before any repeat");
        for (goal, state) in pairs.goals.iter().zip(&pairs.goal_states) {
            assert_eq!(decode(*state), 10 * (*goal as u8) + 3, "s_g is the frame where the goal was reached");
        }
    }

    #[test]
    fn a_memory_that_decodes_but_is_inconsistent_is_refused_before_it_is_sampled() {
        let fresh = TrajectoryReplay::new(PIXEL, InputForm::Vector { dim: 1 }, 2, 7, 16);
        let roomy = TrajectoryReplay::new(PIXEL, InputForm::Vector { dim: 1 }, 2, 1000, 16);
        assert!(filled(1000).check_against(&roomy).is_ok());
        assert!(filled(7).check_against(&fresh).is_ok(), "a wrapped ring is consistent");
        let mut link = filled(7);
        link.slots[2].next = 500;
        assert_eq!(
            link.check_against(&fresh).unwrap_err().to_string(),
            "its replay memory is inconsistent (a frame's link)"
        );
        let mut frames = filled(7);
        let InputRows::Images(pixels) = &mut frames.frames else { unreachable!() };
        pixels.pop();
        assert!(frames.check_against(&fresh).unwrap_err().to_string().contains("(frames)"));
        let mut cursor = filled(7);
        cursor.cursors[0] = Some(Cursor { slot: 99, stamp: 0, episode: 0 });
        assert!(cursor.check_against(&fresh).unwrap_err().to_string().contains("a running trajectory"));
        let mut buffer = filled(7);
        buffer.goal_state_buffer.written = 50;
        assert_eq!(
            buffer.check_against(&fresh).unwrap_err().to_string(),
            "its goal-state buffer is inconsistent"
        );
        let other = TrajectoryReplay::new(PIXEL, InputForm::Vector { dim: 1 }, 2, 8, 16);
        assert!(filled(7).check_against(&other).unwrap_err().to_string().contains("other sizes"));
        let vectors =
            TrajectoryReplay::new(InputForm::Vector { dim: 1 }, InputForm::Vector { dim: 1 }, 2, 7, 16);
        assert!(filled(7).check_against(&vectors).unwrap_err().to_string().contains("other sizes"));
    }

    #[test]
    fn overwritten_frames_are_never_sampled_as_next_states() {
        // 7 frames of ring for 27 written: most links are stale.
        let replay = filled(7);
        let mut batch = TransitionBatch::default();
        replay.sample(300, &mut EpisodeRng::seed_from_u64(3), &mut batch);
        for i in 0..300 {
            assert_eq!(decode(batch.next_states[i]), decode(batch.states[i]) + 1);
        }
    }

    #[test]
    fn storage_holds_each_frame_once_and_each_goal_once_per_episode() {
        let replay = filled(1000);
        // 3 rounds × (4 + 5 frames); 6 episodes' goals.
        assert_eq!(replay.frames.values(), 27);
        match &replay.episode_goals {
            InputRows::Vectors(rows) => assert_eq!(rows.len(), 6),
            InputRows::Images(_) => unreachable!(),
        }
    }
}
