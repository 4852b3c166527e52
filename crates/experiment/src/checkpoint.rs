//! Checkpoints: everything a run needs to continue exactly, in one safetensors file.
//!
//! The networks' parameters and Adam's moments are `f32` tensors by path (`nets.q_network.…`,
//! `target.…`, `method.…`, `adam.moment_1.nets.…`), so the file opens in any safetensors
//! reader. The agent's replay memory, generator and counters, and the training loop's state
//! (the environments' generators and running episodes, the recent successes) are `u8`
//! tensors. The metadata holds the format, the step and the run's resolved configuration,
//! which `--resume` compares with its own.
//!
//! Files are written to a temporary name, synced and renamed, so a checkpoint is either whole
//! or absent; a truncated or foreign file is refused with its name.
//!
//! Every tensor's bytes carry a CRC-32 in the metadata (`checksums`, a JSON object by tensor
//! name), and the metadata itself one more (`metadata_checksum`, over the format, step and
//! configuration). Per tensor rather than whole-file, so that a refusal names the part that is
//! damaged (a weight, the replay memory, the loop's state); CRC-32 because the threat is a
//! flipped bit or a bad disk, not an adversary, and it checks a checkpoint at memory speed.

use std::collections::{BTreeMap, HashMap};
use std::fs;
use std::path::{Path, PathBuf};

use pigoal_agents::{AgentSnapshot, NamedTensor};
use safetensors::{Dtype, SafeTensors, tensor::TensorView};

use crate::run_dir::write_atomically;

/// The value of the `format` metadata key. Version 3 put Adam's moments as tensors by
/// parameter path (version 2 held burn's serialised optimiser; version 1 had one Adam per
/// update step).
/// Version 4 added the checksums; version 3 had none. Version 5 holds an Adam per update step
/// (Algorithm 1's three for PI-Goal), where version 4 held the one Adam of a joint update, and
/// its `pi-goal` is Algorithm 1's, where version 4's is today's `pi-goal-joint`. Version 6
/// stores replay frames and goal states as pixels or floats (vector observations), where
/// version 5 stored pixels only.
pub const FORMAT: &str = "pigoal-checkpoint/6";
/// Checkpoints kept in a run directory; older ones are removed once a newer one is written.
pub const KEPT: usize = 2;

const AGENT_STATE: &str = "agent.state";
const TRAINING_STATE: &str = "training.state";

/// A run's state at one step.
#[derive(Clone, Debug)]
pub struct Checkpoint {
    pub env_steps: usize,
    /// The run's resolved configuration (`config.toml`).
    pub config_toml: String,
    pub agent: AgentSnapshot,
    /// The training loop's own state (postcard).
    pub training: Vec<u8>,
}

/// A checkpoint that cannot be read: the file and the reason.
#[derive(Debug, thiserror::Error)]
#[error("checkpoint {path}: {reason}")]
pub struct CheckpointError {
    pub path: PathBuf,
    pub reason: String,
    /// The reader's own error (I/O, safetensors, JSON), where one is beneath the reason.
    #[source]
    pub cause: Option<pigoal_envs::Cause>,
}

/// Why `--resume` cannot continue a run from its checkpoints.
#[derive(Debug, thiserror::Error)]
pub enum ResumeError {
    /// Every checkpoint kept was refused: the newest one's reason is given.
    #[error(
        "no checkpoint of {} can be resumed: {}{} (move the run aside and train afresh)",
        dir.display(),
        pigoal_envs::with_causes(newest),
        if *older_too { ", and the older one too" } else { "" }
    )]
    NoneReadable { dir: PathBuf, newest: CheckpointError, older_too: bool },
    /// A checkpoint made by another configuration than the run's own.
    #[error("checkpoint {} belongs to a different config than {}", checkpoint.display(), dir.display())]
    Foreign { checkpoint: PathBuf, dir: PathBuf },
}

impl Checkpoint {
    /// The file name of the checkpoint at `env_steps`; names sort by step.
    pub fn file_name(env_steps: usize) -> String {
        format!("step-{env_steps:012}.safetensors")
    }

    /// Writes the checkpoint into `dir` atomically (temporary file, fsync, rename, fsync of the
    /// directory), then removes all but the newest [`KEPT`]. Returns the path written.
    pub fn write_into(&self, dir: &Path) -> std::io::Result<PathBuf> {
        fs::create_dir_all(dir)?;
        let path = dir.join(Self::file_name(self.env_steps));
        write_atomically(&path, &self.serialize()?)?;
        let listed = list(dir)?;
        for (_, old) in listed.iter().rev().skip(KEPT) {
            fs::remove_file(old)?;
        }
        Ok(path)
    }

    /// Writes the checkpoint at `path` atomically (a model saved from Python).
    pub fn write_to(&self, path: &Path) -> std::io::Result<()> {
        write_atomically(path, &self.serialize()?)
    }

    fn serialize(&self) -> std::io::Result<Vec<u8>> {
        let floats: Vec<(String, Vec<usize>, Vec<u8>)> = self
            .agent
            .tensors
            .iter()
            .map(|t| {
                (t.name.clone(), t.shape.clone(), t.values.iter().flat_map(|v| v.to_le_bytes()).collect())
            })
            .collect();
        let blobs: [(&str, &[u8]); 2] = [(AGENT_STATE, &self.agent.state), (TRAINING_STATE, &self.training)];
        let invalid = |e: safetensors::SafeTensorError| std::io::Error::other(e.to_string());
        let mut views = Vec::new();
        for (name, shape, bytes) in &floats {
            views.push((name.clone(), TensorView::new(Dtype::F32, shape.clone(), bytes).map_err(invalid)?));
        }
        for (name, bytes) in &blobs {
            views.push((
                name.to_string(),
                TensorView::new(Dtype::U8, vec![bytes.len()], bytes).map_err(invalid)?,
            ));
        }
        let checksums: BTreeMap<String, u32> =
            views.iter().map(|(name, view)| (name.clone(), crc32fast::hash(view.data()))).collect();
        let env_steps = self.env_steps.to_string();
        let metadata = HashMap::from([
            ("format".to_string(), FORMAT.to_string()),
            ("metadata_checksum".to_string(), metadata_checksum(&env_steps, &self.config_toml).to_string()),
            ("env_steps".to_string(), env_steps),
            ("config".to_string(), self.config_toml.clone()),
            ("pigoal_version".to_string(), env!("CARGO_PKG_VERSION").to_string()),
            ("checksums".to_string(), serde_json::to_string(&checksums).map_err(std::io::Error::other)?),
        ]);
        safetensors::serialize(views, Some(metadata)).map_err(invalid)
    }

    /// Reads a checkpoint written by [`Self::write_into`].
    pub fn read(path: &Path) -> Result<Self, CheckpointError> {
        let bad = |reason: String| CheckpointError { path: path.to_path_buf(), reason, cause: None };
        let failed = |reason: &str, cause: pigoal_envs::Cause| CheckpointError {
            path: path.to_path_buf(),
            reason: reason.into(),
            cause: Some(cause),
        };
        let bytes = fs::read(path).map_err(|e| failed("cannot read it", pigoal_envs::Cause::new(e)))?;
        let corrupt =
            |e: safetensors::SafeTensorError| failed("corrupt or truncated", pigoal_envs::Cause::new(e));
        let (_, header) = SafeTensors::read_metadata(&bytes).map_err(corrupt)?;
        let metadata = header.metadata().clone().unwrap_or_default();
        let field = |key: &str| metadata.get(key).ok_or_else(|| bad(format!("no `{key}` in its metadata")));
        if field("format")? != FORMAT {
            return Err(bad(format!(
                "format {} is not {FORMAT} (accepted: {FORMAT} only; resume it with the pigoal that wrote it, or train afresh)",
                field("format")?
            )));
        }
        let damaged = |what: String| bad(format!("{what} does not match its checksum: the file is damaged"));
        if field("metadata_checksum")?
            != &metadata_checksum(field("env_steps")?, field("config")?).to_string()
        {
            return Err(damaged("its metadata (step and configuration)".to_string()));
        }
        let number = |key: &str| field(key)?.parse::<usize>().map_err(|_| bad(format!("bad `{key}`")));
        let env_steps = number("env_steps")?;
        let config_toml = field("config")?.clone();
        let tensors = SafeTensors::deserialize(&bytes).map_err(corrupt)?;
        let checksums: BTreeMap<String, u32> = serde_json::from_str(field("checksums")?)
            .map_err(|e| failed("its `checksums` cannot be read", pigoal_envs::Cause::new(e)))?;
        for (name, view) in tensors.tensors() {
            match checksums.get(&name) {
                Some(&sum) if sum == crc32fast::hash(view.data()) => {}
                Some(_) => return Err(damaged(format!("tensor `{name}`"))),
                None => return Err(bad(format!("tensor `{name}` has no checksum"))),
            }
        }
        if let Some(missing) = checksums.keys().find(|name| tensors.tensor(name).is_err()) {
            return Err(bad(format!("tensor `{missing}` is missing")));
        }
        let blob = |name: &str| -> Result<Vec<u8>, CheckpointError> {
            let view = tensors.tensor(name).map_err(|_| bad(format!("no tensor `{name}`")))?;
            Ok(view.data().to_vec())
        };
        let mut floats = Vec::new();
        for (name, view) in tensors.tensors() {
            if name == AGENT_STATE || name == TRAINING_STATE {
                continue;
            }
            if view.dtype() != Dtype::F32 {
                return Err(bad(format!("parameter `{name}` is {:?}, not F32", view.dtype())));
            }
            let values =
                view.data().chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
            floats.push(NamedTensor { name, shape: view.shape().to_vec(), values });
        }
        Ok(Checkpoint {
            env_steps,
            config_toml,
            agent: AgentSnapshot { tensors: floats, state: blob(AGENT_STATE)? },
            training: blob(TRAINING_STATE)?,
        })
    }

    /// Whether this checkpoint was taken of a run of `config`: the configurations are compared
    /// key by key once read, so keys that a later pigoal added with their defaults still match.
    pub fn is_of(&self, config: &crate::RunConfig) -> bool {
        let Ok(table) = toml::from_str::<toml::Table>(&self.config_toml) else { return false };
        crate::RunConfig::resolve(&table, "checkpoint", &crate::Choices::default())
            .is_ok_and(|saved| saved.first_difference(config).is_none())
    }

    /// The checkpoint files in `dir`, newest first: `--resume` tries them in this order.
    pub fn newest_first(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
        if !dir.exists() {
            return Ok(Vec::new());
        }
        Ok(list(dir)?.into_iter().rev().map(|(_, path)| path).collect())
    }

    /// The newest checkpoint file in `dir`, if any.
    pub fn latest(dir: &Path) -> std::io::Result<Option<PathBuf>> {
        if !dir.exists() {
            return Ok(None);
        }
        Ok(list(dir)?.pop().map(|(_, path)| path))
    }
}

/// The CRC-32 of the metadata a resume trusts: the step and the configuration.
fn metadata_checksum(env_steps: &str, config_toml: &str) -> u32 {
    let mut hasher = crc32fast::Hasher::new();
    hasher.update(FORMAT.as_bytes());
    hasher.update(&[0]);
    hasher.update(env_steps.as_bytes());
    hasher.update(&[0]);
    hasher.update(config_toml.as_bytes());
    hasher.finalize()
}

/// The checkpoint files of `dir` with their steps, oldest first.
fn list(dir: &Path) -> std::io::Result<Vec<(usize, PathBuf)>> {
    let mut found = Vec::new();
    for entry in fs::read_dir(dir)? {
        let path = entry?.path();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default();
        if let Some(step) = name.strip_prefix("step-").and_then(|rest| rest.strip_suffix(".safetensors"))
            && let Ok(step) = step.parse::<usize>()
        {
            found.push((step, path));
        }
    }
    found.sort();
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn checkpoint(env_steps: usize) -> Checkpoint {
        Checkpoint {
            env_steps,
            config_toml: "seed = 1\n".into(),
            agent: AgentSnapshot {
                tensors: vec![NamedTensor {
                    name: "nets.q.weight".into(),
                    shape: vec![2, 3],
                    values: vec![0.5, -1.0, 2.0, 3.5, 1e-9, f32::MAX],
                }],
                state: vec![9; 100],
            },
            training: vec![7, 7],
        }
    }

    #[test]
    fn a_checkpoint_reads_back_as_written_and_only_the_newest_two_are_kept() {
        let dir = tempfile::tempdir().unwrap();
        for step in [100, 200, 300] {
            checkpoint(step).write_into(dir.path()).unwrap();
        }
        let names: Vec<String> = list(dir.path()).unwrap().iter().map(|(s, _)| s.to_string()).collect();
        assert_eq!(names, ["200", "300"]);
        let latest = Checkpoint::latest(dir.path()).unwrap().unwrap();
        let read = Checkpoint::read(&latest).unwrap();
        let written = checkpoint(300);
        assert_eq!(read.env_steps, 300);
        assert_eq!(read.config_toml, written.config_toml);
        assert_eq!(read.agent.tensors, written.agent.tensors);
        assert_eq!((read.agent.state, read.training), (written.agent.state, written.training));
    }

    #[test]
    fn a_checkpoint_of_an_earlier_format_is_refused_naming_its_version() {
        let dir = tempfile::tempdir().unwrap();
        let path = checkpoint(100).write_into(dir.path()).unwrap();
        let bytes = fs::read(&path).unwrap();
        let (at, len) =
            (bytes.windows(FORMAT.len()).position(|w| w == FORMAT.as_bytes()).unwrap(), FORMAT.len());
        let mut old = bytes.clone();
        old[at..at + len].copy_from_slice(b"pigoal-checkpoint/5");
        fs::write(&path, &old).unwrap();
        let error = Checkpoint::read(&path).unwrap_err().to_string();
        assert!(error.contains("format pigoal-checkpoint/5 is not pigoal-checkpoint/6"), "{error}");
        assert!(!error.contains('\n'), "{error}");
    }

    #[test]
    fn a_flipped_byte_anywhere_in_a_checkpoint_is_refused_naming_what_is_damaged() {
        let dir = tempfile::tempdir().unwrap();
        let path = checkpoint(100).write_into(dir.path()).unwrap();
        let bytes = fs::read(&path).unwrap();
        let at = |needle: &[u8]| bytes.windows(needle.len()).position(|w| w == needle).unwrap();
        let weight = f32::MAX.to_le_bytes();
        let cases = [
            (at(&weight), "tensor `nets.q.weight` does not match its checksum"),
            (at(&[9; 100]) + 50, "tensor `agent.state` does not match its checksum"),
            (at(&[7, 7]) + 1, "tensor `training.state` does not match its checksum"),
            (at(b"seed = 1") + 7, "its metadata (step and configuration) does not match its checksum"),
        ];
        for (offset, expected) in cases {
            let mut damaged = bytes.clone();
            damaged[offset] ^= 0x04;
            fs::write(&path, &damaged).unwrap();
            let error = Checkpoint::read(&path).unwrap_err().to_string();
            assert!(error.starts_with(&format!("checkpoint {}: ", path.display())), "{error}");
            assert!(error.contains(expected), "byte {offset}: {error}");
        }
    }

    #[test]
    fn a_truncated_checkpoint_is_refused_with_its_name() {
        let dir = tempfile::tempdir().unwrap();
        let path = checkpoint(100).write_into(dir.path()).unwrap();
        let bytes = fs::read(&path).unwrap();
        for cut in [bytes.len() - 1, bytes.len() / 2, 5] {
            fs::write(&path, &bytes[..cut]).unwrap();
            let error = Checkpoint::read(&path).unwrap_err().to_string();
            assert!(error.starts_with(&format!("checkpoint {}: ", path.display())), "{error}");
            assert!(error.contains("corrupt or truncated"), "{error}");
        }
    }
}
