//! `pigoal env export` and `python/pigoal_env`: for the same seed and actions, the Gymnasium
//! environments give exactly pigoal's observations, goal inputs, rewards and episode ends; and
//! every registered id passes Gymnasium's own `check_env` on the world its version names.
//!
//! Needs python3 with numpy and gymnasium (`$PIGOAL_PYTHON` names another interpreter).
//! Without them the tests say SKIPPED and pass, unless `PIGOAL_REQUIRE_PYTHON` is set, as CI
//! sets it.

use std::process::Command;

use pigoal_envs::{EnvConfig, GoalInput, GoalPool, TabularEnv, VecEnv};

mod common;
use common::python_with_gymnasium;

const STEPS: usize = 300;
const NUM_ENVS: usize = 3;
const SEED: u64 = 7;

/// FNV-1a, 64 bits: the same few lines in the Python script below.
fn fnv(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

fn action(t: usize, env: usize) -> usize {
    (t * 7 + env * 3 + t / 5) % 6
}

const SCRIPT: &str = r#"
import sys
sys.path.insert(0, sys.argv[1])
import numpy as np
from pigoal_env import PigoalVectorEnv
def fnv(data):
    h = 0xcbf29ce484222325
    for b in data:
        h = ((h ^ b) * 0x100000001b3) & 0xFFFFFFFFFFFFFFFF
    return h
steps, n, seed = int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
envs = PigoalVectorEnv(sys.argv[2], n)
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

const PACKAGE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../python");

const CHECK: &str = r#"
import sys, warnings
sys.path.insert(0, sys.argv[1])
import gymnasium
from gymnasium.utils.env_checker import check_env
import pigoal_env
env = gymnasium.make(sys.argv[2], path=sys.argv[3])
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    check_env(env.unwrapped)
print(env.observation_space)
"#;

#[test]
fn every_registered_id_passes_gymnasiums_check_on_the_world_its_version_names() {
    let Some(python) = python_with_gymnasium() else { return };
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
            let output = Command::new(&python).args(["-c", CHECK, PACKAGE, &id]).arg(&path).output().unwrap();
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
    let Some(python) = python_with_gymnasium() else { return };
    let dir = tempfile::tempdir().unwrap();
    for (env, preset) in [("object-manipulation", "tiny"), ("object-search", "tiny")] {
        let export_path = dir.path().join(format!("{env}.npz"));
        export(env, preset, &export_path);

        let output = Command::new(&python)
            .args(["-c", SCRIPT, PACKAGE])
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
                let goal = match batch.goal_input(e) {
                    GoalInput::Image(pixels) => fnv(pixels),
                    GoalInput::Vector(values) => {
                        fnv(&values.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>())
                    }
                };
                let (reached, truncated) = (batch.reached(e) as u8, batch.truncated(e) as u8);
                episodes += usize::from(batch.done(e));
                from_pigoal.push_str(&format!(
                    "{} {goal} {reached} {reached} {truncated}\n",
                    fnv(batch.observation(e))
                ));
            }
        }
        assert!(episodes > 20, "{env}: the trace covers many episodes ({episodes})");
        assert_eq!(from_python, from_pigoal, "{env} / {preset}: Python and pigoal differ");
    }
}
