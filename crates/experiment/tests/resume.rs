//! A run stopped after a checkpoint and resumed from the file produces the same metrics, row
//! for row and bit for bit (all but the wall-clock SPS), as the run that never stopped.

use std::path::Path;
use std::sync::Arc;

use burn::tensor::Device;
use pigoal_envs::GoalPool;
use pigoal_experiment::{Checkpoint, Choices, Evaluation, MetricsRow, Observer, RunConfig, Training};

/// Collects rows (without SPS) and writes checkpoints; can stop the run after one, like a kill.
struct Recorder<'a> {
    rows: Vec<String>,
    checkpoints: &'a Path,
    stop_after_checkpoint_at: Option<usize>,
}

impl Observer for Recorder<'_> {
    fn row(&mut self, row: &MetricsRow, evaluations: &[(GoalPool, Evaluation)]) -> std::io::Result<()> {
        let per_goal: Vec<usize> =
            evaluations.iter().flat_map(|(_, e)| e.per_goal.iter().map(|g| g.successes)).collect();
        let row = MetricsRow { sps: 0.0, ..row.clone() };
        self.rows.push(format!("{row:?} {per_goal:?}"));
        Ok(())
    }

    fn checkpoint(&mut self, training: &Training) -> std::io::Result<()> {
        training.checkpoint().write_into(self.checkpoints)?;
        if self.stop_after_checkpoint_at == Some(training.env_steps()) {
            return Err(std::io::Error::other("killed"));
        }
        Ok(())
    }
}

fn config(method: &str) -> RunConfig {
    // Small and quick: 36×36 images (the encoder's minimum), batches of 16, 800 steps.
    let sets = [
        "learning_starts=200",
        "log_interval=200",
        "checkpoint_interval=400",
        "eval_interval=400",
        "eval_episodes=8",
        "max_steps=12",
        "image_height=36",
        "image_width=36",
        "batch_size=16",
    ];
    let choices = Choices {
        method: Some(method.into()),
        steps: Some(800),
        sets: sets.iter().map(|s| s.to_string()).collect(),
        ..Choices::default()
    };
    RunConfig::from_choices(&choices).unwrap()
}

#[test]
fn a_resumed_run_repeats_the_uninterrupted_one_row_for_row() {
    for method in ["pi-goal", "curl"] {
        let config = config(method);
        let world = Arc::new(config.env.build().unwrap());
        let dir = tempfile::tempdir().unwrap();

        let mut whole = Recorder {
            rows: Vec::new(),
            checkpoints: &dir.path().join("whole"),
            stop_after_checkpoint_at: None,
        };
        Training::new(world.clone(), config.clone(), Device::flex()).unwrap().run(&mut whole).unwrap();

        let stopped = dir.path().join("stopped");
        let mut first =
            Recorder { rows: Vec::new(), checkpoints: &stopped, stop_after_checkpoint_at: Some(400) };
        let result = Training::new(world.clone(), config.clone(), Device::flex()).unwrap().run(&mut first);
        assert!(result.is_err(), "the run stops after its checkpoint at 400");
        assert_eq!(first.rows, whole.rows[..2], "{method}");

        let checkpoint = Checkpoint::read(&Checkpoint::latest(&stopped).unwrap().unwrap()).unwrap();
        assert_eq!(checkpoint.env_steps, 400);
        let mut resumed =
            Training::resume(world.clone(), config.clone(), Device::flex(), checkpoint).unwrap();
        let mut rest = Recorder { rows: Vec::new(), checkpoints: &stopped, stop_after_checkpoint_at: None };
        resumed.run(&mut rest).unwrap();
        assert_eq!(rest.rows, whole.rows[2..], "{method}: the rows after the resume");
    }
}
