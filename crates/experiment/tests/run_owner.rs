//! A run through its owner, as `pigoal train`, the examples and the Python API take it: opened
//! fresh, stopped by its watcher with a checkpoint where it stopped, refused a fresh start
//! over it, resumed to the end with the files of one uninterrupted run, and then finished.

use burn::tensor::Device;
use pigoal_experiment::{
    Choices, Ended, Method, MetricsRow, MetricsTable, Opened, Origin, Run, RunConfig, RunDir, RunError,
    RunRequest, RunState, RunWatcher, Unwatched,
};

/// Stops the run once `at` steps are done, saying why; counts the rows it is told of.
struct StopAt {
    at: usize,
    done: usize,
    rows: usize,
}

impl RunWatcher for StopAt {
    fn row(&mut self, _: usize, _: &MetricsRow) {
        self.rows += 1;
    }

    fn progress(&mut self, env_steps: usize) {
        self.done = env_steps;
    }

    fn stop(&self) -> Option<String> {
        (self.done >= self.at).then(|| "a test".to_string())
    }
}

fn request(dir: &RunDir, resume: bool) -> RunRequest {
    let choices = Choices {
        env: Some("object-manipulation".into()),
        preset: Some("tiny".into()),
        method: Some(Method::Dqn),
        steps: Some(600),
        sets: ["log_interval=100", "eval_interval=300", "eval_episodes=8", "checkpoint_interval=200"]
            .map(String::from)
            .to_vec(),
        ..Choices::default()
    };
    RunRequest {
        runs: vec![(RunConfig::from_choices(&choices).unwrap(), dir.clone())],
        resume,
        device: Device::flex(),
        origin: Origin {
            pigoal_version: "test".into(),
            git_commit: "test".into(),
            command: vec!["run_owner".into()],
        },
    }
}

fn open(dir: &RunDir, resume: bool) -> Result<Opened, RunError> {
    Run::open(request(dir, resume))
}

#[test]
fn a_run_stops_when_its_watcher_says_and_resumes_to_the_end() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = RunDir::new(tmp.path().join("run"));
    let Opened::Ready(mut run) = open(&dir, false).unwrap() else { panic!("a fresh run starts") };
    let mut watcher = StopAt { at: 250, done: 0, rows: 0 };
    let Ended::Interrupted { step, message } = run.train(&mut watcher).unwrap() else {
        panic!("the watcher stops it")
    };
    drop(run);
    assert!((250..300).contains(&step), "{step}");
    assert_eq!(watcher.rows, 2, "rows at 100 and 200");
    assert!(message.starts_with(&format!("interrupted at step {step} by a test")), "{message}");
    let status = dir.read_status().unwrap();
    assert_eq!((status.state, status.env_steps, status.error), (RunState::Interrupted, step, Some(message)));

    let refused = open(&dir, false).err().expect("a fresh start over a run is refused");
    assert!(matches!(refused, RunError::HoldsRun { .. }), "{refused}");

    let Opened::Ready(mut run) = open(&dir, true).unwrap() else { panic!("an interrupted run resumes") };
    assert_eq!(run.training().env_steps(), step, "from the checkpoint taken where it stopped");
    assert_eq!(run.train(&mut Unwatched).unwrap(), Ended::Finished);
    drop(run);
    assert_eq!(dir.read_status().unwrap().state, RunState::Finished);
    let whole = RunDir::new(tmp.path().join("whole"));
    let Opened::Ready(mut run) = open(&whole, false).unwrap() else { panic!("a fresh run starts") };
    run.train(&mut Unwatched).unwrap();
    drop(run);
    let steps = |dir: &RunDir| {
        let table = MetricsTable::parse(&std::fs::read_to_string(dir.metrics_path()).unwrap()).unwrap();
        table.column("env_steps").unwrap()
    };
    assert_eq!(steps(&dir).len(), 6);
    assert_eq!(steps(&dir), steps(&whole), "the rows of one uninterrupted run");
    assert!(matches!(open(&dir, true).unwrap(), Opened::Finished(_)));
}

#[test]
fn a_start_that_fails_on_its_input_leaves_no_directory_behind() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = RunDir::new(tmp.path().join("run"));
    let mut bad = request(&dir, false);
    bad.runs[0].0.agent.batch_size = 0;
    assert!(Run::open(bad).is_err());
    assert!(!dir.path().exists(), "the directory made for the failed start is gone");
}
