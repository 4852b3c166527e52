//! `pigoal sweep --backend slurm` against a real Slurm cluster: the one-node cluster of
//! `scripts/slurm-local-cluster.sh`, which `.ci/run` starts around these tests.
//!
//! Where no cluster answers, the tests that need one say so and pass, so `cargo test` passes on
//! a laptop; with `PIGOAL_REQUIRE_SLURM` set (as in CI) they fail instead.

use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn pigoal(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pigoal")).args(args).current_dir(dir).output().expect("pigoal runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// Whether a Slurm controller answers here; if not, a test that needs one skips (or fails,
/// where CI requires the cluster).
fn cluster_answers(test: &str) -> bool {
    let answers = Command::new("sinfo")
        .args(["-h", "-o", "%T"])
        .output()
        .is_ok_and(|o| o.status.success() && !o.stdout.is_empty());
    if !answers {
        assert!(
            std::env::var_os("PIGOAL_REQUIRE_SLURM").is_none(),
            "{test}: PIGOAL_REQUIRE_SLURM is set, but no Slurm controller answers sinfo"
        );
        eprintln!(
            "skipping {test}: no Slurm controller answers (bash scripts/slurm-local-cluster.sh cargo test … starts one)"
        );
    }
    answers
}

fn sweep_args<'a>(out: &'a str, seeds: &'a str, steps: &'a str) -> Vec<&'a str> {
    vec![
        "sweep",
        "--backend",
        "slurm",
        "--envs",
        "object-manipulation",
        "--presets",
        "tiny",
        "--methods",
        "dqn",
        "--seeds",
        seeds,
        "--steps",
        steps,
        "--set",
        "log_interval=100",
        "--set",
        "eval_interval=100",
        "--set",
        "eval_episodes=8",
        "--set",
        "checkpoint_interval=200",
        "--set",
        "learning_starts=100",
        "--cpus-per-task",
        "1",
        "--out",
        out,
    ]
}

/// The job id: the last line `pigoal sweep --backend slurm` prints.
fn submitted(output: &Output) -> String {
    let stdout = text(&output.stdout);
    assert_eq!(output.status.code(), Some(0), "{stdout}{}", text(&output.stderr));
    let job = stdout.lines().last().unwrap_or_default().trim().to_string();
    assert!(!job.is_empty() && job.chars().all(|c| c.is_ascii_digit()), "no job id: {stdout}");
    job
}

fn slurm(command: &str, args: &[&str]) -> String {
    let output = Command::new(command).args(args).output().expect("the Slurm command runs");
    assert!(output.status.success(), "{command} {args:?}: {}", text(&output.stderr));
    text(&output.stdout)
}

/// `pigoal sweep status` once Slurm runs none of the job's tasks any more.
fn status_after(job: &str, dir: &Path, sweep: &str) -> String {
    let start = Instant::now();
    while !slurm("squeue", &["-h", "-r", "-t", "PD,R,CG,CF,S", "-j", job]).trim().is_empty() {
        assert!(start.elapsed() < Duration::from_secs(300), "job {job} still runs after 300 s");
        std::thread::sleep(Duration::from_millis(500));
    }
    let output = pigoal(&["sweep", "status", sweep], dir);
    assert_eq!(output.status.code(), Some(0), "{}", text(&output.stderr));
    text(&output.stdout)
}

fn line_of<'a>(table: &'a str, run: &str) -> &'a str {
    table.lines().find(|l| l.contains(run)).unwrap_or_else(|| panic!("{run} not in\n{table}"))
}

#[test]
fn a_sweep_runs_as_a_job_array_and_a_failed_task_is_resubmitted_alone() {
    if !cluster_answers("a_sweep_runs_as_a_job_array_and_a_failed_task_is_resubmitted_alone") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // Held, so that one run's config can be broken before any task starts.
    let args =
        [sweep_args("array", "0..4", "304"), vec!["--max-parallel", "4", "--sbatch-arg=--hold"]].concat();
    let job = submitted(&pigoal(&args, dir.path()));
    let script = std::fs::read_to_string(dir.path().join("array/sweep.sbatch")).unwrap();
    assert!(script.contains("#SBATCH --array=0-3%4\n") && script.contains("#SBATCH --hold\n"), "{script}");
    let queued = pigoal(&["sweep", "status", "array"], dir.path());
    assert!(text(&queued.stdout).contains("4 runs: 4 queued"), "{}", text(&queued.stdout));

    let broken = dir.path().join("array/runs/object-manipulation-tiny-dqn-s2/config.toml");
    let config = std::fs::read_to_string(&broken).unwrap();
    std::fs::write(&broken, config.replace("steps = 304", "steps = \"many\"")).unwrap();
    slurm("scontrol", &["release", &job]);
    let table = status_after(&job, dir.path(), "array");
    assert!(table.contains("4 runs: 3 finished, 1 failed"), "{table}");
    let failed = line_of(&table, "dqn-s2");
    assert!(failed.contains("exit 2") && failed.contains("Slurm: FAILED"), "{failed}");

    std::fs::write(&broken, config).unwrap();
    let again = pigoal(&["sweep", "--backend", "slurm", "--out", "array", "--resubmit-failed"], dir.path());
    assert!(text(&again.stdout).contains(": 1 of 4 runs (array 2)"), "{}", text(&again.stdout));
    let retry = submitted(&again);
    assert_eq!(
        slurm("squeue", &["-h", "-r", "-j", &retry, "-o", "%K"]).trim(),
        "2",
        "only run 2 is resubmitted"
    );
    slurm("scontrol", &["release", &retry]);
    let table = status_after(&retry, dir.path(), "array");
    assert!(table.contains("4 runs: 4 finished"), "{table}");
    let jobs = std::fs::read_to_string(dir.path().join("array/slurm/jobs.tsv")).unwrap();
    assert_eq!(jobs.lines().count(), 3, "both submissions are recorded: {jobs}");

    let nothing = pigoal(&["sweep", "--backend", "slurm", "--out", "array", "--resubmit-failed"], dir.path());
    assert!(text(&nothing.stdout).contains("nothing to submit"), "{}", text(&nothing.stdout));
    let report = pigoal(&["report", "array"], dir.path());
    assert_eq!(report.status.code(), Some(0), "{}", text(&report.stderr));
    let table = std::fs::read_to_string(dir.path().join("array/report/report.md")).unwrap();
    assert!(table.contains("| object-manipulation / tiny |"), "{table}");
}

#[test]
fn a_task_cancelled_mid_run_resumes_from_its_checkpoint_when_resubmitted() {
    if !cluster_answers("a_task_cancelled_mid_run_resumes_from_its_checkpoint_when_resubmitted") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let job = submitted(&pigoal(&sweep_args("killed", "0", "3000"), dir.path()));
    let run = dir.path().join("killed/runs/object-manipulation-tiny-dqn-s0");
    let start = Instant::now();
    // A whole checkpoint, not the `.partial` file of one being written.
    let written = |entry: std::io::Result<std::fs::DirEntry>| {
        entry.is_ok_and(|e| e.file_name().to_string_lossy().ends_with(".safetensors"))
    };
    while !run.join("checkpoints").read_dir().is_ok_and(|mut d| d.any(written)) {
        assert!(start.elapsed() < Duration::from_secs(240), "no checkpoint after 240 s");
        std::thread::sleep(Duration::from_millis(200));
    }
    slurm("scancel", &[&job]);
    let table = status_after(&job, dir.path(), "killed");
    let stopped = line_of(&table, "dqn-s0");
    // Slurm's SIGTERM: the run wrote a checkpoint and said so before it ended.
    assert!(stopped.contains(" interrupted ") && stopped.contains("interrupted at step"), "{table}");
    assert!(stopped.contains("by SIGTERM; it resumes from its checkpoint"), "{stopped}");
    assert!(stopped.contains("Slurm: CANCELLED"), "{stopped}");

    let retry = submitted(&pigoal(
        &["sweep", "--backend", "slurm", "--out", "killed", "--resubmit-failed"],
        dir.path(),
    ));
    let table = status_after(&retry, dir.path(), "killed");
    assert!(table.contains("1 runs: 1 finished"), "{table}");
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    let resumed =
        log.split(", resumed at step ").nth(1).map(|rest| rest.split(';').next().unwrap().to_string());
    let resumed: usize =
        resumed.unwrap_or_else(|| panic!("the retry did not resume: {log}")).parse().unwrap();
    assert!(resumed >= 200, "resumed at step {resumed}");
    // The metrics go on from the checkpoint: every step once, in order, up to the end.
    let metrics = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    let steps: Vec<usize> =
        metrics.lines().skip(1).map(|l| l.split(',').next().unwrap().parse().unwrap()).collect();
    assert!(steps.windows(2).all(|w| w[0] < w[1]), "{steps:?}");
    assert!(*steps.last().unwrap() >= 3000, "{steps:?}");
}

#[test]
fn slurm_refusals_quote_slurm_and_keep_the_sweep_directory() {
    let dir = tempfile::tempdir().unwrap();
    // No sbatch on PATH: the sweep is written, and the error says how to go on.
    let no_path = Command::new(env!("CARGO_BIN_EXE_pigoal"))
        .args(sweep_args("nosbatch", "0..2", "200"))
        .current_dir(dir.path())
        .env("PATH", dir.path().join("empty"))
        .output()
        .unwrap();
    let stderr = text(&no_path.stderr);
    assert_eq!(no_path.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("sbatch was not found on PATH"), "{stderr}");
    for kept in ["manifest.tsv", "sweep.sbatch", "runs/object-manipulation-tiny-dqn-s1/config.toml"] {
        assert!(dir.path().join("nosbatch").join(kept).exists(), "{kept} is gone");
    }
    assert!(!dir.path().join("nosbatch/slurm/jobs.tsv").exists());

    if Command::new("sbatch").arg("--version").output().is_err() {
        assert!(
            std::env::var_os("PIGOAL_REQUIRE_SLURM").is_none(),
            "PIGOAL_REQUIRE_SLURM is set, but sbatch is missing"
        );
        eprintln!(
            "skipping the rest of slurm_refusals_quote_slurm_and_keep_the_sweep_directory: no sbatch here"
        );
        return;
    }
    // A controller that does not answer.
    let conf = dir.path().join("unreachable.conf");
    std::fs::write(
        &conf,
        "ClusterName=none\nSlurmctldHost=localhost\nSlurmctldPort=6999\nAuthType=auth/none\n\
         CredType=cred/none\nNodeName=localhost CPUs=1 State=UNKNOWN\nPartitionName=debug Nodes=ALL Default=YES\n",
    )
    .unwrap();
    let unreachable = Command::new(env!("CARGO_BIN_EXE_pigoal"))
        .args(sweep_args("nosbatch", "0..2", "200"))
        .current_dir(dir.path())
        .env("SLURM_CONF", &conf)
        .output()
        .unwrap();
    let stderr = text(&unreachable.stderr);
    assert_eq!(unreachable.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(
            "sbatch said: sbatch: error: Batch job submission failed: Unable to contact slurm controller"
        ),
        "{stderr}"
    );
    assert!(dir.path().join("nosbatch/manifest.tsv").exists());

    if !cluster_answers("slurm_refusals_quote_slurm_and_keep_the_sweep_directory (a rejected submission)") {
        return;
    }
    let rejected =
        pigoal(&[sweep_args("nosbatch", "0..2", "200"), vec!["--partition", "nosuch"]].concat(), dir.path());
    let stderr = text(&rejected.stderr);
    assert_eq!(rejected.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("Invalid partition name specified"), "{stderr}");
    assert!(dir.path().join("nosbatch/runs/object-manipulation-tiny-dqn-s0/config.toml").exists());
    assert!(!dir.path().join("nosbatch/slurm/jobs.tsv").exists());
}
