//! `pigoal env export` and `python/pigoal_env`: for the same seed and actions, the Gymnasium
//! environments give exactly pigoal's observations, goal inputs, rewards and episode ends; and
//! every registered id passes Gymnasium's own `check_env` on the world its version names.
//!
//! Needs python3 with numpy, gymnasium and the installed `pigoal` package
//! (`python3 -m pip install ./python`; `$PIGOAL_PYTHON` names another interpreter).
//! Without them the tests say SKIPPED and pass, unless `PIGOAL_REQUIRE_PYTHON` is set, as CI
//! sets it.

use std::process::Command;

use pigoal_envs::{EnvConfig, GoalPool, InputRow, TabularEnv, VecEnv};

mod common;
use common::python_with_pigoal;

const STEPS: usize = 300;
const NUM_ENVS: usize = 3;
const SEED: u64 = 7;

/// FNV-1a, 64 bits: the same few lines in the Python script below.
fn fnv(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

/// [`fnv`] of an input's bytes: its pixels, or its floats little-endian (as numpy's `tobytes`).
fn fnv_of(input: InputRow<'_>) -> u64 {
    match input {
        InputRow::Image(pixels) => fnv(pixels),
        InputRow::Vector(values) => fnv(&values.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>()),
    }
}

fn action(t: usize, env: usize) -> usize {
    (t * 7 + env * 3 + t / 5) % 6
}

const SCRIPT: &str = r#"
import sys
import numpy as np
from pigoal_env import PigoalVectorEnv
def fnv(data):
    h = 0xcbf29ce484222325
    for b in data:
        h = ((h ^ b) * 0x100000001b3) & 0xFFFFFFFFFFFFFFFF
    return h
steps, n, seed = int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
envs = PigoalVectorEnv(sys.argv[1], n)
envs.reset(seed=seed)
for t in range(steps):
    actions = np.array([(t * 7 + e * 3 + t // 5) % 6 for e in range(n)])
    obs, rewards, terminated, truncated, _ = envs.step(actions)
    for e in range(n):
        print(fnv(obs["observation"][e].tobytes()), fnv(obs["goal"][e].tobytes()), int(rewards[e]),
              int(terminated[e]), int(truncated[e]))
"#;

fn export(env: &str, preset: &str, out: &std::path::Path) {
    let output = Command::new(env!("CARGO_BIN_EXE_pigoal"))
        .args(["env", "export", "--env", env, "--preset", preset, "--out"])
        .arg(out)
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
}

const CHECK: &str = r#"
import sys, warnings
import gymnasium
from gymnasium.utils.env_checker import check_env
import pigoal_env
env = gymnasium.make(sys.argv[1], path=sys.argv[2])
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    check_env(env.unwrapped)
print(env.observation_space)
"#;

#[test]
fn every_registered_id_passes_gymnasiums_check_on_the_world_its_version_names() {
    let Some(python) = python_with_pigoal() else { return };
    let dir = tempfile::tempdir().unwrap();
    for (name, env) in [
        ("ObjectManipulation", "object-manipulation"),
        ("ObjectSearch", "object-search"),
        ("EmbodiedQA", "embodied-qa"),
    ] {
        for preset in ["paper", "small", "tiny"] {
            let path = dir.path().join(format!("{env}-{preset}.npz"));
            export(env, preset, &path);
            let id = format!("pigoal/{name}-{preset}-v0");
            let output = Command::new(&python).args(["-c", CHECK, &id]).arg(&path).output().unwrap();
            assert!(
                output.status.success(),
                "{id}: {} (a changed world needs a new version in python/pigoal_env/registration.py)",
                String::from_utf8_lossy(&output.stderr)
            );
            let spaces = String::from_utf8_lossy(&output.stdout);
            assert!(spaces.contains("'observation': Box(0, 255, (1, "), "{id}: {spaces}");
        }
    }
}

#[test]
fn python_environments_over_an_export_repeat_pigoal_step_for_step() {
    let Some(python) = python_with_pigoal() else { return };
    let dir = tempfile::tempdir().unwrap();
    for (env, preset) in [("object-manipulation", "tiny"), ("object-search", "tiny")] {
        let export_path = dir.path().join(format!("{env}.npz"));
        export(env, preset, &export_path);

        let output = Command::new(&python)
            .args(["-c", SCRIPT])
            .arg(&export_path)
            .args([STEPS.to_string(), NUM_ENVS.to_string(), SEED.to_string()])
            .output()
            .unwrap();
        assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
        let from_python = String::from_utf8(output.stdout).unwrap();

        let world = EnvConfig::preset(env, preset).unwrap().build().unwrap();
        let envs = (0..NUM_ENVS).map(|_| TabularEnv::new(world.clone(), GoalPool::Train).unwrap()).collect();
        let mut vec_env = VecEnv::new(envs, SEED).unwrap();
        let mut from_pigoal = String::new();
        let mut episodes = 0;
        for t in 0..STEPS {
            let actions: Vec<usize> = (0..NUM_ENVS).map(|e| action(t, e)).collect();
            let batch = vec_env.step(&actions);
            for e in 0..NUM_ENVS {
                let goal = fnv_of(batch.goal_input(e));
                let (reached, truncated) = (batch.reached(e) as u8, batch.truncated(e) as u8);
                episodes += usize::from(batch.done(e));
                from_pigoal.push_str(&format!(
                    "{} {goal} {reached} {reached} {truncated}\n",
                    fnv_of(batch.observation(e))
                ));
            }
        }
        assert!(episodes > 20, "{env}: the trace covers many episodes ({episodes})");
        assert_eq!(from_python, from_pigoal, "{env} / {preset}: Python and pigoal differ");
    }
}

/// Writes a good world with `write_mdp`, then one file per way of damaging it, and prints
/// each file's name and what `GoalMdp` says of it.
const MALFORMED: &str = r#"
import os, sys
import numpy as np
from pigoal_env import GoalMdp, write_mdp
out = sys.argv[1]
base = os.path.join(out, "base.npz")
observations = np.arange(4, dtype=np.uint8).reshape(4, 1, 1)
transitions = [[min(s + 1, 3), max(s - 1, 0)] for s in range(4)]
write_mdp(base, observations, transitions, np.array([[1.0], [0.0]], np.float32), [[3], [0]], 6)
arrays = dict(np.load(base))
t = arrays["transitions"]
cases = {
    "int64-transitions": {"transitions": t.astype(np.int64)},
    "big-endian-transitions": {"transitions": t.astype(">u4")},
    "fortran-transitions": {"transitions": np.asfortranarray(t)},
    "transition-out-of-range": {"transitions": np.where(t == 3, 4, t).astype(np.uint32)},
    "nan-goal": {"goal_inputs": np.array([[np.nan], [0.0]], np.float32)},
    "inf-goal": {"goal_inputs": np.array([[np.inf], [0.0]], np.float32)},
    "zero-max-steps": {"max_steps": np.uint64(0)},
    "float-max-steps": {"max_steps": np.float64(2.5)},
    "goal-everywhere": {"goal_states": np.array([0, 1, 2, 3, 0], np.uint32),
                        "goal_state_offsets": np.array([0, 4, 5], np.uint64)},
    "goal-state-out-of-range": {"goal_states": np.array([7, 0], np.uint32)},
    "goal-listed-twice": {"train_goals": np.array([0, 0], np.uint32), "held_out_goals": np.array([1], np.uint32)},
    "no-metadata-format": {"metadata": np.frombuffer(b'{"env": "x"}', np.uint8)},
}
for name, changes in cases.items():
    path = os.path.join(out, name + ".npz")
    np.savez(path, **{**arrays, **changes})
    try:
        GoalMdp(path)
        print(f"{name}\taccepted")
    except ValueError as error:
        print(f"{name}\t{error}")
"#;

/// One rule set: every damaged world file that pigoal refuses, python/pigoal_env refuses with
/// the same line, since both read it with pigoal's reader.
#[test]
fn the_python_environments_refuse_each_damaged_world_file_in_pigoals_words() {
    let Some(python) = python_with_pigoal() else { return };
    let dir = tempfile::tempdir().unwrap();
    let output = Command::new(&python).args(["-c", MALFORMED]).arg(dir.path()).output().unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let said = String::from_utf8(output.stdout).unwrap();
    assert_eq!(said.lines().count(), 12, "{said}");
    for line in said.lines() {
        let (name, python_says) = line.split_once('\t').unwrap();
        assert_ne!(python_says, "accepted", "{name}");
        let file = dir.path().join(format!("{name}.npz"));
        let check = Command::new(env!("CARGO_BIN_EXE_pigoal"))
            .args(["env", "check", "--env"])
            .arg(format!("file:{}", file.display()))
            .output()
            .unwrap();
        let pigoal_says = String::from_utf8_lossy(&check.stderr);
        assert_eq!(check.status.code(), Some(2), "{name}: {pigoal_says}");
        assert_eq!(pigoal_says.trim_end(), format!("error: {python_says}"), "{name}");
    }
    assert!(said.contains("'transitions' is uint32 (big-endian) [4, 2], expected uint32 [S, A]"), "{said}");
}
