//! `pi-goal-joint` is the first edition's PI-Goal: run from a committed first-edition
//! config of the study (study/table1, pinned build c62f2f1) with only the method renamed, it
//! logs that run's first metrics row: its counts and rates exactly, its Q mean and losses to
//! within 0.1%.
//!
//! Until the torso became one operation of burn-flex (`crates/agents/src/torso_op.rs`) it
//! logged the first two rows bit for bit. That operation sums each convolution's products in
//! another order than burn's composed operations did, so the weights part in their last bits
//! from the first update on; after 250 joint updates the losses agree to 3–5 significant
//! digits, and by 2,000 steps the two runs act differently (106 episodes against 109). A
//! different update would not come near: from the same config, Algorithm 1's (`pi-goal`) first
//! row has a TD loss 9% lower, a goal infomin 57% higher and a Q mean 2% lower.

use std::path::Path;

use burn::tensor::Device;
use pigoal_envs::{GoalPool, World};
use pigoal_experiment::{Choices, Evaluation, MetricsRow, MetricsWriter, Observer, RunConfig, Training};

/// The first-edition run: Object Manipulation `small`, seed 0.
const RUN: &str = "study/table1/object-manipulation-pi-goal/runs/object-manipulation-small-pi-goal-s0";
/// Rows compared: the first, 1,000 steps (250 joint updates).
const ROWS: usize = 1;
/// The relative tolerance of the Q mean and the losses.
const TOLERANCE: f64 = 1e-3;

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

/// Whether two rows agree: every cell but the SPS (the eighth) equal, except the Q mean (the
/// seventh) and the losses (from the ninth on), which agree to within [`TOLERANCE`].
fn agree(ours: &str, theirs: &str) -> bool {
    let (ours, theirs): (Vec<&str>, Vec<&str>) = (ours.split(',').collect(), theirs.split(',').collect());
    ours.len() == theirs.len()
        && ours.iter().zip(&theirs).enumerate().all(|(column, (a, b))| match column {
            7 => true,
            6 | 8.. => match (a.parse::<f64>(), b.parse::<f64>()) {
                (Ok(a), Ok(b)) => (a - b).abs() <= TOLERANCE * b.abs().max(1e-6),
                _ => a == b,
            },
            _ => a == b,
        })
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
    let expected: Vec<&str> = committed.lines().skip(1).take(ROWS).collect();
    let ours = String::from_utf8(rows.0).unwrap();
    let ours: Vec<&str> = ours.lines().collect();
    assert_eq!(ours.len(), expected.len());
    for (ours, theirs) in ours.iter().zip(&expected) {
        assert!(agree(ours, theirs), "ours:   {ours}\ntheirs: {theirs}");
    }
}
