//! `pi-goal-joint` is the first edition's PI-Goal: run from a committed first-edition
//! config of the study (study/table1, pinned build c62f2f1) with only the method renamed, it
//! logs that run's first metrics rows exactly (all but the wall-clock SPS).

use std::path::Path;

use burn::tensor::Device;
use pigoal_envs::{GoalPool, World};
use pigoal_experiment::{Choices, Evaluation, MetricsRow, MetricsWriter, Observer, RunConfig, Training};

/// The first-edition run: Object Manipulation `small`, seed 0.
const RUN: &str = "study/table1/object-manipulation-pi-goal/runs/object-manipulation-small-pi-goal-s0";
/// Rows compared: the first two, 2,000 steps (about 750 joint updates).
const ROWS: usize = 2;

/// Collects the rows as metrics.csv writes them, and stops the run after `ROWS` of them.
struct FirstRows(Vec<u8>, usize);

impl Observer for FirstRows {
    fn row(&mut self, _: usize, row: &MetricsRow, _: &[(GoalPool, Evaluation)]) -> std::io::Result<()> {
        let method = pigoal_agents::Method::PiGoalJoint;
        MetricsWriter::appending(&mut self.0, method.loss_names()).write(row)?;
        self.1 += 1;
        if self.1 == ROWS { Err(std::io::Error::other("enough rows")) } else { Ok(()) }
    }

    fn checkpoint<W: World>(&mut self, _: usize, _: &Training<W>) -> std::io::Result<()> {
        Ok(())
    }
}

/// A CSV row without its SPS column (the eighth).
fn without_sps(line: &str) -> String {
    line.split(',').enumerate().filter(|&(i, _)| i != 7).map(|(_, cell)| cell).collect::<Vec<_>>().join(",")
}

#[test]
fn pi_goal_joint_logs_the_first_editions_pi_goal_rows() {
    let run = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(RUN);
    let text = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(text.starts_with("method = \"pi-goal\"\n"), "a first-edition PI-Goal run");
    let renamed = text.replacen("method = \"pi-goal\"", "method = \"pi-goal-joint\"", 1);
    let table: toml::Table = renamed.parse().unwrap();
    let config = RunConfig::resolve(&table, "config.toml", &Choices::default()).unwrap();
    let world = config.env.build().unwrap();
    let mut rows = FirstRows(Vec::new(), 0);
    let stopped = Training::new(world, config, Device::flex()).unwrap().run(&mut rows);
    assert!(stopped.is_err(), "stopped after {ROWS} rows");

    let committed = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    let expected: Vec<String> = committed.lines().skip(1).take(ROWS).map(without_sps).collect();
    let ours: Vec<String> = String::from_utf8(rows.0).unwrap().lines().map(without_sps).collect();
    assert_eq!(ours, expected);
}
