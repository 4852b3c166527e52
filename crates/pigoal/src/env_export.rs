//! `pigoal env export`: a benchmark's whole finite MDP as a NumPy `.npz`, so that it can be
//! used from Python without Rust (`python/pigoal_env`).
//!
//! Arrays (all plain `.npy` members, uncompressed, as `numpy.savez` writes them):
//!
//! | name | dtype, shape | what |
//! |---|---|---|
//! | `observations` | u8 [S, H, W] | every state's grey image |
//! | `transitions` | u32 [S, A] | the next state of every state and action |
//! | `goal_inputs` | u8 [G, H, W] or f32 [G, D] | every goal's input |
//! | `goal_state_offsets`, `goal_states` | u64 [G + 1], u32 [·] | goal g's goal states are `goal_states[offsets[g]:offsets[g+1]]` |
//! | `train_goals`, `held_out_goals` | u32 [·] | the two goal pools |
//! | `max_steps` | u64 [] | T |
//! | `layout_seed` | u64 [] | the seed of the world |
//! | `metadata` | u8 [·] | UTF-8 JSON: format, pigoal version, benchmark, preset, the start rule, goal labels |
//!
//! Episodes start at a state drawn uniformly among the states where the commanded goal does
//! not hold (`start_rule` in the metadata), the goal drawn uniformly from the pool.

use std::io::{Cursor, Write};
use std::path::Path;

use anyhow::{Context, Result};
use npyz::WriterBuilder;
use pigoal_envs::{GoalInputs, GoalMdp, GoalPool};
use serde::Serialize;

/// The value of the metadata's `format` key.
pub const FORMAT: &str = "pigoal-mdp/1";

#[derive(Serialize)]
struct Metadata<'a> {
    format: &'static str,
    pigoal_version: &'static str,
    env: &'a str,
    preset: &'a str,
    start_rule: &'static str,
    goal_labels: Vec<&'a str>,
    /// How episodes are drawn: ChaCha8 streams and rand 0.10's integer sampling, as
    /// `python/pigoal_env` replicates them.
    episode_rng: &'static str,
}

/// Writes the MDP of `world` (preset `preset`) to `path`.
pub fn export(world: &GoalMdp, preset: &str, path: &Path) -> Result<()> {
    let spec = world.spec();
    let (s, a) = (world.num_states(), spec.num_actions);
    let (h, w) = (spec.observation.height as u64, spec.observation.width as u64);
    let goals: Vec<_> = world.all_goals().collect();
    let mut members: Vec<(&str, Vec<u8>)> = Vec::new();
    let observations: Vec<u8> = (0..s as u32).flat_map(|state| world.observation(state).to_vec()).collect();
    members.push(("observations", npy(&observations, &[s as u64, h, w])?));
    let transitions: Vec<u32> = (0..s as u32)
        .flat_map(|state| (0..a).map(move |action| (state, action)))
        .map(|(st, ac)| world.next_state(st, ac))
        .collect();
    members.push(("transitions", npy(&transitions, &[s as u64, a as u64])?));
    let num_goals = goals.len() as u64;
    members.push(match world.all_goal_inputs() {
        GoalInputs::Images(pixels) => {
            let (gh, gw) = match spec.goal {
                pigoal_envs::GoalForm::Image(shape) => (shape.height as u64, shape.width as u64),
                pigoal_envs::GoalForm::Vector { .. } => unreachable!("image goal inputs have an image form"),
            };
            ("goal_inputs", npy(pixels, &[num_goals, gh, gw])?)
        }
        GoalInputs::Vectors(values) => {
            ("goal_inputs", npy(values, &[num_goals, values.len() as u64 / num_goals])?)
        }
    });
    let mut offsets = vec![0u64];
    let mut goal_states = Vec::new();
    for &goal in &goals {
        goal_states.extend_from_slice(world.goal_states(goal));
        offsets.push(goal_states.len() as u64);
    }
    members.push(("goal_state_offsets", npy(&offsets, &[offsets.len() as u64])?));
    members.push(("goal_states", npy(&goal_states, &[goal_states.len() as u64])?));
    for (name, pool) in [("train_goals", GoalPool::Train), ("held_out_goals", GoalPool::HeldOut)] {
        let ids: Vec<u32> = world.goals(pool).iter().map(|g| g.0).collect();
        members.push((name, npy(&ids, &[ids.len() as u64])?));
    }
    members.push(("max_steps", npy(&[spec.max_steps as u64], &[])?));
    members.push(("layout_seed", npy(&[world.layout_seed()], &[])?));
    let metadata = Metadata {
        format: FORMAT,
        pigoal_version: env!("CARGO_PKG_VERSION"),
        env: world.name(),
        preset,
        start_rule: "uniform over the states where the commanded goal does not hold",
        goal_labels: goals.iter().map(|&g| world.goal_label(g)).collect(),
        episode_rng: "environment i of a vectorised environment seeded with s: ChaCha8Rng::seed_from_u64(s), stream i; goal = train_goals[uniform(len)], then start = uniform(S) until the goal does not hold",
    };
    let json = serde_json::to_vec(&metadata)?;
    members.push(("metadata", npy(&json, &[json.len() as u64])?));

    let file = std::fs::File::create(path).with_context(|| format!("cannot write {}", path.display()))?;
    let mut zip = zip::ZipWriter::new(std::io::BufWriter::new(file));
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Stored)
        .large_file(true);
    for (name, bytes) in members {
        zip.start_file(format!("{name}.npy"), options)?;
        zip.write_all(&bytes)?;
    }
    zip.finish()?.flush()?;
    Ok(())
}

fn npy<T: npyz::Serialize + npyz::AutoSerialize + Copy>(values: &[T], shape: &[u64]) -> Result<Vec<u8>> {
    let mut out = Cursor::new(Vec::new());
    {
        let mut writer =
            npyz::WriteOptions::new().default_dtype().shape(shape).writer(&mut out).begin_nd()?;
        writer.extend(values.iter().copied())?;
        writer.finish()?;
    }
    Ok(out.into_inner())
}
