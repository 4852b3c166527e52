//! World files: a finite world as a NumPy `.npz` in the `pigoal-mdp/1` format. A user's own
//! world reaches every command as `--env file:PATH.npz` without any Rust, and the built-in
//! benchmarks reach Python the same way (`pigoal env export`, `python/pigoal_env`).
//!
//! Arrays (plain `.npy` members, stored or deflated, as `numpy.savez` and
//! `numpy.savez_compressed` write them; C order, little-endian):
//!
//! | name | dtype, shape | what |
//! |---|---|---|
//! | `observations` | uint8 [S, H, W] or float32 [S, D] | every state's observation: a grey image or a vector |
//! | `transitions` | uint32 [S, A] | the next state of every state and action |
//! | `goal_inputs` | uint8 [G, H', W'] or float32 [G, D] | every goal's input |
//! | `goal_state_offsets`, `goal_states` | uint64 [G + 1], uint32 [·] | goal g's goal states are `goal_states[offsets[g]:offsets[g+1]]` |
//! | `train_goals`, `held_out_goals` | uint32 [·] | the two goal pools, together every goal once |
//! | `max_steps` | uint64 [] | T |
//! | `layout_seed` | uint64 [] | the seed of the world |
//! | `metadata` | uint8 [·] | UTF-8 JSON: `format` (`pigoal-mdp/1`), `env` (the world's name), `goal_labels`, and what `pigoal env export` adds: pigoal version, preset, the start rule |
//!
//! Episodes start at a state drawn uniformly among the states where the commanded goal does
//! not hold, the goal drawn uniformly from the pool.
//!
//! A run records the file's path and SHA-256 in its `config.toml`; loading the world again
//! checks the bytes against that hash, so that a resumed run cannot go on in a changed world.

pub mod benchmark;

use std::io::{Cursor, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

use npyz::WriterBuilder;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::cause::Cause;
use crate::env::{GoalId, GoalPool};
use crate::input_rows::InputRows;
use crate::spec::{EnvSpec, ImageShape, InputForm};
use crate::tabular::{GoalMdp, MdpError, MdpParts};

/// The value of the metadata's `format` key.
pub const FORMAT: &str = "pigoal-mdp/1";
/// `--env file:PATH` names a world file.
pub const FILE_PREFIX: &str = "file:";
/// The one preset of a world file: its world is fixed.
pub const PRESET: &str = "file";
/// The longest episode limit a world file may ask for.
pub const MAX_STEPS: u64 = 1_000_000;
const START_RULE: &str = "uniform over the states where the commanded goal does not hold";

/// A world read from a file, as a run records it: where, under which name, and the SHA-256 of
/// the bytes it was configured with.
#[derive(Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldFile {
    /// The file, as an absolute path.
    pub path: PathBuf,
    /// The world's name, from the file's metadata (`env`).
    pub name: String,
    /// The SHA-256 of the file, in hex.
    pub sha256: String,
    #[serde(skip)]
    world: OnceLock<Arc<GoalMdp>>,
}

impl PartialEq for WorldFile {
    fn eq(&self, other: &Self) -> bool {
        (&self.path, &self.name, &self.sha256) == (&other.path, &other.name, &other.sha256)
    }
}

impl Eq for WorldFile {}

impl std::fmt::Debug for WorldFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WorldFile")
            .field("path", &self.path)
            .field("name", &self.name)
            .field("sha256", &self.sha256)
            .finish()
    }
}

/// A world file that cannot be used: one line naming the file, the array or key, and what a
/// `pigoal-mdp/1` file has there.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("world file {}: {reason}", path.display())]
pub struct WorldFileError {
    pub path: PathBuf,
    pub reason: String,
    /// The reader's error beneath the reason (zip, npy, JSON, I/O), where one gave it.
    #[source]
    pub cause: Option<Cause>,
}

/// What is wrong with a world file's bytes, before the file's path is known to the error.
#[derive(Debug)]
struct Fault {
    reason: String,
    cause: Option<Cause>,
}

impl From<String> for Fault {
    fn from(reason: String) -> Self {
        Fault { reason, cause: None }
    }
}

impl From<&str> for Fault {
    fn from(reason: &str) -> Self {
        reason.to_string().into()
    }
}

/// `reason`, with the error that gave rise to it kept as its cause.
fn because(reason: impl Into<String>, cause: impl std::error::Error + Send + Sync + 'static) -> Fault {
    Fault { reason: reason.into(), cause: Some(Cause::new(cause)) }
}

impl WorldFile {
    /// Reads and checks the world in `path`, and records its hash.
    pub fn open(path: &Path) -> Result<Self, WorldFileError> {
        let path = std::fs::canonicalize(path).map_err(|e| fail(path, because("cannot read it", e)))?;
        let bytes = read(&path)?;
        let (world, _) = parse(&bytes).map_err(|fault| fail(&path, fault))?;
        let file = WorldFile {
            name: world.name().to_string(),
            sha256: sha256_hex(&bytes),
            path,
            world: OnceLock::new(),
        };
        let _ = file.world.set(Arc::new(world));
        Ok(file)
    }

    /// The world, read on first use; refused if the file's bytes are no longer the recorded ones.
    pub fn world(&self) -> Result<Arc<GoalMdp>, WorldFileError> {
        if let Some(world) = self.world.get() {
            return Ok(world.clone());
        }
        let bytes = read(&self.path)?;
        let now = sha256_hex(&bytes);
        if now != self.sha256 {
            return Err(fail(
                &self.path,
                format!(
                    "it changed since the run was configured (SHA-256 {now}, recorded {}): a run goes on only in the world it started in; start a new run for the new file",
                    self.sha256
                ),
            ));
        }
        let world = Arc::new(parse(&bytes).map_err(|fault| fail(&self.path, fault))?.0);
        if world.name() != self.name {
            return Err(fail(
                &self.path,
                format!("its world is '{}', recorded '{}'", world.name(), self.name),
            ));
        }
        Ok(self.world.get_or_init(|| world).clone())
    }
}

/// The world in `path` and its metadata, every key of it (those pigoal reads and those kept
/// for people), checked as [`WorldFile::open`] checks them: what python/pigoal_env reads, so
/// that a file is accepted or refused, with the same words, by both.
pub fn read_world(path: &Path) -> Result<(GoalMdp, serde_json::Value), WorldFileError> {
    let path = std::fs::canonicalize(path).map_err(|e| fail(path, because("cannot read it", e)))?;
    parse(&read(&path)?).map_err(|fault| fail(&path, fault))
}

/// A world file's part of a run directory's name: the file's stem, e.g. `grid` for
/// `worlds/grid.npz`.
pub fn label(path: &Path) -> String {
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("world");
    stem.replace(|c: char| !(c.is_ascii_alphanumeric() || "-_.".contains(c)), "_")
}

fn fail(path: &Path, fault: impl Into<Fault>) -> WorldFileError {
    let Fault { reason, cause } = fault.into();
    WorldFileError { path: path.to_path_buf(), reason, cause }
}

fn read(path: &Path) -> Result<Vec<u8>, WorldFileError> {
    std::fs::read(path).map_err(|e| fail(path, because("cannot read it", e)))
}

fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|byte| format!("{byte:02x}")).collect()
}

/// The metadata a world file must have; other keys are kept for people, not read.
#[derive(Deserialize)]
struct Metadata {
    format: String,
    env: String,
    #[serde(default)]
    goal_labels: Option<Vec<String>>,
}

/// One `.npy` member: its numpy dtype (e.g. `<u4`), shape, and data.
struct Member {
    key: &'static str,
    file: npyz::NpyFile<Cursor<Vec<u8>>>,
}

impl Member {
    fn dtype(&self) -> String {
        self.file.dtype().descr().trim_matches('\'').to_string()
    }

    fn shape(&self) -> &[u64] {
        self.file.shape()
    }

    /// "uint32 [25, 4]", as numpy would name it.
    fn describe(&self) -> String {
        describe(&self.dtype(), self.shape())
    }

    /// The values, if the dtype is one of `dtypes` and there are `ndim` axes; else an error
    /// saying what was `expected`.
    fn values<T: npyz::Deserialize>(
        self,
        dtypes: &[&str],
        ndim: usize,
        expected: &str,
    ) -> Result<Vec<T>, Fault> {
        if !dtypes.contains(&self.dtype().as_str()) || self.shape().len() != ndim {
            return Err(format!("'{}' is {}, expected {expected}", self.key, self.describe()).into());
        }
        let key = self.key;
        self.file.into_vec().map_err(|e| because(format!("'{key}' cannot be read"), e))
    }
}

/// numpy's name of the dtype `descr`, byte order said where it is big-endian.
fn numpy_name(descr: &str) -> String {
    match descr.strip_prefix('>') {
        Some(little) if little != "u1" => {
            format!("{} (big-endian)", little_endian_name(&format!("<{little}")))
        }
        _ => little_endian_name(descr).to_string(),
    }
}

fn little_endian_name(descr: &str) -> &str {
    match descr {
        "|u1" | "<u1" => "uint8",
        "<u4" => "uint32",
        "<u8" => "uint64",
        "<f4" => "float32",
        "<i8" => "int64",
        "<i4" => "int32",
        "<f8" => "float64",
        other => other,
    }
}

const U8: &[&str] = &["|u1", "<u1"];
const U32: &[&str] = &["<u4"];
const U64: &[&str] = &["<u8"];
const F32: &[&str] = &["<f4"];

struct Archive<'a> {
    zip: zip::ZipArchive<Cursor<&'a [u8]>>,
    /// The bytes of the arrays inflated so far.
    inflated: u64,
}

/// Reads the world in a file's bytes, and its metadata; the error says what is wrong, naming
/// the array.
fn parse(bytes: &[u8]) -> Result<(GoalMdp, serde_json::Value), Fault> {
    let mut archive = Archive {
        zip: zip::ZipArchive::new(Cursor::new(bytes))
            .map_err(|e| because("not a .npz (zip) archive, or a truncated one", e))?,
        inflated: 0,
    };
    // The arrays the others' sizes follow, checked from their .npy headers before either is
    // inflated: a small file whose observations would inflate to gigabytes for a world of a
    // few states is refused without inflating them.
    let headers = (archive.shape_of("observations")?, archive.shape_of("transitions")?);
    if let ([num_states, each @ ..], [rows, num_actions]) = (&headers.0[..], &headers.1[..])
        && (1..=2).contains(&each.len())
        && rows != num_states
    {
        return Err(unfit_transitions(*rows, *num_actions, *num_states, &shape_text(each)));
    }
    let (num_states, observation, observations) = input_rows(archive.member("observations")?, OBSERVATIONS)?;
    let transitions = archive.member("transitions")?;
    let [rows, num_actions] = dims(&transitions, 2)?;
    let transitions = transitions.values::<u32>(U32, 2, "uint32 [S, A]")?;
    if rows != num_states || num_actions == 0 || num_states == 0 || observation.is_empty() {
        return Err(unfit_transitions(
            rows as u64,
            num_actions as u64,
            num_states as u64,
            &form_text(observation),
        ));
    }
    let (num_goals, goal, goal_inputs) = input_rows(archive.member("goal_inputs")?, GOAL_INPUTS)?;
    if num_goals == 0 || goal.is_empty() {
        return Err(format!("'goal_inputs' is empty, expected {GOAL_INPUTS} with G ≥ 1").into());
    }
    let goal_states = goal_states(&mut archive, num_goals)?;
    let held_out = archive.member("held_out_goals")?.values::<u32>(U32, 1, "uint32 [·]")?;
    let train = archive.member("train_goals")?.values::<u32>(U32, 1, "uint32 [·]")?;
    let mut pools: Vec<u32> = train.iter().chain(&held_out).copied().collect();
    pools.sort_unstable();
    if pools != (0..num_goals as u32).collect::<Vec<_>>() {
        return Err(format!(
            "'train_goals' and 'held_out_goals' together are {pools:?}, expected every goal 0..{num_goals} exactly once"
        )
        .into());
    }
    let max_steps = scalar(&mut archive, "max_steps")?;
    if !(1..=MAX_STEPS).contains(&max_steps) {
        return Err(format!("'max_steps' is {max_steps}, expected 1 to {MAX_STEPS}").into());
    }
    let layout_seed = scalar(&mut archive, "layout_seed")?;
    let metadata = archive.member("metadata")?.values::<u8>(U8, 1, "uint8 [·] (UTF-8 JSON)")?;
    let not_json = |e| {
        because(
            format!(
                "'metadata' is not the JSON of a {FORMAT} file (an object with format, env and goal_labels)"
            ),
            e,
        )
    };
    let all_metadata: serde_json::Value = serde_json::from_slice(&metadata).map_err(not_json)?;
    let metadata: Metadata = Metadata::deserialize(&all_metadata).map_err(not_json)?;
    if metadata.format != FORMAT {
        return Err(format!("'metadata' format is '{}', expected '{FORMAT}'", metadata.format).into());
    }
    let goal_labels = match metadata.goal_labels {
        Some(labels) if labels.len() == num_goals => labels,
        Some(labels) => {
            return Err(format!(
                "'metadata' has {} goal_labels, expected one per goal ({num_goals})",
                labels.len()
            )
            .into());
        }
        None => (0..num_goals).map(|g| format!("goal {g}")).collect(),
    };
    let spec = EnvSpec { observation, goal, num_actions, max_steps: max_steps as usize };
    let world = GoalMdp::new(MdpParts {
        name: metadata.env,
        spec,
        layout_seed,
        observations,
        transitions,
        goal_inputs,
        goal_states,
        goal_labels,
        state_labels: (0..num_states).map(|s| format!("state {s}")).collect(),
        held_out: held_out.into_iter().map(GoalId).collect(),
    })
    .map_err(|e: MdpError| because("its arrays do not make a world", e))?;
    Ok((world, all_metadata))
}

const OBSERVATIONS: &str = "uint8 [S, H, W] (image observations) or float32 [S, D] (vector observations)";
const GOAL_INPUTS: &str = "uint8 [G, H, W] (image goals) or float32 [G, D] (vector goals)";

/// An array of one input per row, and its rows' form: uint8 [N, H, W] grey images or finite
/// float32 [N, D] vectors.
fn input_rows(member: Member, expected: &str) -> Result<(usize, InputForm, InputRows), Fault> {
    if member.shape().len() == 3 {
        let [rows, height, width] = dims(&member, 3)?;
        let images = member.values(U8, 3, expected)?;
        return Ok((rows, InputForm::Image(ImageShape::new(height, width)), InputRows::Images(images)));
    }
    let [rows, dim] = dims(&member, 2).map_err(|_| wrong(&member, expected))?;
    let key = member.key;
    let values: Vec<f32> = member.values(F32, 2, expected)?;
    if values.iter().any(|v| !v.is_finite()) {
        return Err(
            format!("'{key}' holds a value that is not finite, expected finite float32 vectors").into()
        );
    }
    Ok((rows, InputForm::Vector { dim }, InputRows::Vectors(values)))
}

/// The refusal of transitions that do not fit the observations: `[rows, num_actions]` for
/// `num_states` observations of `each` (as [`form_text`] writes it).
fn unfit_transitions(rows: u64, num_actions: u64, num_states: u64, each: &str) -> Fault {
    format!(
        "'transitions' is [{rows}, {num_actions}] for {num_states} observations of {each}, expected [S, A] with S = {num_states} ≥ 1, A ≥ 1 and observations of at least one value"
    )
    .into()
}

/// An observation's shape as the messages say it: `64x64` for an image, `4 values` for a vector.
fn form_text(form: InputForm) -> String {
    match form {
        InputForm::Image(shape) => shape.to_string(),
        InputForm::Vector { dim } => format!("{dim} values"),
    }
}

/// [`form_text`] of the shape an array's header gives one row: [H, W] or [D].
fn shape_text(each: &[u64]) -> String {
    match each {
        [height, width] => format!("{height}x{width}"),
        dims => format!("{} values", dims.iter().product::<u64>()),
    }
}

impl<'a> Archive<'a> {
    /// The shape an array's .npy header declares, read without inflating its data.
    fn shape_of(&mut self, key: &'static str) -> Result<Vec<u64>, Fault> {
        let entry = self.entry(key)?;
        let header = npyz::NpyHeader::from_reader(entry)
            .map_err(|e| because(format!("'{key}' is not a .npy array"), e))?;
        Ok(header.shape().to_vec())
    }

    fn entry(&mut self, key: &'static str) -> Result<zip::read::ZipFile<'_, Cursor<&'a [u8]>>, Fault> {
        let name = format!("{key}.npy");
        self.zip.by_name(&name).map_err(|e| match e {
            zip::result::ZipError::FileNotFound => {
                format!("no array '{key}' ({name}), expected the arrays of a {FORMAT} file").into()
            }
            other => because(format!("'{key}' cannot be read"), other),
        })
    }

    /// An array's header and data. Its data is inflated only up to what the header declares,
    /// and only after the declared size is checked against what is left of
    /// [`MAX_INFLATED_BYTES`]: a small file that would inflate to more is refused before it is.
    fn member(&mut self, key: &'static str) -> Result<Member, Fault> {
        let remaining = MAX_INFLATED_BYTES - self.inflated;
        let mut entry = self.entry(key)?;
        let header = npyz::NpyHeader::from_reader(&mut entry)
            .map_err(|e| because(format!("'{key}' is not a .npy array"), e))?;
        let item = header.dtype().num_bytes().unwrap_or(0) as u64;
        let declared = describe(&header.dtype().descr(), header.shape());
        let needed = header.shape().iter().try_fold(item, |bytes, &n| bytes.checked_mul(n));
        let Some(needed) = needed.filter(|&needed| needed <= remaining) else {
            let size = needed.map_or("more than 2^64 bytes".to_string(), gigabytes);
            return Err(format!(
                "'{key}' declares {declared} ({size} inflated), more than the {} left of the {} a world file's arrays may inflate to",
                gigabytes(remaining),
                gigabytes(MAX_INFLATED_BYTES)
            )
            .into());
        };
        let mut data = Vec::with_capacity(needed as usize);
        (&mut entry)
            .take(needed)
            .read_to_end(&mut data)
            .map_err(|e| because(format!("'{key}' cannot be read"), e))?;
        if (data.len() as u64) < needed {
            return Err(format!("'{key}' is {declared} but its data is cut short").into());
        }
        drop(entry);
        self.inflated += needed;
        let file = npyz::NpyFile::with_header(header, Cursor::new(data));
        if file.order() != npyz::Order::C {
            return Err(
                format!("'{key}' is in Fortran order, expected C order (numpy.ascontiguousarray)").into()
            );
        }
        Ok(Member { key, file })
    }
}

/// The most that a world file's arrays may inflate to, together: the bound of every world's
/// images, checked before each array is inflated.
pub const MAX_INFLATED_BYTES: u64 = crate::MAX_WORLD_BYTES;

/// `bytes` in GB, as a message says it.
fn gigabytes(bytes: u64) -> String {
    format!("{:.2} GB", bytes as f64 / 1e9)
}

/// "uint32 [25, 4]", as numpy would name an array of numpy dtype `descr` and `shape`.
fn describe(descr: &str, shape: &[u64]) -> String {
    let shape: Vec<String> = shape.iter().map(u64::to_string).collect();
    format!("{} [{}]", numpy_name(descr.trim_matches('\'')), shape.join(", "))
}

/// The shape of `member` as `N` sizes, if it has `N` axes.
fn dims<const N: usize>(member: &Member, expected_ndim: usize) -> Result<[usize; N], Fault> {
    let shape: Vec<usize> = member.shape().iter().map(|&n| n as usize).collect();
    shape.try_into().map_err(|_| {
        format!("'{}' is {}, expected {expected_ndim} axes", member.key, member.describe()).into()
    })
}

fn wrong(member: &Member, expected: &str) -> Fault {
    format!("'{}' is {}, expected {expected}", member.key, member.describe()).into()
}

fn scalar(archive: &mut Archive<'_>, key: &'static str) -> Result<u64, Fault> {
    Ok(archive.member(key)?.values::<u64>(U64, 0, "a uint64 scalar")?[0])
}

/// Each goal's goal states, from the offsets into the flat list.
fn goal_states(archive: &mut Archive<'_>, num_goals: usize) -> Result<Vec<Vec<u32>>, Fault> {
    let offsets = archive.member("goal_state_offsets")?.values::<u64>(U64, 1, "uint64 [G + 1]")?;
    let states = archive.member("goal_states")?.values::<u32>(U32, 1, "uint32 [·]")?;
    let ordered = offsets.windows(2).all(|w| w[0] <= w[1]);
    if offsets.len() != num_goals + 1
        || offsets[0] != 0
        || !ordered
        || offsets[num_goals] != states.len() as u64
    {
        return Err(format!(
            "'goal_state_offsets' is {offsets:?}, expected {} non-decreasing offsets from 0 to the {} goal states",
            num_goals + 1,
            states.len()
        )
        .into());
    }
    Ok(offsets.windows(2).map(|w| states[w[0] as usize..w[1] as usize].to_vec()).collect())
}

/// Writes `world` (preset `preset`) to `path` through a temporary file, so that a failure
/// leaves any file already there intact.
pub fn write(world: &GoalMdp, preset: &str, path: &Path) -> Result<(), WorldFileError> {
    let members = members(world, preset).map_err(|e| fail(path, because("cannot encode it", e)))?;
    write_members(path, &members)
}

fn members(world: &GoalMdp, preset: &str) -> std::io::Result<Vec<(&'static str, Vec<u8>)>> {
    let spec = world.spec();
    let (s, a) = (world.num_states(), spec.num_actions);
    let goals: Vec<_> = world.all_goals().collect();
    let mut members = Vec::new();
    members.push(("observations", rows_npy(world.all_observations(), spec.observation, s)?));
    let transitions: Vec<u32> =
        (0..s as u32).flat_map(|state| (0..a).map(move |action| world.next_state(state, action))).collect();
    members.push(("transitions", npy(&transitions, &[s as u64, a as u64])?));
    members.push(("goal_inputs", rows_npy(world.all_goal_inputs(), spec.goal, goals.len())?));
    let (offsets, goal_states) = goal_state_table(world);
    members.push(("goal_state_offsets", npy(&offsets, &[offsets.len() as u64])?));
    members.push(("goal_states", npy(&goal_states, &[goal_states.len() as u64])?));
    for (name, pool) in [("train_goals", GoalPool::Train), ("held_out_goals", GoalPool::HeldOut)] {
        let ids: Vec<u32> = world.goals(pool).iter().map(|g| g.0).collect();
        members.push((name, npy(&ids, &[ids.len() as u64])?));
    }
    members.push(("max_steps", npy(&[spec.max_steps as u64], &[])?));
    members.push(("layout_seed", npy(&[world.layout_seed()], &[])?));
    let metadata = serde_json::json!({
        "format": FORMAT,
        "pigoal_version": env!("CARGO_PKG_VERSION"),
        "env": world.name(),
        "preset": preset,
        "start_rule": START_RULE,
        "goal_labels": goals.iter().map(|&g| world.goal_label(g)).collect::<Vec<_>>(),
        // How episodes are drawn, as python/pigoal_env replicates it.
        "episode_rng": "environment i of a vectorised environment seeded with s: ChaCha8Rng::seed_from_u64(s), stream i; goal = train_goals[uniform(len)], then start = uniform(S) until the goal does not hold",
    });
    let json = serde_json::to_vec(&metadata)?;
    members.push(("metadata", npy(&json, &[json.len() as u64])?));
    Ok(members)
}

/// `count` rows of `form` as their array: uint8 [N, H, W] or float32 [N, D].
fn rows_npy(rows: &InputRows, form: InputForm, count: usize) -> std::io::Result<Vec<u8>> {
    let count = count as u64;
    match (rows, form) {
        (InputRows::Images(pixels), InputForm::Image(shape)) => {
            npy(pixels, &[count, shape.height as u64, shape.width as u64])
        }
        (InputRows::Vectors(values), InputForm::Vector { dim }) => npy(values, &[count, dim as u64]),
        _ => unreachable!("GoalMdp::new checks that rows are of their form"),
    }
}

/// Every goal's goal states as the format stores them: offsets into one flat list
/// (`goal_state_offsets`, `goal_states`).
pub fn goal_state_table(world: &GoalMdp) -> (Vec<u64>, Vec<u32>) {
    let mut offsets = vec![0u64];
    let mut goal_states = Vec::new();
    for goal in world.all_goals() {
        goal_states.extend_from_slice(world.goal_states(goal));
        offsets.push(goal_states.len() as u64);
    }
    (offsets, goal_states)
}

fn write_members(path: &Path, members: &[(&str, Vec<u8>)]) -> Result<(), WorldFileError> {
    let temporary = path.with_extension("npz.partial");
    let written = (|| -> zip::result::ZipResult<()> {
        let file = std::fs::File::create(&temporary)?;
        let mut zip = zip::ZipWriter::new(std::io::BufWriter::new(file));
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored)
            .large_file(true);
        for (name, bytes) in members {
            zip.start_file(format!("{name}.npy"), options)?;
            zip.write_all(bytes)?;
        }
        zip.finish()?.flush()?;
        Ok(())
    })();
    written.map_err(Cause::new).and_then(|()| std::fs::rename(&temporary, path).map_err(Cause::new)).map_err(
        |cause| {
            let _ = std::fs::remove_file(&temporary);
            fail(path, Fault { reason: "cannot write it".into(), cause: Some(cause) })
        },
    )
}

fn npy<T: npyz::Serialize + npyz::AutoSerialize + Copy>(
    values: &[T],
    shape: &[u64],
) -> std::io::Result<Vec<u8>> {
    let mut out = Cursor::new(Vec::new());
    let mut writer = npyz::WriteOptions::new().default_dtype().shape(shape).writer(&mut out).begin_nd()?;
    writer.extend(values.iter().copied())?;
    writer.finish()?;
    Ok(out.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tabular::{corridor, vector_corridor};

    /// The corridor's members with `key` replaced by `value` (or dropped, for `None`).
    fn altered(key: &str, value: Option<Vec<u8>>) -> Vec<(&'static str, Vec<u8>)> {
        let mut members = members(&corridor(5, &[4, 0, 2], 9, &[1]), "test").unwrap();
        let index = members.iter().position(|(name, _)| *name == key).unwrap();
        match value {
            Some(bytes) => members[index].1 = bytes,
            None => drop(members.remove(index)),
        }
        members
    }

    /// The error of opening a file of `members`, less its path: the reason, then each cause
    /// beneath it, as the command line prints them.
    fn open_error(members: &[(&str, Vec<u8>)]) -> String {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("world.npz");
        write_members(&path, members).unwrap();
        let error = WorldFile::open(&path).unwrap_err();
        match &error.cause {
            Some(cause) => format!("{}: {}", error.reason, crate::with_causes(cause)),
            None => error.reason,
        }
    }

    #[test]
    fn a_written_world_reads_back_the_same() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("corridor.npz");
        let world = corridor(5, &[4, 0, 2], 9, &[1]);
        write(&world, "test", &path).unwrap();
        let file = WorldFile::open(&path).unwrap();
        let read = file.world().unwrap();
        assert_eq!(file.name, "corridor");
        assert_eq!(file.sha256.len(), 64);
        assert_eq!(read.spec(), world.spec());
        assert_eq!(read.all_goal_inputs(), world.all_goal_inputs());
        for state in 0..5 {
            assert_eq!(read.observation(state), world.observation(state));
            assert_eq!(read.next_state(state, 0), world.next_state(state, 0));
            assert_eq!(read.next_state(state, 1), world.next_state(state, 1));
        }
        for goal in world.all_goals() {
            assert_eq!(read.goal_states(goal), world.goal_states(goal));
            assert_eq!(read.goal_label(goal), world.goal_label(goal));
        }
        assert_eq!(read.goals(GoalPool::HeldOut), [GoalId(1)]);
        assert_eq!(read.goals(GoalPool::Train), [GoalId(0), GoalId(2)]);
    }

    #[test]
    fn a_world_of_vector_observations_reads_back_and_refuses_a_value_that_is_not_finite() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("vectors.npz");
        let world = vector_corridor(5, &[4, 0], 9, &[]);
        write(&world, "test", &path).unwrap();
        let read = WorldFile::open(&path).unwrap().world().unwrap();
        assert_eq!(read.spec().observation, InputForm::Vector { dim: 2 });
        assert_eq!(read.all_observations(), world.all_observations());
        let mut members = members(&world, "test").unwrap();
        let mut values = vec![0.5f32; 10];
        values[3] = f32::NAN;
        members[0] = ("observations", npy(&values, &[5, 2]).unwrap());
        assert_eq!(
            open_error(&members),
            "'observations' holds a value that is not finite, expected finite float32 vectors"
        );
    }

    #[test]
    fn a_recorded_world_file_refuses_changed_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("corridor.npz");
        write(&corridor(5, &[4], 9, &[]), "test", &path).unwrap();
        let recorded: WorldFile =
            serde_json::from_str(&serde_json::to_string(&WorldFile::open(&path).unwrap()).unwrap()).unwrap();
        assert!(recorded.world().is_ok(), "the same bytes load");
        let reloaded: WorldFile = serde_json::from_str(&serde_json::to_string(&recorded).unwrap()).unwrap();
        write(&corridor(5, &[3], 9, &[]), "test", &path).unwrap();
        let error = reloaded.world().unwrap_err().to_string();
        assert!(error.contains("changed since the run was configured"), "{error}");
        assert!(error.contains(&recorded.sha256), "{error}");
    }

    #[test]
    fn deflated_members_read_as_numpy_savez_compressed_writes_them() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("compressed.npz");
        let mut zip = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
        let options =
            zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
        for (name, bytes) in members(&corridor(5, &[4], 9, &[]), "test").unwrap() {
            zip.start_file(format!("{name}.npy"), options).unwrap();
            zip.write_all(&bytes).unwrap();
        }
        zip.finish().unwrap();
        assert_eq!(WorldFile::open(&path).unwrap().world().unwrap().num_states(), 5);
    }

    /// A .npy of `values` whose header declares `shape` instead (its data then cut short),
    /// the header's padding shortened to keep its length.
    fn declaring(values: &[u8], real: &[u64], shape: &str) -> Vec<u8> {
        let bytes = npy(values, real).unwrap();
        let find = |from: usize, what: &[u8]| {
            from + bytes[from..].windows(what.len()).position(|w| w == what).unwrap()
        };
        let open = find(0, b"'shape': (") + b"'shape': ".len();
        let close = find(open, b")") + 1;
        let newline = find(close, b"\n");
        let grown = shape.len() - (close - open);
        [&bytes[..open], shape.as_bytes(), &bytes[close..newline - grown], &bytes[newline..]].concat()
    }

    #[test]
    fn the_arrays_sizes_are_checked_from_their_headers_before_the_data_is_inflated() {
        // Observations that declare 100,000 images of 64x64 (400 MB) for a 5-state corridor's
        // transitions: refused for the disagreement, before the observations' data is read
        // (which, cut short here, would have been the error of a reader that inflated first).
        let observations = declaring(&[0u8; 5], &[5, 1, 1], "(100000, 64, 64)");
        assert_eq!(
            open_error(&altered("observations", Some(observations))),
            "'transitions' is [5, 2] for 100000 observations of 64x64, expected [S, A] with S = 100000 ≥ 1, A ≥ 1 and observations of at least one value"
        );
    }

    #[test]
    fn an_array_that_would_inflate_past_the_bound_is_refused_before_it_is_inflated() {
        // Goal states that declare 5 billion values (5 GB) in a file of a few hundred bytes:
        // refused from the header, with the estimate.
        let goal_states = declaring(&[4u8, 0, 0, 0], &[4], "(5000000000,)");
        assert_eq!(
            open_error(&altered("goal_states", Some(goal_states))),
            "'goal_states' declares uint8 [5000000000] (5.00 GB inflated), more than the 4.29 GB left of the 4.29 GB a world file's arrays may inflate to"
        );
    }

    #[test]
    fn a_wrong_dtype_names_the_array_and_the_expected_dtype() {
        let transitions = npy(&[1i64, 0, 2, 0, 3, 1, 4, 2, 4, 3], &[5, 2]).unwrap();
        assert_eq!(
            open_error(&altered("transitions", Some(transitions))),
            "'transitions' is int64 [5, 2], expected uint32 [S, A]"
        );
        let observations = npy(&[0u8; 10], &[5, 2]).unwrap();
        assert_eq!(
            open_error(&altered("observations", Some(observations))),
            "'observations' is uint8 [5, 2], expected uint8 [S, H, W] (image observations) or float32 [S, D] (vector observations)"
        );
    }

    /// The zip reader's error is the error's source, and the error's own message leaves it
    /// out, so that a chain printed whole says it once.
    #[test]
    fn a_reader_error_is_kept_as_the_cause_and_said_once() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("junk.npz");
        std::fs::write(&path, b"junk").unwrap();
        let error = WorldFile::open(&path).unwrap_err();
        assert_eq!(error.reason, "not a .npz (zip) archive, or a truncated one");
        let cause = std::error::Error::source(&error).expect("the zip error").to_string();
        assert!(!cause.is_empty() && !error.to_string().contains(&cause), "{error} / {cause}");
    }

    #[test]
    fn a_missing_array_is_named() {
        let error = open_error(&altered("max_steps", None));
        assert_eq!(error, "no array 'max_steps' (max_steps.npy), expected the arrays of a pigoal-mdp/1 file");
    }

    #[test]
    fn a_transition_out_of_range_is_named() {
        let transitions = npy(&[1u32, 0, 2, 0, 3, 1, 4, 2, 5, 3], &[5, 2]).unwrap();
        let error = open_error(&altered("transitions", Some(transitions)));
        assert_eq!(
            error,
            "its arrays do not make a world: transition from state 4 by action 0 leads to state 5, but there are only 5 states"
        );
    }

    #[test]
    fn a_goal_with_no_goal_state_is_named() {
        let offsets = npy(&[0u64, 1, 1, 3], &[4]).unwrap();
        assert_eq!(
            open_error(&altered("goal_state_offsets", Some(offsets))),
            "its arrays do not make a world: goal 1 (at 0) has no goal state"
        );
        let offsets = npy(&[0u64, 2, 1, 3], &[4]).unwrap();
        assert!(open_error(&altered("goal_state_offsets", Some(offsets))).contains("non-decreasing"));
    }

    #[test]
    fn pools_must_hold_every_goal_once() {
        let train = npy(&[0u32, 1], &[2]).unwrap();
        let error = open_error(&altered("train_goals", Some(train)));
        assert!(error.contains("expected every goal 0..3 exactly once"), "{error}");
    }

    #[test]
    fn a_truncated_archive_or_array_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cut.npz");
        write(&corridor(5, &[4], 9, &[]), "test", &path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        let error = WorldFile::open(&path).unwrap_err().to_string();
        assert!(error.contains("not a .npz (zip) archive, or a truncated one"), "{error}");
        let mut cut = npy(&[1u32, 0, 2, 0, 3, 1, 4, 2, 4, 3], &[5, 2]).unwrap();
        cut.truncate(cut.len() - 8);
        assert_eq!(
            open_error(&altered("transitions", Some(cut))),
            "'transitions' is uint32 [5, 2] but its data is cut short"
        );
    }

    #[test]
    fn metadata_must_name_the_format() {
        let json = br#"{"format": "something-else", "env": "x"}"#;
        let metadata = npy(json, &[json.len() as u64]).unwrap();
        assert_eq!(
            open_error(&altered("metadata", Some(metadata))),
            "'metadata' format is 'something-else', expected 'pigoal-mdp/1'"
        );
    }
}
