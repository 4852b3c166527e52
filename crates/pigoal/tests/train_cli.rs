//! `pigoal train`, run as a user runs it: a short run writes its config and metrics.

use std::process::Command;

fn pigoal(args: &[&str], dir: &std::path::Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_pigoal")).args(args).current_dir(dir).output().expect("pigoal runs")
}

#[test]
fn a_short_run_writes_its_resolved_config_and_one_metrics_row_per_interval() {
    let dir = tempfile::tempdir().unwrap();
    let args = [
        "train",
        "--method",
        "dqn",
        "--preset",
        "tiny",
        "--steps",
        "400",
        "--log-interval",
        "200",
        "--eval-interval",
        "400",
        "--eval-episodes",
        "8",
        "--out",
        "run",
        "--set",
        "learning_starts=200",
        "--set",
        "beta=0.1",
        "--set",
        "max_steps=12",
    ];
    let output = pigoal(&args, dir.path());
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let metrics = std::fs::read_to_string(dir.path().join("run/metrics.csv")).unwrap();
    let lines: Vec<&str> = metrics.lines().collect();
    assert_eq!(
        lines[0],
        "env_steps,episodes,train_success_rate,eval_success_rate,epsilon,q_mean,sps,losses/td"
    );
    assert_eq!(lines.len(), 3, "{metrics}");
    assert!(lines[1].starts_with("200,") && lines[2].starts_with("400,"), "{metrics}");
    let eval = lines[2].split(',').nth(3).unwrap();
    assert!(!eval.is_empty(), "the last row carries an evaluation: {metrics}");
    let config = std::fs::read_to_string(dir.path().join("run/config.toml")).unwrap();
    for line in ["method = \"dqn\"", "beta = 0.1", "max_steps = 12", "env = \"object-manipulation\""] {
        assert!(config.contains(line), "config.toml lacks '{line}':\n{config}");
    }

    // A second run into the same directory would overwrite the metrics: it is refused.
    let again = pigoal(&args, dir.path());
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("exists"));
    assert_eq!(std::fs::read_to_string(dir.path().join("run/metrics.csv")).unwrap(), metrics);
}

#[test]
fn bad_train_input_gets_one_line_and_status_2() {
    let dir = tempfile::tempdir().unwrap();
    for (args, expected) in [
        (vec!["train", "--method", "sac"], "unknown method 'sac' (accepted: pi-goal, dqn, vae"),
        (vec!["train", "--set", "gamma=2"], "gamma = 2"),
        (vec!["train", "--set", "colour=1"], "unknown key 'colour'"),
        (vec!["train", "--steps", "0"], "--steps 0"),
        (vec!["train", "--device", "tpu"], "accepted: flex"),
    ] {
        let output = pigoal(&args, dir.path());
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{args:?}: {stderr}");
        assert_eq!(stderr.trim_end().lines().count(), 1, "{args:?}: {stderr}");
        assert!(stderr.contains(expected), "{args:?}: '{stderr}' lacks '{expected}'");
    }
}

/// With `--features libtorch`: the same agent trains on burn's LibTorch backend, and a run is
/// still a function of its seed.
#[cfg(feature = "libtorch")]
#[test]
fn the_libtorch_backend_trains_the_same_agent_reproducibly() {
    let dir = tempfile::tempdir().unwrap();
    let run = |out: &str| {
        let args = [
            "train",
            "--device",
            "libtorch",
            "--method",
            "pi-goal",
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
        let output = pigoal(&args, dir.path());
        assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
        let metrics = std::fs::read_to_string(dir.path().join(out).join("metrics.csv")).unwrap();
        // Every column but SPS (the 7th).
        metrics
            .lines()
            .map(|line| {
                let columns: Vec<&str> = line.split(',').collect();
                [&columns[..6], &columns[7..]].concat().join(",")
            })
            .collect::<Vec<_>>()
    };
    let (a, b) = (run("a"), run("b"));
    assert_eq!(a.len(), 3, "{a:?}");
    let losses: Vec<f64> = a[2].split(',').skip(6).map(|v| v.parse().unwrap()).collect();
    assert!(losses.iter().all(|l| l.is_finite()), "{a:?}");
    assert_eq!(a, b, "two libtorch runs with the same seed differ");
}
