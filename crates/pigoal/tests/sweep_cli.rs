//! `pigoal sweep`, run as a user runs it: the cross product runs as separate processes, a
//! failed run is reported with its log and does not stop the others, and a second call skips
//! what finished.

use std::process::Command;

fn pigoal(args: &[&str], dir: &std::path::Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_pigoal")).args(args).current_dir(dir).output().expect("pigoal runs")
}

const SWEEP: [&str; 23] = [
    "sweep",
    "--methods",
    "dqn",
    "--seeds",
    "0..2",
    "--grid",
    "learning_rate=0.001,1",
    "--steps",
    "400",
    "--set",
    "learning_starts=200",
    "--set",
    "log_interval=200",
    "--set",
    "eval_episodes=8",
    "--jobs",
    "2",
    "--out",
    "sweep",
    "--set",
    "max_steps=12",
    "--set",
    "max_grad_norm=1000000",
];

#[test]
fn a_sweep_isolates_failures_and_skips_finished_runs_when_run_again() {
    let dir = tempfile::tempdir().unwrap();
    let output = pigoal(&SWEEP, dir.path());
    let stdout = String::from_utf8_lossy(&output.stdout);
    // A learning rate of 1 without clipping makes the TD loss diverge: those two runs fail,
    // the others finish.
    assert_eq!(output.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("4 runs, 0 finished already, 4 to run, 2 at a time"), "{stdout}");
    assert_eq!(stdout.matches("FAILED").count(), 2, "{stdout}");
    assert!(stdout.contains("training diverged"), "the failure quotes the run's log: {stdout}");
    let runs = dir.path().join("sweep/runs");
    let good = runs.join("object-manipulation-tiny-dqn-learning_rate=0.001-s1");
    let status = std::fs::read_to_string(good.join("status.json")).unwrap();
    assert!(status.contains("\"finished\""), "{status}");
    let bad = runs.join("object-manipulation-tiny-dqn-learning_rate=1-s0");
    assert!(std::fs::read_to_string(bad.join("status.json")).unwrap().contains("\"failed\""));
    let manifest = std::fs::read_to_string(dir.path().join("sweep/manifest.tsv")).unwrap();
    assert_eq!(manifest.lines().count(), 5, "{manifest}");

    // `sweep status` reads the same status files; the failures carry the exit status.
    let status = pigoal(&["sweep", "status", "sweep"], dir.path());
    let table = String::from_utf8_lossy(&status.stdout);
    assert_eq!(status.status.code(), Some(0), "{table}");
    assert!(table.trim_end().ends_with("4 runs: 2 finished, 2 failed"), "{table}");
    let failed = table.lines().find(|l| l.contains("learning_rate=1-s0")).unwrap();
    assert!(failed.contains("failed") && failed.contains("exit 1, at step"), "{failed}");
    assert!(failed.contains("training diverged"), "{failed}");

    let dry = pigoal(&[&SWEEP[..], &["--dry-run"]].concat(), dir.path());
    let listed = String::from_utf8_lossy(&dry.stdout);
    assert_eq!(listed.matches("skip (finished)").count(), 2, "{listed}");
    assert_eq!(listed.matches("resume").count(), 2, "{listed}");
    // The estimate comes from the speeds this sweep's own runs measured.
    assert!(listed.contains("estimate: ") && listed.contains("speeds from 4 runs measured here"), "{listed}");
    assert!(!listed.contains("no measured speed"), "{listed}");
    // Another sweep's dry run finds those speeds in the folder that holds the sweep.
    let other = ["sweep", "--methods", "dqn", "--steps", "400", "--out", "other", "--dry-run"];
    let dry = pigoal(&[&other[..], &["--speeds-from", "."]].concat(), dir.path());
    let listed = String::from_utf8_lossy(&dry.stdout);
    assert!(listed.contains("speeds from 4 runs measured here and, for 0 of 3, the table"), "{listed}");
    // With no runs to go by, it falls back on the shipped table of this machine, or on the
    // Xeon's, which names its machine, and says so where this machine is another.
    let fresh = tempfile::tempdir().unwrap();
    let dry = pigoal(&other, fresh.path());
    let listed = String::from_utf8_lossy(&dry.stdout);
    let machine = pigoal_experiment::run_dir::this_machine();
    let shipped = ["Intel(R) Xeon(R) Processor @ 2.00GHz, 2 cores", "AMD EPYC, 2 cores"];
    let table = if shipped.contains(&machine.as_str()) { machine.as_str() } else { shipped[0] };
    let fallback =
        format!("speeds from 0 runs measured here and, for 3 of 3, the table shipped with pigoal ({table},");
    assert!(listed.contains(&fallback), "{listed}");
    assert_eq!(listed.contains("not the table's"), machine != table, "{listed}");

    let log = std::fs::read_to_string(good.join("train.log")).unwrap();
    let again = pigoal(&SWEEP, dir.path());
    let stdout = String::from_utf8_lossy(&again.stdout);
    assert!(stdout.contains("4 runs, 2 finished already, 2 to run"), "{stdout}");
    assert_eq!(
        std::fs::read_to_string(good.join("train.log")).unwrap(),
        log,
        "a finished run is not run again"
    );
}

#[test]
fn a_bad_sweep_is_refused_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    for (args, expected) in [
        (vec!["sweep", "--methods", "dqn,sac", "--out", "s"], "unknown method 'sac'"),
        (vec!["sweep", "--seeds", "x", "--out", "s"], "--seeds 'x' cannot be read"),
        (vec!["sweep", "--grid", "colour=1,2", "--out", "s"], "unknown key 'colour'"),
        (vec!["sweep", "--jobs", "0", "--out", "s"], "--jobs 0"),
        (vec!["sweep", "--time", "01:00:00", "--out", "s"], "need --backend slurm"),
        (
            vec!["sweep", "--backend", "slurm", "--time", "2h", "--out", "s"],
            "--time '2h' is not a Slurm time",
        ),
        (
            vec!["sweep", "--backend", "slurm", "--resubmit-failed", "--out", "s"],
            "s is not a sweep directory",
        ),
        (vec!["sweep", "--methods", "dqn"], "--out DIR is needed"),
        (vec!["sweep", "status", "s"], "s is not a sweep directory"),
    ] {
        let output = pigoal(&args, dir.path());
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{args:?}: {stderr}");
        assert_eq!(stderr.trim_end().lines().count(), 1, "{args:?}: {stderr}");
        assert!(stderr.contains(expected), "{args:?}: '{stderr}' lacks '{expected}'");
        assert!(!dir.path().join("s").exists(), "{args:?} wrote the sweep directory");
    }
}
