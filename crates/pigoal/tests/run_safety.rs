//! Runs that cannot be corrupted, tried as a careless or unlucky user would: one writer per run
//! directory, damaged checkpoints and result files, sweeps run again with other flags, failed
//! starts, signals, and a run killed at random moments many times.

use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

mod common;

use common::{metrics_without_sps, pigoal, short_dqn_run, spawn};

/// The short run of [`short_dqn_run`], with a checkpoint every 800 steps.
fn train_args(out: &str, steps: &str) -> Vec<String> {
    short_dqn_run(out, steps, "800")
}

fn run(args: &[String], dir: &Path) -> Output {
    pigoal(&args.iter().map(String::as_str).collect::<Vec<_>>(), dir)
}

fn with(args: &[String], more: &[&str]) -> Vec<String> {
    [args, &more.iter().map(|s| s.to_string()).collect::<Vec<_>>()].concat()
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// A refusal: status 2, one line, containing `expected`.
fn assert_refused(output: &Output, expected: &str) {
    assert_refused_with(output, 2, expected);
}

/// A refusal with exit status `code`, in one line containing `expected`.
fn assert_refused_with(output: &Output, code: i32, expected: &str) {
    let stderr = stderr(output);
    assert_eq!(output.status.code(), Some(code), "{stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(stderr.contains(expected), "'{stderr}' lacks '{expected}'");
}

/// Kills `child` with SIGKILL once `path` exists.
fn kill_once_written(mut child: Child, path: &Path) {
    wait_for(path);
    child.kill().unwrap();
    child.wait().unwrap();
}

fn wait_for(path: &Path) {
    let started = Instant::now();
    while !path.exists() {
        assert!(started.elapsed().as_secs() < 300, "{} did not appear within 5 minutes", path.display());
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn a_second_writer_is_refused_naming_the_holder_and_a_sweep_refuses_duplicates() {
    let dir = tempfile::tempdir().unwrap();
    let args = train_args("run", "40000");
    let mut first = spawn(&args, dir.path());
    wait_for(&dir.path().join("run/metrics.csv"));
    let second = run(&with(&args, &["--resume"]), dir.path());
    assert_refused(&second, &format!("run is being written by pigoal pid {} on ", first.id()));
    let fresh = run(&args, dir.path());
    assert_refused(&fresh, "is being written by pigoal pid");
    first.kill().unwrap();
    first.wait().unwrap();
    // The kernel dropped the killed process's lock: the next writer gets past it at once (and
    // is refused for its other --steps only).
    let mut other = train_args("run", "800");
    other.push("--resume".into());
    assert_refused(&run(&other, dir.path()), "belongs to a different config: its steps = 40000, not 800");

    let sweep = pigoal(&["sweep", "--seeds", "1,1", "--steps", "400", "--out", "sweep"], dir.path());
    assert_refused(&sweep, "--seeds '1,1' names seed 1 twice");
    let twice = pigoal(&["sweep", "--methods", "dqn,dqn", "--steps", "400", "--out", "sweep"], dir.path());
    assert_refused(&twice, "is in this sweep twice");
    assert!(!dir.path().join("sweep").exists(), "a refused sweep writes nothing");
}

#[test]
fn a_damaged_newest_checkpoint_gives_way_to_the_older_and_the_run_ends_as_if_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let whole = run(&train_args("whole", "2400"), dir.path());
    assert!(whole.status.success(), "{}", stderr(&whole));
    // A run stopped after its checkpoint at 1600, whose newest checkpoint then had a bit flipped.
    let args = train_args("damaged", "2400");
    let newest = dir.path().join("damaged/checkpoints/step-000000001600.safetensors");
    kill_once_written(spawn(&args, dir.path()), &newest);
    let mut bytes = std::fs::read(&newest).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0x10;
    std::fs::write(&newest, &bytes).unwrap();

    let resumed = run(&with(&args, &["--resume"]), dir.path());
    let said = stderr(&resumed);
    assert!(resumed.status.success(), "{said}");
    assert!(said.contains("does not match its checksum: the file is damaged"), "{said}");
    assert!(said.contains("resuming from the older") && said.contains("step-000000000800"), "{said}");
    assert_eq!(
        metrics_without_sps(&dir.path().join("whole")),
        metrics_without_sps(&dir.path().join("damaged"))
    );
    let evaluations =
        |run: &str| std::fs::read_to_string(dir.path().join(run).join("evaluations.jsonl")).unwrap();
    assert_eq!(evaluations("whole"), evaluations("damaged"));
}

#[test]
fn resume_checks_the_result_files_repairs_a_cut_off_row_and_refuses_missing_ones() {
    let dir = tempfile::tempdir().unwrap();
    let whole = run(&train_args("whole", "1600"), dir.path());
    assert!(whole.status.success(), "{}", stderr(&whole));
    // Stopped after the checkpoint at 800, in the middle of writing a later row.
    let args = train_args("run", "1600");
    kill_once_written(
        spawn(&args, dir.path()),
        &dir.path().join("run/checkpoints/step-000000000800.safetensors"),
    );
    let run_dir = dir.path().join("run");
    let metrics = std::fs::read_to_string(run_dir.join("metrics.csv")).unwrap();
    let rows: Vec<&str> = metrics.lines().take(3).collect(); // the header, 400 and 800
    let evaluations = std::fs::read_to_string(run_dir.join("evaluations.jsonl")).unwrap();

    // A deleted evaluations file, then a missing earlier row: refused, nothing changed.
    std::fs::remove_file(run_dir.join("evaluations.jsonl")).unwrap();
    // Status 3: a run that cannot be resumed as it is.
    assert_refused_with(
        &run(&with(&args, &["--resume"]), dir.path()),
        3,
        "evaluations.jsonl does not hold the evaluations",
    );
    std::fs::write(run_dir.join("evaluations.jsonl"), &evaluations).unwrap();
    let without_400 = format!("{}\n{}\n", rows[0], rows[2]);
    std::fs::write(run_dir.join("metrics.csv"), &without_400).unwrap();
    let refused = run(&with(&args, &["--resume"]), dir.path());
    assert_refused_with(
        &refused,
        3,
        "metrics.csv does not hold the rows of the run up to its checkpoint at step 800",
    );
    assert_eq!(std::fs::read_to_string(run_dir.join("metrics.csv")).unwrap(), without_400);

    std::fs::write(run_dir.join("metrics.csv"), &metrics).unwrap();

    // An evaluation that disagrees with itself (more successes than episodes): refused.
    let first = evaluations.lines().next().unwrap();
    let mut record: serde_json::Value = serde_json::from_str(first).unwrap();
    record["successes"] = serde_json::json!(999);
    std::fs::write(run_dir.join("evaluations.jsonl"), evaluations.replacen(first, &record.to_string(), 1))
        .unwrap();
    assert_refused_with(
        &run(&with(&args, &["--resume"]), dir.path()),
        3,
        "evaluations.jsonl line 1 is damaged",
    );
    std::fs::write(run_dir.join("evaluations.jsonl"), &evaluations).unwrap();

    // The rows up to the checkpoint and a row cut off mid-write: repaired, and the run ends
    // as if nothing had happened.
    let cut_off = format!("{}\n{}\n{}\n12", rows[0], rows[1], rows[2]);
    std::fs::write(run_dir.join("metrics.csv"), cut_off).unwrap();
    let resumed = run(&with(&args, &["--resume"]), dir.path());
    assert!(resumed.status.success(), "{}", stderr(&resumed));
    assert_eq!(metrics_without_sps(&dir.path().join("whole")), metrics_without_sps(&run_dir));

    // So is a row cut mid-number where what is left still parses (`0.` of `0.007902`): its
    // newline was never written.
    let args = train_args("cut", "1600");
    kill_once_written(
        spawn(&args, dir.path()),
        &dir.path().join("cut/checkpoints/step-000000000800.safetensors"),
    );
    let later = std::fs::read_to_string(dir.path().join("whole/metrics.csv")).unwrap();
    let row_1200 = later.lines().nth(3).unwrap();
    let mid_number = &row_1200[..row_1200.len() - 7];
    assert_eq!(mid_number.split(',').count(), rows[0].split(',').count(), "the cut row keeps every cell");
    let cut_dir = dir.path().join("cut");
    std::fs::write(
        cut_dir.join("metrics.csv"),
        format!("{}\n{}\n{}\n{mid_number}", rows[0], rows[1], rows[2]),
    )
    .unwrap();
    let resumed = run(&with(&args, &["--resume"]), dir.path());
    assert!(resumed.status.success(), "{}", stderr(&resumed));
    assert_eq!(metrics_without_sps(&dir.path().join("whole")), metrics_without_sps(&cut_dir));
}

#[test]
fn a_sweep_run_again_with_other_flags_is_refused_naming_the_difference() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = |more: &[&str]| {
        let base = ["sweep", "--methods", "dqn", "--seeds", "0", "--steps", "400", "--out", "sweep"];
        let fixed = ["--set", "learning_starts=200", "--set", "eval_episodes=8", "--set", "max_steps=12"];
        pigoal(&[&base[..], &fixed, more].concat(), dir.path())
    };
    let first = sweep(&[]);
    assert!(first.status.success(), "{}", stderr(&first));
    let longer = pigoal(
        &[
            "sweep",
            "--methods",
            "dqn",
            "--seeds",
            "0",
            "--steps",
            "800",
            "--out",
            "sweep",
            "--set",
            "learning_starts=200",
            "--set",
            "eval_episodes=8",
            "--set",
            "max_steps=12",
        ],
        dir.path(),
    );
    assert_refused(
        &longer,
        "holds this sweep with other settings: run object-manipulation-tiny-dqn-s0's steps = 400, not 800",
    );
    let faster = sweep(&["--set", "learning_rate=0.002"]);
    assert_refused(&faster, "agent.learning_rate = 0.0003, not 0.002");
    let again = sweep(&[]);
    assert!(String::from_utf8_lossy(&again.stdout).contains("1 finished already, 0 to run"));
}

#[test]
fn a_failed_start_leaves_nothing_and_its_corrected_retry_runs() {
    let dir = tempfile::tempdir().unwrap();
    let args =
        ["train", "--steps", "400", "--out", "run", "--set", "eval_episodes=8", "--set", "max_steps=12"];
    let bad = pigoal(
        &[&args[..], &["--pretrain-psi", "missing.safetensors", "--pretrain-steps", "5"]].concat(),
        dir.path(),
    );
    assert_refused(&bad, "missing.safetensors");
    assert!(!dir.path().join("run").exists(), "a failed start leaves no run directory");
    let good = pigoal(&args, dir.path());
    assert!(good.status.success(), "{}", stderr(&good));
}

#[test]
fn sigterm_and_sigint_checkpoint_the_run_and_it_resumes_to_the_uninterrupted_metrics() {
    let dir = tempfile::tempdir().unwrap();
    let whole = run(&train_args("whole", "3200"), dir.path());
    assert!(whole.status.success(), "{}", stderr(&whole));
    for (signal, code, name) in [(libc::SIGTERM, 143, "SIGTERM"), (libc::SIGINT, 130, "SIGINT")] {
        let out = format!("stopped-{name}");
        let args = train_args(&out, "3200");
        let child = Command::new(env!("CARGO_BIN_EXE_pigoal"))
            .args(&args)
            .current_dir(dir.path())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Between checkpoints: after the first row, before the checkpoint at 800.
        let metrics = dir.path().join(&out).join("metrics.csv");
        let started = Instant::now();
        while std::fs::read_to_string(&metrics).map_or(0, |m| m.lines().count()) < 2 {
            assert!(started.elapsed().as_secs() < 300, "no first row within 5 minutes");
            std::thread::sleep(Duration::from_millis(5));
        }
        // SAFETY: sending a signal to our own child, which is still running or a zombie.
        unsafe { libc::kill(child.id() as i32, signal) };
        let output = child.wait_with_output().unwrap();
        let said = stderr(&output);
        assert_eq!(output.status.code(), Some(code), "{said}");
        assert!(said.contains(&format!("by {name}")), "{said}");
        let status = std::fs::read_to_string(dir.path().join(&out).join("status.json")).unwrap();
        assert!(status.contains("\"interrupted\"") && status.contains("interrupted at step"), "{status}");
        let resumed = run(&with(&args, &["--resume"]), dir.path());
        assert!(resumed.status.success(), "{}", stderr(&resumed));
        assert_eq!(
            metrics_without_sps(&dir.path().join("whole")),
            metrics_without_sps(&dir.path().join(&out))
        );
    }
}

/// A world that takes seconds to build (Object Search's paper apartment at 160×160) ends on
/// SIGTERM at once, having written nothing a later run would stumble on.
#[test]
fn sigterm_while_the_world_is_built_ends_the_run_at_once_and_leaves_nothing_in_the_way() {
    use std::os::unix::process::ExitStatusExt;
    let dir = tempfile::tempdir().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_pigoal"))
        .args(["train", "--env", "object-search", "--preset", "paper", "--steps", "8", "--out", "run"])
        .args(["--set", "image_height=160", "--set", "image_width=160"])
        .current_dir(dir.path())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(800));
    assert!(child.try_wait().unwrap().is_none(), "the world was built before the signal");
    let signalled = Instant::now();
    // SAFETY: sending a signal to our own child, which is still running or a zombie.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let status = child.wait().unwrap();
    assert!(signalled.elapsed() < Duration::from_secs(3), "it took {:?} to stop", signalled.elapsed());
    assert!(status.signal() == Some(libc::SIGTERM) || status.code() == Some(143), "{status:?}");
    let left: Vec<_> = std::fs::read_dir(dir.path().join("run"))
        .map(|entries| entries.map(|e| e.unwrap().file_name().into_string().unwrap()).collect())
        .unwrap_or_default();
    assert!(left.iter().all(|name| name == "lock"), "{left:?}");
    let again = run(&train_args("run", "160"), dir.path());
    assert!(again.status.success(), "{}", stderr(&again));
}

#[test]
fn sigterm_to_a_sweep_reaches_its_runs_and_the_sweep_resumes_to_the_uninterrupted_metrics() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = |out: &str| -> Vec<String> {
        let mut args: Vec<String> = [
            "sweep",
            "--envs",
            "object-manipulation",
            "--methods",
            "dqn",
            "--seeds",
            "0..2",
            "--steps",
            "3200",
            "--jobs",
            "2",
            "--out",
            out,
            "--set",
            "log_interval=400",
            "--set",
            "eval_interval=800",
            "--set",
            "eval_episodes=8",
            "--set",
            "checkpoint_interval=800",
            "--set",
            "learning_starts=200",
        ]
        .map(str::to_string)
        .to_vec();
        for pair in common::SMALL_OM.chunks(2) {
            args.extend(["--set".to_string(), pair[1].to_string()]);
        }
        args
    };
    let whole = run(&sweep("whole"), dir.path());
    assert!(whole.status.success(), "{}", stderr(&whole));
    let runs = ["object-manipulation-tiny-dqn-s0", "object-manipulation-tiny-dqn-s1"];
    let child = Command::new(env!("CARGO_BIN_EXE_pigoal"))
        .args(sweep("stopped"))
        .current_dir(dir.path())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Both runs going, past their first row.
    let started = Instant::now();
    for run in runs {
        let metrics = dir.path().join("stopped/runs").join(run).join("metrics.csv");
        while std::fs::read_to_string(&metrics).map_or(0, |m| m.lines().count()) < 2 {
            assert!(started.elapsed().as_secs() < 300, "no first row of {run} within 5 minutes");
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    // SAFETY: sending a signal to our own child, which is still running or a zombie.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let output = child.wait_with_output().unwrap();
    let said = stderr(&output);
    assert_eq!(output.status.code(), Some(143), "{said}");
    assert!(said.contains("stopped by SIGTERM: 2 running runs checkpointed and interrupted"), "{said}");
    for run in runs {
        let status =
            std::fs::read_to_string(dir.path().join("stopped/runs").join(run).join("status.json")).unwrap();
        assert!(status.contains("\"interrupted\""), "{run} was told and stopped: {status}");
    }
    let resumed = run(&sweep("stopped"), dir.path());
    assert!(resumed.status.success(), "{}", stderr(&resumed));
    for run in runs {
        assert_eq!(
            metrics_without_sps(&dir.path().join("whole/runs").join(run)),
            metrics_without_sps(&dir.path().join("stopped/runs").join(run)),
            "{run}"
        );
    }
}

#[test]
fn a_run_killed_at_random_moments_many_times_ends_with_the_uninterrupted_metrics() {
    let dir = tempfile::tempdir().unwrap();
    let steps = "3200";
    let whole = run(&train_args("whole", steps), dir.path());
    assert!(whole.status.success(), "{}", stderr(&whole));
    // A checkpoint at every row, so that kills land inside checkpoint writes too.
    let mut args = short_dqn_run("killed", steps, "400");
    args.push("--resume".into());
    let mut state = 0x9E37_79B9_u64;
    let mut kills = 0;
    for _ in 0..40 {
        let mut child = spawn(&args, dir.path());
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let wait = Duration::from_millis(50 + (state >> 33) % 900);
        let started = Instant::now();
        while started.elapsed() < wait && child.try_wait().unwrap().is_none() {
            std::thread::sleep(Duration::from_millis(2));
        }
        if child.try_wait().unwrap().is_some_and(|s| s.success()) {
            break;
        }
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        kills += 1;
    }
    let last = run(&args, dir.path());
    assert!(last.status.success(), "{}", stderr(&last));
    assert!(kills >= 3, "the run was killed {kills} times only");
    assert_eq!(
        metrics_without_sps(&dir.path().join("whole")),
        metrics_without_sps(&dir.path().join("killed"))
    );
    let evaluations =
        |run: &str| std::fs::read_to_string(dir.path().join(run).join("evaluations.jsonl")).unwrap();
    assert_eq!(evaluations("whole"), evaluations("killed"));
}

#[test]
fn values_that_cannot_work_are_refused_at_parse_time_naming_the_range() {
    let dir = tempfile::tempdir().unwrap();
    for (args, expected) in [
        (
            vec!["train", "--set", "learning_rate=inf"],
            "learning_rate = inf cannot work: accepted more than 0, up to 1",
        ),
        (vec!["train", "--set", "learning_rate=1e30"], "learning_rate = 1e30 cannot work"),
        (vec!["train", "--set", "max_grad_norm=inf"], "max_grad_norm = inf cannot work"),
        (
            vec!["train", "--set", "adam_epsilon=1e-45"],
            "adam_epsilon = 1.401298464324817e-45 cannot work: accepted 1e-12 to 1",
        ),
        (vec!["train", "--set", "augment_shift=1000"], "augment_shift = 1000 cannot work: accepted 0 to 64"),
        (vec!["train", "--set", "augment_amplitude=[1.4,0.6]"], "augment_amplitude = [1.4, 0.6] cannot work"),
        (vec!["train", "--set", "gamma=1.5"], "gamma = 1.5 cannot work: accepted 0 to 1"),
        (vec!["train", "--steps", "1"], "steps = 1 is not a multiple of agent.num_envs = 8"),
        (
            vec!["train", "--eval-episodes", "99999999999"],
            "eval_episodes = 99999999999 is too large (accepted 1 to 100000)",
        ),
        (
            vec!["train", "--seed", "18446744073709551615"],
            "seed = 18446744073709551615 is too large: config.toml holds it as a TOML integer (accepted 0 to 9223372036854775807)",
        ),
        (vec!["eval", "--run", "r", "--episodes", "99999999999"], "99999999999 is not in 1..=100000"),
        (
            vec![
                "collect",
                "--env",
                "object-manipulation",
                "--preset",
                "tiny",
                "--episodes",
                "99999999999",
                "--out",
                "d.safetensors",
            ],
            "--episodes 99999999999 may record up to",
        ),
        (
            vec!["train", "--set", "latent_dim=100000000"],
            "latent_dim = 100000000 cannot work: accepted 1 to 4096",
        ),
        (
            vec!["sweep", "--seeds", "0..100000000", "--dry-run", "--out", "s"],
            "names 100000000 seeds (accepted: at most 10000)",
        ),
        (vec!["viz", "goals", "--run", "r", "--samples", "100000000"], "100000000"),
        (vec!["sweep", "status"], "missing <DIR>"),
        (vec!["train", "--out", "/dev/null", "--steps", "16"], "/dev/null is not a directory"),
        (
            vec!["train", "--set", "replay_capacity=90000000", "--steps", "100000000"],
            "agent.replay_capacity = 90000000 needs about",
        ),
    ] {
        let output = pigoal(&args, dir.path());
        assert_refused(&output, expected);
    }
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "refusals write nothing");
}
