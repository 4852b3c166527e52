//! A run's TensorBoard event files, read back by the `tensorboard` Python package's own
//! reader: CleanRL's tags, one point per metrics row, the values of metrics.csv.
//!
//! Needs python3 with tensorboard (`$PIGOAL_PYTHON` names another interpreter). Without it the
//! test says SKIPPED and passes, unless `PIGOAL_REQUIRE_PYTHON` is set, as CI sets it.

mod common;

use std::process::Command;

use common::{pigoal, short_dqn_run};

const READ: &str = r#"
import json, sys
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
events = EventAccumulator(sys.argv[1])
events.Reload()
print(json.dumps({tag: [[e.step, e.value] for e in events.Scalars(tag)] for tag in events.Tags()["scalars"]}))
"#;

#[test]
fn tensorboard_reads_a_runs_scalars_under_cleanrls_names() {
    let python = std::env::var("PIGOAL_PYTHON").unwrap_or_else(|_| "python3".into());
    let ready =
        Command::new(&python).args(["-c", "import tensorboard"]).output().is_ok_and(|o| o.status.success());
    if !ready {
        assert!(std::env::var_os("PIGOAL_REQUIRE_PYTHON").is_none(), "{python} with tensorboard is required");
        println!("SKIPPED: {python} cannot import tensorboard (python3 -m pip install tensorboard)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let run = short_dqn_run("r", "1600", "800");
    let args: Vec<&str> = run.iter().map(String::as_str).collect();
    let output = pigoal(&args, dir.path());
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));

    let output = Command::new(&python).args(["-c", READ]).arg(dir.path().join("r")).output().unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let scalars: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    for tag in ["charts/SPS", "charts/episodic_return", "charts/epsilon", "losses/td_loss", "losses/q_values"]
    {
        assert!(scalars.get(tag).is_some(), "no {tag} in {scalars}");
    }
    let metrics = std::fs::read_to_string(dir.path().join("r/metrics.csv")).unwrap();
    let rows: Vec<(u64, f64)> = metrics
        .lines()
        .skip(1)
        .map(|line| {
            let columns: Vec<&str> = line.split(',').collect();
            (columns[0].parse().unwrap(), columns[2].parse().unwrap())
        })
        .collect();
    let returns = scalars["charts/episodic_return"].as_array().unwrap();
    assert_eq!(returns.len(), rows.len(), "one point per metrics row");
    for (point, (step, rate)) in returns.iter().zip(&rows) {
        assert_eq!(point[0].as_u64(), Some(*step));
        assert!((point[1].as_f64().unwrap() - rate).abs() < 1e-4, "{point} against {rate}");
    }
    let evaluations = scalars["eval/success_rate"].as_array().unwrap();
    let steps: Vec<u64> = evaluations.iter().map(|p| p[0].as_u64().unwrap()).collect();
    assert_eq!(steps, [800, 1600]);
}
