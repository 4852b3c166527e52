//! Pre-collected trajectories, for pre-training PI-Goal's state encoder ψ with Eq. (3)
//! before reinforcement learning starts (section IV-D).
//!
//! A dataset is one safetensors file: every episode's frames in order (one row per frame,
//! s_0 … s_T: `u8` pixels for image observations, `f32` for vector observations) and each episode's frame count, with metadata naming the benchmark, its
//! layout seed, the policy that collected it and the environment steps that cost, so that a
//! comparison can count them.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use pigoal_agents::Agent;
use pigoal_envs::{EpisodeRng, GoalMdp, GoalPool, InputRows, TabularEnv, VecEnv};
use rand::{RngExt, SeedableRng};
use safetensors::{Dtype, SafeTensors, tensor::TensorView};

use crate::run_dir::write_atomically;

/// The value of the `format` metadata key. Version 2 added the `checksum`; version 1 had none.
pub const FORMAT: &str = "pigoal-trajectories/2";

/// Episodes of one benchmark, frame by frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectories {
    /// The benchmark (`GoalMdp::name`) and its layout seed.
    pub env: String,
    pub layout_seed: u64,
    /// Values (pixels or floats) per frame.
    pub frame_len: usize,
    /// Every episode's frames, one after the other.
    pub frames: InputRows,
    /// Frames of each episode (its steps + 1).
    pub episode_frames: Vec<u32>,
    /// `random`, or the run and ε of the agent that acted.
    pub policy: String,
}

/// Who acts while collecting.
pub enum CollectPolicy<'a> {
    /// Uniformly random actions.
    Random,
    /// A trained agent, ε-greedy.
    Agent { agent: &'a Agent, epsilon: f64, name: String },
}

impl Trajectories {
    /// Environment steps the collection took.
    pub fn env_steps(&self) -> usize {
        self.episode_frames.iter().map(|&f| f as usize - 1).sum()
    }

    /// Adjacent pairs (s_t, s_{t+1}) available.
    pub fn num_pairs(&self) -> usize {
        self.env_steps()
    }

    /// The first frame of every adjacent pair (s_t, s_{t+1}): each episode's frames but its
    /// last. Built once, then passed to [`Self::sample_pairs`].
    pub fn pair_starts(&self) -> Vec<usize> {
        self.episode_frames
            .iter()
            .scan(0usize, |offset, &frames| {
                let start = *offset;
                *offset += frames as usize;
                Some(start..start + frames as usize - 1)
            })
            .flatten()
            .collect()
    }

    /// Samples `rows` adjacent pairs uniformly (with replacement): the states and the next
    /// states, row for row; `starts` is [`Self::pair_starts`].
    pub fn sample_pairs(
        &self,
        starts: &[usize],
        rows: usize,
        rng: &mut EpisodeRng,
    ) -> (InputRows, InputRows) {
        let len = self.frame_len;
        let empty = || match self.frames {
            InputRows::Images(_) => InputRows::Images(Vec::with_capacity(rows * len)),
            InputRows::Vectors(_) => InputRows::Vectors(Vec::with_capacity(rows * len)),
        };
        let (mut states, mut next) = (empty(), empty());
        for row in 0..rows {
            let frame = starts[rng.random_range(0..starts.len())];
            states.put(row, self.frames.row(frame, len));
            next.put(row, self.frames.row(frame + 1, len));
        }
        (states, next)
    }

    /// Writes the dataset atomically.
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        let frames = self.frames.values() / self.frame_len.max(1);
        let (dtype, frame_bytes) = match &self.frames {
            InputRows::Images(pixels) => (Dtype::U8, pixels.clone()),
            InputRows::Vectors(values) => (Dtype::F32, values.iter().flat_map(|v| v.to_le_bytes()).collect()),
        };
        let counts: Vec<u8> = self.episode_frames.iter().flat_map(|f| f.to_le_bytes()).collect();
        let invalid = |e: safetensors::SafeTensorError| std::io::Error::other(e.to_string());
        let views = [
            ("frames", TensorView::new(dtype, vec![frames, self.frame_len], &frame_bytes).map_err(invalid)?),
            (
                "episode_frames",
                TensorView::new(Dtype::U32, vec![self.episode_frames.len()], &counts).map_err(invalid)?,
            ),
        ];
        let layout_seed = self.layout_seed.to_string();
        let checksum = checksum(&frame_bytes, &counts, [&self.env, &layout_seed, &self.policy]);
        let metadata = HashMap::from([
            ("format".to_string(), FORMAT.to_string()),
            ("env".to_string(), self.env.clone()),
            ("layout_seed".to_string(), layout_seed),
            ("policy".to_string(), self.policy.clone()),
            ("env_steps".to_string(), self.env_steps().to_string()),
            ("checksum".to_string(), checksum.to_string()),
        ]);
        write_atomically(path, &safetensors::serialize(views, Some(metadata)).map_err(invalid)?)
    }

    /// Reads a dataset written by [`Self::write`]; the error names the file and the reason.
    pub fn read(path: &Path) -> Result<Self, TrajectoriesError> {
        let bad = |reason: String| TrajectoriesError { path: path.to_path_buf(), reason, cause: None };
        let failed = |reason: &str, cause: pigoal_envs::Cause| TrajectoriesError {
            path: path.to_path_buf(),
            reason: reason.into(),
            cause: Some(cause),
        };
        let bytes = std::fs::read(path).map_err(|e| failed("cannot read it", pigoal_envs::Cause::new(e)))?;
        let corrupt =
            |e: safetensors::SafeTensorError| failed("corrupt or truncated", pigoal_envs::Cause::new(e));
        let (_, header) = SafeTensors::read_metadata(&bytes).map_err(corrupt)?;
        let metadata = header.metadata().clone().unwrap_or_default();
        let field =
            |key: &str| metadata.get(key).cloned().ok_or_else(|| bad(format!("no `{key}` in its metadata")));
        if field("format")? != FORMAT {
            return Err(bad(format!(
                "format {} is not {FORMAT} (accepted: {FORMAT} only; collect it again with `pigoal collect`)",
                field("format")?
            )));
        }
        let tensors = SafeTensors::deserialize(&bytes).map_err(corrupt)?;
        let frames = tensors.tensor("frames").map_err(|_| bad("no tensor `frames`".into()))?;
        let counts =
            tensors.tensor("episode_frames").map_err(|_| bad("no tensor `episode_frames`".into()))?;
        let frame_len = *frames.shape().get(1).ok_or_else(|| bad("`frames` is not a matrix".into()))?;
        let episode_frames: Vec<u32> =
            counts.data().chunks_exact(4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
        let total: usize = episode_frames.iter().map(|&f| f as usize).sum();
        if total != frames.shape()[0] || episode_frames.iter().any(|&f| f < 2) {
            return Err(bad("its episode lengths do not add up to its frames".into()));
        }
        let (env, layout_seed, policy) = (field("env")?, field("layout_seed")?, field("policy")?);
        if field("checksum")?
            != checksum(frames.data(), counts.data(), [&env, &layout_seed, &policy]).to_string()
        {
            return Err(bad("its frames or metadata do not match its checksum: the file is damaged".into()));
        }
        let frames = match frames.dtype() {
            Dtype::U8 => InputRows::Images(frames.data().to_vec()),
            Dtype::F32 => InputRows::Vectors(
                frames.data().chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect(),
            ),
            other => {
                return Err(bad(format!(
                    "`frames` is {other:?}, expected U8 (image observations) or F32 (vector observations)"
                )));
            }
        };
        Ok(Self {
            env,
            layout_seed: layout_seed.parse().map_err(|_| bad("bad `layout_seed`".into()))?,
            frame_len,
            frames,
            episode_frames,
            policy,
        })
    }
}

/// CRC32 of a dataset's frames, episode lengths and metadata, each field ended by a NUL.
fn checksum(frames: &[u8], counts: &[u8], metadata: [&str; 3]) -> u32 {
    let mut hasher = crc32fast::Hasher::new();
    hasher.update(frames);
    hasher.update(counts);
    for field in metadata {
        hasher.update(field.as_bytes());
        hasher.update(&[0]);
    }
    hasher.finalize()
}

/// A trajectories file that cannot be read: the file and the reason.
#[derive(Debug, thiserror::Error)]
#[error("trajectories {}: {reason}", path.display())]
pub struct TrajectoriesError {
    pub path: PathBuf,
    pub reason: String,
    /// The reader's own error (I/O, safetensors, JSON), where one is beneath the reason.
    #[source]
    pub cause: Option<pigoal_envs::Cause>,
}

/// Runs `episodes` episodes on the train goals of `world` in `num_envs` environments, from
/// `seed`, and records every frame.
pub fn collect(
    world: &Arc<GoalMdp>,
    episodes: usize,
    num_envs: usize,
    seed: u64,
    policy: &CollectPolicy<'_>,
) -> Result<Trajectories, pigoal_envs::EmptyPoolError> {
    let envs =
        (0..num_envs).map(|_| TabularEnv::new(world.clone(), GoalPool::Train)).collect::<Result<_, _>>()?;
    let mut vec_env = VecEnv::new(envs, seed).expect("environments of one world share a spec");
    let mut rng = EpisodeRng::seed_from_u64(seed);
    rng.set_stream(0x0C01_1EC7);
    let num_actions = world.spec().num_actions;
    let form = world.spec().observation;
    let mut running: Vec<InputRows> = (0..num_envs)
        .map(|i| {
            let mut episode = InputRows::with_capacity(form, 0);
            episode.put(0, vec_env.batch().observation(i));
            episode
        })
        .collect();
    let (mut frames, mut episode_frames) = (InputRows::with_capacity(form, 0), Vec::new());
    while episode_frames.len() < episodes {
        let actions: Vec<usize> = match policy {
            CollectPolicy::Random => (0..num_envs).map(|_| rng.random_range(0..num_actions)).collect(),
            CollectPolicy::Agent { agent, epsilon, .. } => agent
                .greedy(&[vec_env.batch()])
                .swap_remove(0)
                .into_iter()
                .map(|a| if rng.random_bool(*epsilon) { rng.random_range(0..num_actions) } else { a })
                .collect(),
        };
        let batch = vec_env.step(&actions);
        for (env, episode) in running.iter_mut().enumerate() {
            if batch.done(env) {
                episode.put(episode.values() / form.len(), batch.final_observation(env));
                if episode_frames.len() < episodes {
                    episode_frames.push((episode.values() / form.len()) as u32);
                    frames.extend(episode);
                }
                *episode = InputRows::with_capacity(form, 0);
            }
            episode.put(episode.values() / form.len(), batch.observation(env));
        }
    }
    Ok(Trajectories {
        env: world.name().to_string(),
        layout_seed: world.layout_seed(),
        frame_len: world.spec().observation.len(),
        frames,
        episode_frames,
        policy: match policy {
            CollectPolicy::Random => "random".to_string(),
            CollectPolicy::Agent { name, epsilon, .. } => format!("{name} ε={epsilon}"),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn collected_trajectories_read_back_and_pairs_are_adjacent_frames() {
        let world = pigoal_envs::EnvConfig::preset("object-manipulation", "tiny").unwrap().build().unwrap();
        let data = collect(&world, 5, 2, 3, &CollectPolicy::Random).unwrap();
        assert_eq!(data.episode_frames.len(), 5);
        assert_eq!(data.frames.values(), data.episode_frames.iter().sum::<u32>() as usize * data.frame_len);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("data.safetensors");
        data.write(&path).unwrap();
        assert_eq!(Trajectories::read(&path).unwrap(), data);
        // A pair is two consecutive frames of one episode: one action apart. (Every state of
        // Object Manipulation looks different, so a frame tells its state.)
        let pixels = |rows: &InputRows| match rows {
            InputRows::Images(pixels) => pixels.clone(),
            InputRows::Vectors(_) => panic!("Object Manipulation's observations are images"),
        };
        let all = pixels(world.all_observations());
        let state_of: HashMap<&[u8], u32> = all.chunks(data.frame_len).zip(0..).collect();
        let (s, n) = data.sample_pairs(&data.pair_starts(), 64, &mut EpisodeRng::seed_from_u64(1));
        let (s, n) = (pixels(&s), pixels(&n));
        assert_eq!(s.len(), 64 * data.frame_len);
        for (from, to) in s.chunks(data.frame_len).zip(n.chunks(data.frame_len)) {
            let (from, to) = (state_of[from], state_of[to]);
            assert!((0..6).any(|a| world.next_state(from, a) == to), "{from} → {to} is not one step");
        }
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 10]).unwrap();
        assert!(Trajectories::read(&path).unwrap_err().to_string().contains("corrupt or truncated"));
        // Eight flipped bytes among the frames: refused before anything is pre-trained on them.
        let mut flipped = bytes.clone();
        let middle = flipped.len() - data.frames.values() / 2;
        for byte in &mut flipped[middle..middle + 8] {
            *byte = !*byte;
        }
        std::fs::write(&path, &flipped).unwrap();
        let error = Trajectories::read(&path).unwrap_err().to_string();
        assert!(error.contains("do not match its checksum: the file is damaged"), "{error}");
    }
}
