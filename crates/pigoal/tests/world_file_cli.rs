//! `--env file:PATH.npz`: a world file trains exactly as the world it holds, a run refuses a
//! changed file, a malformed file is one line with exit 2, and the README's grid world goes
//! from Python through `env check`, `sweep` and `report`.

use std::path::Path;
use std::process::Command;

mod common;
use common::{SMALL_OM, metrics_without_sps, pigoal, python_with_gymnasium};

/// The short run of [`common::short_dqn`], with the default checkpoint interval.
fn short_dqn(env: &str, out: &str, steps: &str) -> Vec<String> {
    common::short_dqn(env, out, steps, "10000")
}

fn run(args: &[String], dir: &Path) -> std::process::Output {
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    pigoal(&args, dir)
}

fn export_small_world(dir: &Path, layout_seed: &str) {
    let mut args =
        vec!["env", "export", "--env", "object-manipulation", "--preset", "tiny", "--out", "world.npz"];
    args.extend(SMALL_OM);
    args.extend(["--layout-seed", layout_seed]);
    let output = pigoal(&args, dir);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
}

#[test]
fn a_world_file_trains_exactly_as_the_benchmark_it_holds() {
    let dir = tempfile::tempdir().unwrap();
    export_small_world(dir.path(), "0");
    let mut built_in = short_dqn("object-manipulation", "built-in", "800");
    built_in.extend(["--preset", "tiny"].map(str::to_string));
    built_in.extend(SMALL_OM.map(str::to_string));
    for args in [built_in, short_dqn("file:world.npz", "from-file", "800")] {
        let output = run(&args, dir.path());
        assert!(output.status.success(), "{args:?}: {}", String::from_utf8_lossy(&output.stderr));
    }
    let (built_in, from_file) = (
        metrics_without_sps(&dir.path().join("built-in")),
        metrics_without_sps(&dir.path().join("from-file")),
    );
    assert_eq!(built_in.len(), 3, "a header and two rows: {built_in:?}");
    assert_eq!(built_in, from_file);
    let config = std::fs::read_to_string(dir.path().join("from-file/config.toml")).unwrap();
    let sha256 =
        config.lines().find_map(|l| l.strip_prefix("sha256 = ")).expect("the file's hash is recorded");
    assert_eq!(sha256.trim_matches('"').len(), 64, "{config}");
    assert!(config.contains("preset = \"file\""), "{config}");
}

#[test]
fn resume_refuses_a_changed_world_file_and_keeps_the_run() {
    let dir = tempfile::tempdir().unwrap();
    export_small_world(dir.path(), "0");
    let first = run(&short_dqn("file:world.npz", "run", "400"), dir.path());
    assert!(first.status.success(), "{}", String::from_utf8_lossy(&first.stderr));
    let before = std::fs::read(dir.path().join("run/metrics.csv")).unwrap();
    export_small_world(dir.path(), "5");
    let resumed = pigoal(
        &["train", "--config", "run/config.toml", "--steps", "800", "--out", "run", "--resume"],
        dir.path(),
    );
    let message = String::from_utf8_lossy(&resumed.stderr);
    assert_eq!(resumed.status.code(), Some(2), "{message}");
    assert_eq!(message.trim_end().lines().count(), 1, "{message}");
    assert!(message.contains("changed since the run was configured"), "{message}");
    assert_eq!(std::fs::read(dir.path().join("run/metrics.csv")).unwrap(), before);
}

#[test]
fn a_malformed_or_missing_world_file_is_one_line_with_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("junk.npz"), b"not a zip archive").unwrap();
    for (env, expected) in
        [("file:junk.npz", "not a .npz (zip) archive"), ("file:absent.npz", "cannot read it")]
    {
        for args in [vec!["env", "check", "--env", env], vec!["train", "--env", env, "--out", "run"]] {
            let output = pigoal(&args, dir.path());
            let message = String::from_utf8_lossy(&output.stderr);
            assert_eq!(output.status.code(), Some(2), "{args:?}: {message}");
            assert_eq!(message.trim_end().lines().count(), 1, "{args:?}: {message}");
            assert!(message.contains(expected), "{args:?}: {message}");
        }
    }
    assert!(!dir.path().join("run").exists(), "nothing is written for a world that cannot be read");
}

/// The README's walkthrough: `python/examples/grid_world.py` writes the world, `env check`
/// finds it well formed, a sweep trains on it and `report` tabulates the sweep.
#[test]
fn the_readme_grid_world_goes_from_python_through_check_sweep_and_report() {
    let Some(python) = python_with_gymnasium() else { return };
    let dir = tempfile::tempdir().unwrap();
    let example = concat!(env!("CARGO_MANIFEST_DIR"), "/../../python/examples/grid_world.py");
    let written = Command::new(python).arg(example).arg("grid.npz").current_dir(dir.path()).output().unwrap();
    assert!(written.status.success(), "{}", String::from_utf8_lossy(&written.stderr));

    let check = pigoal(&["env", "check", "--env", "file:grid.npz"], dir.path());
    let report = String::from_utf8_lossy(&check.stdout);
    assert!(check.status.success(), "{report}");
    assert!(
        report.contains("grid-room / file (layout seed 0): 36 states, 10 goals (8 train, 2 held out)"),
        "{report}"
    );
    assert!(report.contains("well formed: yes"), "{report}");

    let sweep = pigoal(
        &[
            "sweep",
            "--envs",
            "file:grid.npz",
            "--methods",
            "dqn",
            "--seeds",
            "0..2",
            "--steps",
            "600",
            "--jobs",
            "2",
            "--out",
            "sweep",
            "--set",
            "eval_interval=300",
            "--set",
            "eval_episodes=10",
        ],
        dir.path(),
    );
    assert!(sweep.status.success(), "{}", String::from_utf8_lossy(&sweep.stderr));
    assert!(dir.path().join("sweep/runs/grid-file-dqn-s1/metrics.csv").exists());

    let report = pigoal(&["report", "sweep", "--format", "md,csv"], dir.path());
    assert!(report.status.success(), "{}", String::from_utf8_lossy(&report.stderr));
    let tidy = std::fs::read_to_string(dir.path().join("sweep/report/results.csv")).unwrap();
    assert!(tidy.lines().any(|l| l.starts_with("grid-file-dqn-s1,file:grid.npz/file,dqn,1,600,")), "{tidy}");
}

/// A world file of vector observations and vector goals (`grid_world.py --vectors`: each cell
/// as its two coordinates) trains with the MLP torso, and PI-Goal learns it: its greedy
/// success on the training goals ends well above what a random policy gets (about 0.1 in 20
/// moves on a 6x6 grid).
#[test]
fn pi_goal_learns_a_world_file_of_vector_observations() {
    let Some(python) = python_with_gymnasium() else { return };
    let dir = tempfile::tempdir().unwrap();
    let example = concat!(env!("CARGO_MANIFEST_DIR"), "/../../python/examples/grid_world.py");
    let written = Command::new(python)
        .args([example, "grid.npz", "--vectors"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(written.status.success(), "{}", String::from_utf8_lossy(&written.stderr));
    let steps = "6000";
    let args = ["train", "--env", "file:grid.npz", "--method", "pi-goal", "--steps", steps, "--out", "run"];
    let sets = ["--set", "eval_interval=6000", "--set", "eval_episodes=200"];
    let trained = pigoal(&[&args[..], &sets[..]].concat(), dir.path());
    assert!(trained.status.success(), "{}", String::from_utf8_lossy(&trained.stderr));
    let metrics = std::fs::read_to_string(dir.path().join("run/metrics.csv")).unwrap();
    let header: Vec<&str> = metrics.lines().next().unwrap().split(',').collect();
    let last: Vec<&str> = metrics.lines().last().unwrap().split(',').collect();
    let column = header.iter().position(|&name| name == "eval_success_rate").unwrap();
    let greedy: f64 = last[column].parse().unwrap();
    assert!(greedy >= 0.5, "greedy success {greedy} after {steps} steps\n{metrics}");
}
