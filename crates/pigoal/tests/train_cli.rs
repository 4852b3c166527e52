//! `pigoal train`, run as a user runs it: a short run writes its run directory; a run killed
//! with SIGKILL and resumed writes the same metrics as one never interrupted.

use std::process::Command;

mod common;

use common::{metrics_without_sps, pigoal, short_dqn_run};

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
    let said = String::from_utf8_lossy(&output.stdout);
    assert!(said.contains(" env steps/s, ") && said.contains(" updates/s, action selection "), "{said}");
    let metrics = std::fs::read_to_string(dir.path().join("run/metrics.csv")).unwrap();
    let lines: Vec<&str> = metrics.lines().collect();
    assert_eq!(
        lines[0],
        "env_steps,episodes,train_success_rate,eval_success_rate,held_out_success_rate,epsilon,q_mean,sps,losses/td"
    );
    assert_eq!(lines.len(), 3, "{metrics}");
    assert!(lines[1].starts_with("200,") && lines[2].starts_with("400,"), "{metrics}");
    let eval = lines[2].split(',').nth(3).unwrap();
    assert!(!eval.is_empty(), "the last row carries an evaluation: {metrics}");
    let config = std::fs::read_to_string(dir.path().join("run/config.toml")).unwrap();
    for line in ["method = \"dqn\"", "beta = 0.1", "max_steps = 12", "env = \"object-manipulation\""] {
        assert!(config.contains(line), "config.toml lacks '{line}':\n{config}");
    }
    let run = dir.path().join("run");
    let status = std::fs::read_to_string(run.join("status.json")).unwrap();
    assert!(status.contains("\"state\": \"finished\""), "{status}");
    let provenance = std::fs::read_to_string(run.join("provenance.json")).unwrap();
    assert!(provenance.contains("\"git_commit\""), "{provenance}");
    // The machine it ran on: its logical cores at least, and the processor where Linux names it.
    assert!(provenance.contains("\"machine\": \"") && provenance.contains(" cores\""), "{provenance}");
    let evaluation = std::fs::read_to_string(run.join("evaluations.jsonl")).unwrap();
    assert!(evaluation.starts_with("{\"env_steps\":400,\"pool\":\"train\""), "{evaluation}");
    assert!(run.join("checkpoints/step-000000000400.safetensors").exists());

    // `pigoal eval` of the saved agent repeats the run's last evaluation (the same episodes).
    let output = pigoal(&["eval", "--run", "run", "--episodes", "8"], dir.path());
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let table = String::from_utf8_lossy(&output.stdout);
    assert!(table.contains("train goals: success") && table.contains("goal  label"), "{table}");
    let json = std::fs::read_to_string(run.join("eval-step-400.json")).unwrap();
    let report: serde_json::Value = serde_json::from_str(&json).unwrap();
    let successes = report["evaluations"][0]["successes"].as_u64().unwrap() as f64;
    assert_eq!(format!("{:.4}", successes / 8.0), eval, "{json}");
    assert_eq!(report["evaluations"][0]["per_goal"].as_array().unwrap().len(), 8);
    // ε-greedy evaluation: recorded in the JSON; out of range refused.
    let output = pigoal(
        &["eval", "--run", "run", "--episodes", "8", "--epsilon", "1", "--out", "random.json"],
        dir.path(),
    );
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let json = std::fs::read_to_string(dir.path().join("random.json")).unwrap();
    assert!(json.contains("\"epsilon\": 1.0"), "{json}");
    let output = pigoal(&["eval", "--run", "run", "--epsilon", "1.5"], dir.path());
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("--epsilon 1.5 cannot work (accepted 0 to 1)"));
    // A --checkpoint that is not there is a bad flag (2), not a run that cannot go on (3).
    let output = pigoal(&["eval", "--run", "run", "--checkpoint", "absent.safetensors"], dir.path());
    assert_eq!(output.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&output.stderr).contains("--checkpoint absent.safetensors: no such file")
    );
    // --seeds into a run directory would nest runs inside it: refused, nothing written.
    let before = std::fs::read_dir(&run).unwrap().count();
    let output = pigoal(&["train", "--seeds", "0,1", "--out", "run", "--steps", "16"], dir.path());
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("--out run is a run directory"));
    assert_eq!(std::fs::read_dir(&run).unwrap().count(), before);
    // `pigoal viz goals` draws the goal representations of the saved agent.
    let output = pigoal(&["viz", "goals", "--run", "run"], dir.path());
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let png = image::open(run.join("goals-step-400.png")).unwrap();
    assert_eq!((png.width(), png.height()), (760, 640));
    // DQN's losses never reach σ of φ(g): its means only, no samples of an untrained σ.
    assert!(String::from_utf8_lossy(&output.stdout).contains("means only: dqn does not train σ of φ(g)"));

    // A second run into the same directory would overwrite it: refused, nothing changed.
    let again = pigoal(&args, dir.path());
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("add --resume"));
    assert_eq!(std::fs::read_to_string(run.join("metrics.csv")).unwrap(), metrics);
    // Resuming with another configuration is refused, naming the key; a finished run stays.
    let other = [&args[..], &["--resume", "--set", "gamma=0.99"]].concat();
    let output = pigoal(&other, dir.path());
    assert_eq!(output.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("belongs to a different config: its agent.gamma = 0.9"), "{stderr}");
    let output = pigoal(&[&args[..], &["--resume"]].concat(), dir.path());
    assert!(output.status.success());
    assert_eq!(std::fs::read_to_string(run.join("metrics.csv")).unwrap(), metrics);
}

#[test]
fn a_run_killed_with_sigkill_and_resumed_writes_the_metrics_of_an_uninterrupted_run() {
    let dir = tempfile::tempdir().unwrap();
    let args = |out: &str| short_dqn_run(out, "3200", "800");
    let whole = pigoal(&args("whole").iter().map(String::as_str).collect::<Vec<_>>(), dir.path());
    assert!(whole.status.success(), "{}", String::from_utf8_lossy(&whole.stderr));

    let mut child = Command::new(env!("CARGO_BIN_EXE_pigoal"))
        .args(args("killed"))
        .current_dir(dir.path())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let checkpoints = dir.path().join("killed/checkpoints");
    let started = std::time::Instant::now();
    while !checkpoints.join("step-000000000800.safetensors").exists() {
        assert!(started.elapsed().as_secs() < 300, "no checkpoint within 5 minutes");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let status = std::fs::read_to_string(dir.path().join("killed/status.json")).unwrap();
    assert!(status.contains("\"running\""), "killed before the end: {status}");

    let mut resume = args("killed").to_vec();
    resume.push("--resume".into());
    let resumed = pigoal(&resume.iter().map(String::as_str).collect::<Vec<_>>(), dir.path());
    assert!(resumed.status.success(), "{}", String::from_utf8_lossy(&resumed.stderr));
    assert!(String::from_utf8_lossy(&resumed.stdout).contains("resumed at step"));
    let (a, b) =
        (metrics_without_sps(&dir.path().join("whole")), metrics_without_sps(&dir.path().join("killed")));
    assert_eq!(a.len(), 9, "{a:?}");
    assert_eq!(a, b);
}

#[test]
fn truncated_checkpoints_are_refused_on_resume_and_nothing_is_lost() {
    let dir = tempfile::tempdir().unwrap();
    let args = [
        "train",
        "--method",
        "dqn",
        "--steps",
        "400",
        "--log-interval",
        "200",
        "--checkpoint-interval",
        "200",
        "--eval-episodes",
        "8",
        "--out",
        "run",
        "--set",
        "learning_starts=100",
        "--set",
        "max_steps=12",
    ];
    assert!(pigoal(&args, dir.path()).status.success());
    let run = dir.path().join("run");
    // As if the run had been killed after its last checkpoint, and then both checkpoints kept
    // had been cut short.
    std::fs::write(run.join("status.json"), "{}").unwrap();
    let checkpoint = |step: &str| run.join(format!("checkpoints/step-000000000{step}.safetensors"));
    let bytes = std::fs::read(checkpoint("400")).unwrap();
    let older = std::fs::read(checkpoint("200")).unwrap();
    std::fs::write(checkpoint("400"), &bytes[..bytes.len() / 2]).unwrap();
    std::fs::write(checkpoint("200"), &older[..10]).unwrap();
    let metrics = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    let output = pigoal(&[&args[..], &["--resume"]].concat(), dir.path());
    let stderr = String::from_utf8_lossy(&output.stderr);
    // Status 3: a run that cannot be resumed as it is (docs/experiments.md, "Exit statuses").
    assert_eq!(output.status.code(), Some(3), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stderr.contains("no checkpoint of run can be resumed"), "{stderr}");
    assert!(stderr.contains("step-000000000400.safetensors: corrupt or truncated"), "{stderr}");
    assert!(stderr.contains("and the older one too"), "{stderr}");
    assert_eq!(std::fs::read_to_string(run.join("metrics.csv")).unwrap(), metrics);
    assert_eq!(std::fs::read(checkpoint("400")).unwrap().len(), bytes.len() / 2);

    // With the older one whole again, the run resumes from it and says why.
    std::fs::write(checkpoint("200"), &older).unwrap();
    let output = pigoal(&[&args[..], &["--resume"]].concat(), dir.path());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    assert!(
        stderr.contains("resuming from the older run/checkpoints/step-000000000200.safetensors"),
        "{stderr}"
    );
    assert_eq!(std::fs::read_to_string(run.join("metrics.csv")).unwrap().lines().count(), 3);

    // A checkpoint of another run's config in its place: refused as foreign, status 3.
    let other: Vec<&str> = args.iter().map(|&a| if a == "run" { "other" } else { a }).collect();
    let other_run = pigoal(&[&other[..], &["--set", "learning_rate=0.002"]].concat(), dir.path());
    assert!(other_run.status.success());
    std::fs::write(run.join("status.json"), "{}").unwrap();
    let foreign = dir.path().join("other/checkpoints/step-000000000400.safetensors");
    std::fs::copy(foreign, checkpoint("400")).unwrap();
    let output = pigoal(&[&args[..], &["--resume"]].concat(), dir.path());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(3), "{stderr}");
    assert!(
        stderr.contains("step-000000000400.safetensors belongs to a different config than run"),
        "{stderr}"
    );
}

#[test]
fn bad_train_input_gets_one_line_and_status_2() {
    let dir = tempfile::tempdir().unwrap();
    for (args, expected) in [
        (vec!["train", "--method", "sac"], "unknown method 'sac' (accepted: pi-goal, dqn, vae"),
        (vec!["train", "--set", "gamma=2"], "gamma = 2"),
        (vec!["train", "--set", "colour=1"], "unknown key 'colour'"),
        (vec!["train", "--steps", "0"], "steps = 0 cannot work"),
        (vec!["train", "--config", "missing.toml"], "cannot read config missing.toml"),
        (vec!["train", "--device", "tpu"], "accepted: flex"),
        (vec!["train", "--seeds", "3..3"], "--seeds '3..3' cannot be read (accepted: 0..10"),
        (vec!["train", "--seeds", "1,1"], "--seeds '1,1' names seed 1 twice"),
        (
            vec!["train", "--seeds", "1,x"],
            "--seeds '1,x' cannot be read (accepted: 0..10, 0..=9, 3, or 1,4,9)",
        ),
        (vec!["train", "--seeds", "1,2", "--seed", "3"], "cannot be used with"),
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
    let run = |out: &str| common::short_run_on("libtorch", "pi-goal", dir.path(), out);
    let (a, b) = (run("a"), run("b"));
    assert_eq!(a.len(), 3, "{a:?}");
    let losses: Vec<f64> = a[2].split(',').skip(7).map(|v| v.parse().unwrap()).collect();
    assert!(losses.iter().all(|l| l.is_finite()), "{a:?}");
    assert_eq!(a, b, "two libtorch runs with the same seed differ");
}

#[test]
fn psi_pretrained_on_collected_trajectories_is_recorded_apart_from_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let collect = pigoal(
        &["collect", "--episodes", "12", "--out", "data.safetensors", "--set", "max_steps=12"],
        dir.path(),
    );
    assert!(collect.status.success(), "{}", String::from_utf8_lossy(&collect.stderr));
    let said = String::from_utf8_lossy(&collect.stdout);
    assert!(
        said.contains("12 episodes of object-manipulation / tiny") && said.contains("policy random"),
        "{said}"
    );
    let train = |method: &str, out: &str| {
        let args = [
            "train",
            "--method",
            method,
            "--steps",
            "200",
            "--log-interval",
            "200",
            "--eval-episodes",
            "8",
            "--out",
            out,
            "--set",
            "learning_starts=100",
            "--set",
            "max_steps=12",
            "--pretrain-psi",
            "data.safetensors",
            "--pretrain-steps",
            "5",
        ];
        pigoal(&args, dir.path())
    };
    let output = train("pi-goal", "run");
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    assert!(String::from_utf8_lossy(&output.stdout).contains("pre-trained ψ for 5 steps on "));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("run/pretrain.json")).unwrap())
            .unwrap();
    assert_eq!(summary["steps"], 5);
    assert!(summary["data_env_steps"].as_u64().unwrap() >= 12);
    let config = std::fs::read_to_string(dir.path().join("run/config.toml")).unwrap();
    assert!(config.contains("[pretrain]") && config.contains("steps = 5"), "{config}");

    // DQN has no ψ; data of another world does not fit.
    let output = train("dqn", "dqn");
    assert_eq!(output.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&output.stderr).contains("pre-training ψ needs a method with ψ, not dqn")
    );
    let other = pigoal(
        &["collect", "--episodes", "2", "--out", "data.safetensors", "--layout-seed", "5"],
        dir.path(),
    );
    assert!(other.status.success());
    let output = train("pi-goal", "other");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(
            "(layout seed 5, 2304 pixels a frame), not of this run's object-manipulation (layout seed 0"
        ),
        "{stderr}"
    );
}
