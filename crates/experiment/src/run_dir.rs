//! A run directory: what one run writes, where the sweep, the report and `--resume` find it.
//!
//! ```text
//! RUN/
//!   config.toml        the fully resolved configuration
//!   provenance.json    pigoal version, git commit, command line, start time
//!   metrics.csv        one row per logging interval
//!   evaluations.jsonl  one line per evaluation: success overall and per goal
//!   checkpoints/       the newest two checkpoints
//!   status.json        running / finished / failed, with the step and the error
//! ```

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::evaluate::Evaluation;
use crate::run_config::{Choices, RunConfig, RunConfigError};

/// Where a run keeps its files.
#[derive(Clone, Debug)]
pub struct RunDir {
    path: PathBuf,
}

/// Where a run stands, as its `status.json` says.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RunState {
    Running,
    Finished,
    Failed,
}

/// The contents of `status.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Status {
    pub state: RunState,
    pub env_steps: usize,
    /// Why the run failed, in one line.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Seconds since the Unix epoch.
    pub updated: u64,
    /// The exit status of the `pigoal train` that failed, as its launcher saw it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exit_code: Option<i32>,
    /// The Slurm job of the run's task (`JOB_INDEX`), where it ran under Slurm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slurm_job: Option<String>,
}

/// `JOB_INDEX` of the Slurm array task this process is, if it is one.
fn slurm_job() -> Option<String> {
    let job = std::env::var("SLURM_ARRAY_JOB_ID").ok()?;
    let index = std::env::var("SLURM_ARRAY_TASK_ID").ok()?;
    Some(format!("{job}_{index}"))
}

/// Where a run came from, for the record.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Provenance {
    pub pigoal_version: String,
    pub git_commit: String,
    pub command: Vec<String>,
    /// Seconds since the Unix epoch.
    pub started: u64,
}

/// One evaluation as `evaluations.jsonl` stores it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EvaluationRecord {
    pub env_steps: usize,
    /// `train` or `held-out`.
    pub pool: String,
    pub episodes: usize,
    pub successes: usize,
    pub per_goal: Vec<GoalRecord>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GoalRecord {
    pub goal: u32,
    pub label: String,
    pub episodes: usize,
    pub successes: usize,
}

impl EvaluationRecord {
    pub fn new(env_steps: usize, pool: pigoal_envs::GoalPool, evaluation: &Evaluation) -> Self {
        Self {
            env_steps,
            pool: pool_name(pool).to_string(),
            episodes: evaluation.episodes,
            successes: evaluation.successes,
            per_goal: evaluation
                .per_goal
                .iter()
                .map(|g| GoalRecord {
                    goal: g.goal,
                    label: g.label.clone(),
                    episodes: g.episodes,
                    successes: g.successes,
                })
                .collect(),
        }
    }
}

pub fn pool_name(pool: pigoal_envs::GoalPool) -> &'static str {
    match pool {
        pigoal_envs::GoalPool::Train => "train",
        pigoal_envs::GoalPool::HeldOut => "held-out",
    }
}

pub fn unix_now() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs())
}

impl RunDir {
    pub fn new(path: impl Into<PathBuf>) -> Self {
        Self { path: path.into() }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn config_path(&self) -> PathBuf {
        self.path.join("config.toml")
    }

    pub fn provenance_path(&self) -> PathBuf {
        self.path.join("provenance.json")
    }

    pub fn metrics_path(&self) -> PathBuf {
        self.path.join("metrics.csv")
    }

    pub fn evaluations_path(&self) -> PathBuf {
        self.path.join("evaluations.jsonl")
    }

    pub fn checkpoints_dir(&self) -> PathBuf {
        self.path.join("checkpoints")
    }

    pub fn status_path(&self) -> PathBuf {
        self.path.join("status.json")
    }

    /// The log a sweep captures of the run's output.
    pub fn log_path(&self) -> PathBuf {
        self.path.join("train.log")
    }

    /// The run's resolved configuration.
    pub fn read_config(&self) -> Result<RunConfig, RunConfigError> {
        RunConfig::from_file(&self.config_path(), &Choices::default())
    }

    /// The status, if the run has written one (and it reads).
    pub fn read_status(&self) -> Option<Status> {
        serde_json::from_str(&fs::read_to_string(self.status_path()).ok()?).ok()
    }

    pub fn write_status(
        &self,
        state: RunState,
        env_steps: usize,
        error: Option<String>,
    ) -> std::io::Result<()> {
        let status =
            Status { state, env_steps, error, updated: unix_now(), exit_code: None, slurm_job: slurm_job() };
        self.store_status(&status)
    }

    /// Records that the run's `pigoal train` ended with `exit_code` (`None`: by a signal): a
    /// status the process could not write itself (it crashed, or failed before it began) is
    /// written here; a finished run is left alone.
    pub fn record_exit(&self, exit_code: Option<i32>, reason: &str) -> std::io::Result<()> {
        let earlier = self.read_status();
        if earlier.as_ref().is_some_and(|s| s.state == RunState::Finished) {
            return Ok(());
        }
        let (env_steps, error) = match earlier {
            Some(Status { state: RunState::Failed, env_steps, error, .. }) => (env_steps, error),
            Some(Status { env_steps, .. }) => (env_steps, None),
            None => (0, None),
        };
        self.store_status(&Status {
            state: RunState::Failed,
            env_steps,
            error: Some(error.unwrap_or_else(|| reason.to_string())),
            updated: unix_now(),
            exit_code,
            slurm_job: slurm_job(),
        })
    }

    fn store_status(&self, status: &Status) -> std::io::Result<()> {
        write_atomically(&self.status_path(), serde_json::to_string_pretty(status)?.as_bytes())
    }

    /// The evaluations written so far.
    pub fn read_evaluations(&self) -> std::io::Result<Vec<EvaluationRecord>> {
        let text = match fs::read_to_string(self.evaluations_path()) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(e) => return Err(e),
        };
        text.lines()
            .filter(|l| !l.trim().is_empty())
            .map(|l| serde_json::from_str(l).map_err(std::io::Error::other))
            .collect()
    }

    pub fn append_evaluation(&self, record: &EvaluationRecord) -> std::io::Result<()> {
        let mut file = fs::OpenOptions::new().create(true).append(true).open(self.evaluations_path())?;
        writeln!(file, "{}", serde_json::to_string(record)?)?;
        file.flush()
    }

    /// Drops the metrics rows and evaluations after `env_steps` (written after the checkpoint
    /// a resumed run continues from), each file rewritten atomically.
    pub fn truncate_after(&self, env_steps: usize) -> std::io::Result<()> {
        if let Ok(text) = fs::read_to_string(self.metrics_path()) {
            let mut lines = text.lines();
            let mut kept: Vec<&str> = lines.next().into_iter().collect();
            kept.extend(lines.filter(|line| {
                line.split(',').next().and_then(|s| s.parse::<usize>().ok()).is_some_and(|s| s <= env_steps)
            }));
            write_atomically(&self.metrics_path(), (kept.join("\n") + "\n").as_bytes())?;
        }
        let evaluations: Vec<String> = self
            .read_evaluations()?
            .iter()
            .filter(|r| r.env_steps <= env_steps)
            .map(|r| serde_json::to_string(r).expect("a record serialises") + "\n")
            .collect();
        write_atomically(&self.evaluations_path(), evaluations.concat().as_bytes())
    }
}

/// Writes `bytes` to `path` through a temporary file, synced, renamed, and the directory
/// synced: after a crash the file holds the old bytes or the new ones, never a part.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut partial = path.as_os_str().to_owned();
    partial.push(".partial");
    let partial = PathBuf::from(partial);
    {
        let mut file = fs::File::create(&partial)?;
        file.write_all(bytes)?;
        file.sync_all()?;
    }
    fs::rename(&partial, path)?;
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    fs::File::open(dir)?.sync_all()
}
