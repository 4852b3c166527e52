//! What the command-line tests share: running pigoal, a short DQN run, and the metrics that
//! an interruption must leave as they are.

#![allow(dead_code)] // each test file uses its own part

use std::path::Path;
use std::process::{Child, Command, Output, Stdio};

pub fn pigoal(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pigoal")).args(args).current_dir(dir).output().expect("pigoal runs")
}

/// `pigoal ARGS` in `dir`, left running, its output discarded.
pub fn spawn(args: &[String], dir: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_pigoal"))
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("pigoal starts")
}

/// Object Manipulation at 36×36 with T = 12: the small world of the short runs.
pub const SMALL_OM: [&str; 6] =
    ["--set", "image_height=36", "--set", "image_width=36", "--set", "max_steps=12"];

/// A short DQN run on `env`: rows every 400 steps, evaluations every 800 on 8 episodes,
/// learning from step 200, a checkpoint every `checkpoint_interval`.
pub fn short_dqn(env: &str, out: &str, steps: &str, checkpoint_interval: &str) -> Vec<String> {
    [
        "train",
        "--env",
        env,
        "--method",
        "dqn",
        "--steps",
        steps,
        "--log-interval",
        "400",
        "--checkpoint-interval",
        checkpoint_interval,
        "--eval-interval",
        "800",
        "--eval-episodes",
        "8",
        "--out",
        out,
        "--set",
        "learning_starts=200",
    ]
    .map(str::to_string)
    .to_vec()
}

/// [`short_dqn`] on the small Object Manipulation world ([`SMALL_OM`]); a few seconds.
pub fn short_dqn_run(out: &str, steps: &str, checkpoint_interval: &str) -> Vec<String> {
    let mut args = short_dqn("object-manipulation", out, steps, checkpoint_interval);
    args.extend(SMALL_OM.map(str::to_string));
    args
}

/// Every column of metrics.csv but SPS (the 8th): what an interruption must not change.
pub fn metrics_without_sps(run: &Path) -> Vec<String> {
    let metrics = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    metrics
        .lines()
        .map(|line| {
            let columns: Vec<&str> = line.split(',').collect();
            [&columns[..7], &columns[8..]].concat().join(",")
        })
        .collect()
}

/// The interpreter, if it has numpy, gymnasium and the installed `pigoal` package (whose
/// extension python/pigoal_env reads world files with); `None` (the test skips) unless CI
/// requires it (`PIGOAL_REQUIRE_PYTHON`).
pub fn python_with_pigoal() -> Option<String> {
    let python = python_with_gymnasium()?;
    python_importing(python, "pigoal._native, pigoal_env", "python3 -m pip install ./python")
}

/// The interpreter, if it has numpy and gymnasium; `None` (the test skips) unless CI requires it
/// (`PIGOAL_REQUIRE_PYTHON`). `$PIGOAL_PYTHON` names another interpreter than python3.
pub fn python_with_gymnasium() -> Option<String> {
    let python = std::env::var("PIGOAL_PYTHON").unwrap_or_else(|_| "python3".into());
    python_importing(python, "numpy, gymnasium", "python3 -m pip install numpy gymnasium")
}

/// `python`, if it imports `modules` (from outside the source tree, so that python/ does not
/// stand in for the installed package); else `None`, or a failure where CI requires Python.
fn python_importing(python: String, modules: &str, install: &str) -> Option<String> {
    let ready = Command::new(&python)
        .args(["-c", &format!("import {modules}")])
        .current_dir(std::env::temp_dir())
        .output()
        .is_ok_and(|o| o.status.success());
    if ready {
        return Some(python);
    }
    assert!(
        std::env::var_os("PIGOAL_REQUIRE_PYTHON").is_none(),
        "{python} importing {modules} is required ({install})"
    );
    println!("SKIPPED: {python} cannot import {modules} ({install})");
    None
}

/// A 400-step run of `method` on `device` into `dir/out` (Object Manipulation `tiny`, rows
/// every 200 steps, learning from step 200): its metrics without the SPS column. What each
/// optional backend's test trains.
pub fn short_run_on(device: &str, method: &str, dir: &Path, out: &str) -> Vec<String> {
    let args = [
        "train",
        "--device",
        device,
        "--method",
        method,
        "--steps",
        "400",
        "--log-interval",
        "200",
        "--eval-episodes",
        "8",
        "--out",
        out,
        "--set",
        "learning_starts=200",
    ];
    let output = pigoal(&args, dir);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    metrics_without_sps(&dir.join(out))
}
