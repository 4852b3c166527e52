//! A run stopped after a checkpoint and resumed from the file produces the same metrics, row
//! for row and bit for bit (all but the wall-clock SPS), as the run that never stopped.

use std::path::Path;

use burn::tensor::Device;
use pigoal_envs::{GoalPool, World};
use pigoal_experiment::{Checkpoint, Choices, Evaluation, Method, MetricsRow, Observer, RunConfig, Training};

/// Collects rows (without SPS) of seed 0, or of every seed, and writes seed 0's checkpoints;
/// can stop the run after one, like a kill.
struct Recorder<'a> {
    rows: Vec<String>,
    checkpoints: &'a Path,
    stop_after_checkpoint_at: Option<usize>,
}

fn recorded(row: &MetricsRow, evaluations: &[(GoalPool, Evaluation)]) -> String {
    let per_goal: Vec<usize> =
        evaluations.iter().flat_map(|(_, e)| e.per_goal.iter().map(|g| g.successes)).collect();
    let row = MetricsRow { sps: 0.0, ..row.clone() };
    format!("{row:?} {per_goal:?}")
}

impl Observer for Recorder<'_> {
    fn row(
        &mut self,
        _: usize,
        row: &MetricsRow,
        evaluations: &[(GoalPool, Evaluation)],
    ) -> std::io::Result<()> {
        self.rows.push(recorded(row, evaluations));
        Ok(())
    }

    fn checkpoint<W: World>(&mut self, seed: usize, training: &Training<W>) -> std::io::Result<()> {
        training.checkpoint(seed).write_into(self.checkpoints)?;
        if self.stop_after_checkpoint_at == Some(training.env_steps()) {
            return Err(std::io::Error::other("killed"));
        }
        Ok(())
    }
}

/// Every seed's rows, as rows and as recorded without SPS.
struct Rows(Vec<Vec<(MetricsRow, String)>>);

impl Observer for Rows {
    fn row(
        &mut self,
        seed: usize,
        row: &MetricsRow,
        evaluations: &[(GoalPool, Evaluation)],
    ) -> std::io::Result<()> {
        self.0[seed].push((row.clone(), recorded(row, evaluations)));
        Ok(())
    }

    fn checkpoint<W: World>(&mut self, _: usize, _: &Training<W>) -> std::io::Result<()> {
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
        method: Some(Method::parse(method).unwrap()),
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
        let world = config.env.build().unwrap();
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

/// Seeds 4 and 5 trained as one group write what each writes trained alone: the same rows
/// and evaluations until the first updates, then the same within f32 rounding (1e-3 relative). Not bit for
/// bit: a seed's minibatch in a group is padded to the group's largest number of distinct
/// inputs, which lengthens the reduction of the encoders' weight-gradient matmuls, and gemm
/// blocks a reduction of more than 512 terms by its length (gemm-common's `kernel_params`).
/// Where the padding is the same, a seed trains bit for bit as alone (pigoal-agents'
/// `a_seed_in_a_group_trains_as_it_trains_alone`).
#[test]
fn seeds_trained_as_a_group_write_the_rows_they_write_alone() {
    for method in ["pi-goal", "dqn"] {
        let configs: Vec<RunConfig> =
            [4, 5].iter().map(|&seed| RunConfig { seed, ..config(method) }).collect();
        let world = configs[0].env.build().unwrap();
        let mut group = Rows(vec![Vec::new(); 2]);
        Training::group(world.clone(), configs.clone(), Device::flex()).unwrap().run(&mut group).unwrap();
        for (seed, config) in configs.into_iter().enumerate() {
            let mut alone = Rows(vec![Vec::new()]);
            Training::new(world.clone(), config, Device::flex()).unwrap().run(&mut alone).unwrap();
            let (grouped, alone) = (&group.0[seed], &alone.0[0]);
            assert_eq!(grouped.len(), alone.len());
            // learning_starts = 200: the first row has no updates, the second has.
            assert_eq!(grouped[0].1, alone[0].1, "{method}, seed {seed}: the rows before any update");
            let (a, b) = (&grouped[1].0, &alone[1].0);
            assert_eq!((a.env_steps, a.episodes), (b.env_steps, b.episodes), "{method}, seed {seed}");
            // 1e-3 relative: Algorithm 1's three Adam steps a round magnify that rounding where a
            // gradient is near 0 (measured 4.1e-4, PI-Goal's goal_infomin; 1e-4 held for the
            // first edition's one step).
            assert_eq!(a.losses.len(), b.losses.len(), "{method}, seed {seed}");
            for ((name, x), (_, y)) in a.losses.iter().zip(&b.losses) {
                assert!(
                    (x - y).abs() <= 1e-3 * y.abs().max(1e-3),
                    "{method}, seed {seed}: {name} {x} vs {y}"
                );
            }
        }
    }
}
