//! A run directory: what one run writes, where the sweep, the report and `--resume` find it.
//!
//! ```text
//! RUN/
//!   config.toml        the fully resolved configuration
//!   provenance.json    pigoal version, git commit, command line, start time, machine
//!   metrics.csv        one row per logging interval
//!   evaluations.jsonl  one line per evaluation: success overall and per goal
//!   checkpoints/       the newest two checkpoints
//!   status.json        running / finished / failed, with the step and the error
//!   lock               the PID and host of the process writing the run, while it runs
//!   events.out.tfevents.*  the metrics rows for TensorBoard, one file per process (tensorboard.rs)
//! ```
//!
//! One process writes a run at a time: [`RunDir::lock`] takes an advisory `flock` on `lock`
//! that the kernel drops when the process ends, however it ends, so a killed run never leaves
//! a stale lock behind and its retry starts at once.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::FileError;
use crate::evaluate::Evaluation;
use crate::run_config::{Choices, RunConfig, RunConfigError};

/// Where a run keeps its files.
#[derive(Clone, Debug)]
pub struct RunDir {
    path: PathBuf,
}

/// The one-writer lock of a run directory, held while this value lives.
#[derive(Debug)]
pub struct RunLock {
    _file: fs::File,
}

/// Why a run directory could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    #[error(
        "{dir} is being written by {holder} (lock file {lock}): wait for it to end or stop it; on a network filesystem that does not honour locks, make sure one job alone writes each run directory"
    )]
    Held { dir: PathBuf, lock: PathBuf, holder: String },
    #[error(
        "cannot lock {lock}: {error} (on a network filesystem without lock support, run where locks work, e.g. a local disk)"
    )]
    Io { lock: PathBuf, error: std::io::Error },
    /// The run directory's path names something else (a file, a device).
    #[error("{} is not a directory (accepted: a run directory, made where it is missing)", dir.display())]
    NotADirectory { dir: PathBuf },
}

/// This machine's name, for the lock's record.
fn host_name() -> String {
    fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "an unknown host".to_string())
}

/// A run directory whose metrics or evaluations do not hold what its checkpoint says was
/// written: it cannot be resumed as it is.
#[derive(Debug, thiserror::Error)]
pub enum RunFilesError {
    /// A file was edited, damaged or deleted: the message names the file and the row.
    #[error("{0}")]
    Damaged(String),
    #[error(transparent)]
    Unreadable(#[from] FileError),
}

/// Where a run stands: the one word for it in `status.json`, in a sweep, in Slurm's view of a
/// job array and in `pigoal sweep status`. A run writes `running`, `finished`, `failed` and
/// `interrupted` of itself; `pending` and `queued` are what only its launcher sees.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RunState {
    /// Not started, and not waiting in Slurm's queue: no status file yet.
    Pending,
    /// Submitted to Slurm and waiting to start.
    Queued,
    Running,
    /// Stopped before it finished (SIGINT or SIGTERM after writing a checkpoint, or a task
    /// that Slurm ended while it ran): `--resume` continues it.
    Interrupted,
    Finished,
    Failed,
}

impl RunState {
    /// Every state, in the order a summary lists them.
    pub const ALL: [RunState; 6] = [
        RunState::Finished,
        RunState::Running,
        RunState::Interrupted,
        RunState::Queued,
        RunState::Failed,
        RunState::Pending,
    ];

    /// The state's word, as `status.json` spells it.
    pub fn name(self) -> &'static str {
        match self {
            RunState::Pending => "pending",
            RunState::Queued => "queued",
            RunState::Running => "running",
            RunState::Interrupted => "interrupted",
            RunState::Finished => "finished",
            RunState::Failed => "failed",
        }
    }
}

impl std::fmt::Display for RunState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// How many of `states` are in each state, as `3 finished, 1 failed` (states with none left
/// out).
pub fn count_states(states: impl IntoIterator<Item = RunState>) -> String {
    let states: Vec<RunState> = states.into_iter().collect();
    RunState::ALL
        .iter()
        .map(|&state| (states.iter().filter(|&&s| s == state).count(), state))
        .filter(|&(n, _)| n > 0)
        .map(|(n, state)| format!("{n} {state}"))
        .collect::<Vec<_>>()
        .join(", ")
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
    /// The machine the run started on, as [`this_machine`] names it: a sweep's runs may land on
    /// machines whose speeds differ several times over (docs/performance.md). Absent in runs
    /// from builds that did not record it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub machine: Option<String>,
}

/// This machine's processor (`/proc/cpuinfo`'s model name, where it has one) and its logical
/// cores, e.g. `AMD EPYC, 2 cores`.
pub fn this_machine() -> String {
    let cores = match std::thread::available_parallelism().map_or(1, |n| n.get()) {
        1 => "1 core".to_string(),
        n => format!("{n} cores"),
    };
    let model = fs::read_to_string("/proc/cpuinfo").ok().and_then(|info| {
        let line = info.lines().find(|line| line.starts_with("model name"))?;
        Some(line.split_once(':')?.1.trim().to_string())
    });
    match model {
        Some(model) => format!("{model}, {cores}"),
        None => cores,
    }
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
    /// Whether the record agrees with itself, as every record an evaluation writes does: a
    /// known pool, no more successes than episodes in all or for any goal, and its goals'
    /// episodes and successes adding up to its own.
    pub fn is_consistent(&self) -> bool {
        let (episodes, successes) = self.per_goal.iter().fold((0usize, 0usize), |(e, s), g| {
            (e.saturating_add(g.episodes), s.saturating_add(g.successes))
        });
        ["train", "held-out"].contains(&self.pool.as_str())
            && self.successes <= self.episodes
            && self.per_goal.iter().all(|g| g.successes <= g.episodes)
            && (episodes, successes) == (self.episodes, self.successes)
    }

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

    pub fn lock_path(&self) -> PathBuf {
        self.path.join("lock")
    }

    /// Takes the run directory's lock (creating the directory if need be), or says which process
    /// holds it. The lock file names this process's PID and host while it writes.
    pub fn lock(&self) -> Result<RunLock, LockError> {
        let lock = self.lock_path();
        let io = |error| LockError::Io { lock: lock.clone(), error };
        if self.path.exists() && !self.path.is_dir() {
            return Err(LockError::NotADirectory { dir: self.path.clone() });
        }
        fs::create_dir_all(&self.path).map_err(io)?;
        let mut file = fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&lock)
            .map_err(io)?;
        match file.try_lock() {
            Ok(()) => {
                file.set_len(0).map_err(io)?;
                writeln!(file, "pid {} on {}", std::process::id(), host_name()).map_err(io)?;
                Ok(RunLock { _file: file })
            }
            Err(fs::TryLockError::WouldBlock) => {
                let holder = fs::read_to_string(&lock).unwrap_or_default();
                let holder = match holder.trim() {
                    "" => "another process".to_string(),
                    said => format!("pigoal {said}"),
                };
                Err(LockError::Held { dir: self.path.clone(), lock, holder })
            }
            Err(fs::TryLockError::Error(source)) => Err(io(source)),
        }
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
    /// written here (see [`Self::record_for_the_process`]).
    pub fn record_exit(&self, exit_code: Option<i32>, reason: &str) -> std::io::Result<()> {
        self.record_for_the_process(|earlier| {
            let (env_steps, error) = match earlier {
                Some(Status { state: RunState::Failed, env_steps, error, .. }) => (env_steps, error),
                Some(Status { env_steps, .. }) => (env_steps, None),
                None => (0, None),
            };
            Status {
                state: RunState::Failed,
                env_steps,
                error: Some(error.unwrap_or_else(|| reason.to_string())),
                updated: unix_now(),
                exit_code,
                slurm_job: slurm_job(),
            }
        })
    }

    /// Records that the run's `pigoal train` was ended by the signal a sweep forwarded to it
    /// before it could catch it (it had only just started): it resumes from its last
    /// checkpoint, if it has one, as a run that caught the signal does (see
    /// [`Self::record_for_the_process`]).
    pub fn record_interrupted(&self, signal: i32) -> std::io::Result<()> {
        self.record_for_the_process(|earlier| Status {
            state: RunState::Interrupted,
            env_steps: earlier.map_or(0, |s| s.env_steps),
            error: Some(format!(
                "interrupted by signal {signal} as it started; it resumes from its last checkpoint"
            )),
            updated: unix_now(),
            exit_code: None,
            slurm_job: slurm_job(),
        })
    }

    /// Writes the status `status_after(earlier)` for a process that ended without writing its
    /// own. A finished or interrupted run (it said so itself) is left alone, and so is a run
    /// whose lock another process holds: that process's to record.
    fn record_for_the_process(
        &self,
        status_after: impl FnOnce(Option<Status>) -> Status,
    ) -> std::io::Result<()> {
        let _lock = match self.lock() {
            Ok(lock) => lock,
            Err(LockError::Held { .. }) => return Ok(()),
            Err(LockError::Io { error, .. }) => return Err(error),
            Err(error @ LockError::NotADirectory { .. }) => return Err(std::io::Error::other(error)),
        };
        let earlier = self.read_status();
        if earlier.as_ref().is_some_and(|s| matches!(s.state, RunState::Finished | RunState::Interrupted)) {
            return Ok(());
        }
        self.store_status(&status_after(earlier))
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

    /// The environment steps this run has trained and the wall-clock seconds they took, from
    /// `metrics.csv` (each interval's steps over its steps per second, evaluation included);
    /// `None` before its first row.
    pub fn measured_speed(&self) -> Option<(f64, f64)> {
        let table = crate::MetricsTable::parse(&fs::read_to_string(self.metrics_path()).ok()?).ok()?;
        let (steps, sps) = (table.column("env_steps")?, table.column("sps")?);
        let (mut trained, mut seconds, mut previous) = (0.0, 0.0, 0.0);
        for (step, speed) in steps.into_iter().zip(sps) {
            let (Some(step), Some(speed)) = (step, speed) else { continue };
            if step > previous && speed > 0.0 && speed.is_finite() {
                trained += step - previous;
                seconds += (step - previous) / speed;
            }
            previous = step;
        }
        (seconds > 0.0).then_some((trained, seconds))
    }

    /// Checks that `metrics.csv` and `evaluations.jsonl` hold exactly the rows the run wrote
    /// up to its checkpoint at `env_steps`, as `rows` ([`crate::Schedule::rows`]) says: a
    /// missing, extra or unreadable row is refused, naming the file and the row. What comes
    /// after the checkpoint, a last row cut off by a crash included, is left to
    /// [`Self::truncate_after`].
    pub fn check_files_until(&self, env_steps: usize, rows: &[(usize, bool)]) -> Result<(), RunFilesError> {
        let metrics = self.metrics_path();
        let text = fs::read_to_string(&metrics).map_err(FileError::of("read", &metrics))?;
        let mut lines = finished_lines(&text).into_iter();
        let cells = lines.next().map_or(0, |header| header.split(',').count());
        let found: Vec<usize> = metrics_steps(lines, cells)
            .map_err(|line| RunFilesError::Damaged(format!("{} line {line} is damaged", metrics.display())))?
            .into_iter()
            .filter(|&step| step <= env_steps)
            .collect();
        let expected: Vec<usize> = rows.iter().map(|&(step, _)| step).filter(|&s| s <= env_steps).collect();
        compare_steps(&metrics, "row", &found, &expected, env_steps)?;
        let evaluations = self.evaluations_path();
        let records = match fs::read_to_string(&evaluations) {
            Ok(text) => evaluation_records(&text).map_err(|line| {
                RunFilesError::Damaged(format!("{} line {line} is damaged", evaluations.display()))
            })?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
            Err(source) => return Err(FileError { action: "read", path: evaluations, source }.into()),
        };
        let mut found: Vec<(usize, usize)> = Vec::new();
        for record in records.iter().filter(|r| r.env_steps <= env_steps) {
            match found.last_mut() {
                Some((step, count)) if *step == record.env_steps => *count += 1,
                _ => found.push((record.env_steps, 1)),
            }
        }
        if let Some((step, count)) = found.iter().find(|(_, count)| *count != found[0].1) {
            return Err(RunFilesError::Damaged(format!(
                "{} holds {count} evaluations at step {step}, {} at step {}: it was edited or damaged",
                evaluations.display(),
                found[0].1,
                found[0].0
            )));
        }
        let found: Vec<usize> = found.into_iter().map(|(step, _)| step).collect();
        let expected: Vec<usize> =
            rows.iter().filter(|&&(step, eval)| eval && step <= env_steps).map(|&(step, _)| step).collect();
        compare_steps(&evaluations, "evaluation", &found, &expected, env_steps)
    }

    /// Drops the metrics rows and evaluations after `env_steps` (written after the checkpoint
    /// a resumed run continues from), and a last row cut off by a crash, each file rewritten
    /// atomically.
    pub fn truncate_after(&self, env_steps: usize) -> std::io::Result<()> {
        if let Ok(text) = fs::read_to_string(self.metrics_path()) {
            let mut lines = finished_lines(&text).into_iter();
            let header = lines.next().unwrap_or_default();
            let cells = header.split(',').count();
            let mut kept = vec![header];
            kept.extend(lines.filter(|line| metrics_step(line, cells).is_some_and(|step| step <= env_steps)));
            write_atomically(&self.metrics_path(), (kept.join("\n") + "\n").as_bytes())?;
        }
        let text = match fs::read_to_string(self.evaluations_path()) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(e) => return Err(e),
        };
        let kept: String = finished_lines(&text)
            .into_iter()
            .filter(|line| {
                serde_json::from_str::<EvaluationRecord>(line).is_ok_and(|r| r.env_steps <= env_steps)
            })
            .map(|line| format!("{line}\n"))
            .collect();
        write_atomically(&self.evaluations_path(), kept.as_bytes())
    }
}

/// The lines of `text` its writer finished: each ends with a newline, which is written last,
/// so a last line without one was cut off mid-write (even where what is left still parses,
/// as `0.` of `0.007902` does) and is left out.
fn finished_lines(text: &str) -> Vec<&str> {
    let mut lines: Vec<&str> = text.lines().collect();
    if !text.is_empty() && !text.ends_with('\n') {
        lines.pop();
    }
    lines
}

/// The step of a whole metrics row of `cells` cells, all numbers or empty; `None` for a row
/// that is not one (cut off, or damaged).
fn metrics_step(line: &str, cells: usize) -> Option<usize> {
    let values: Vec<&str> = line.split(',').collect();
    let numbers = values.iter().all(|v| v.is_empty() || v.parse::<f64>().is_ok());
    (values.len() == cells && numbers).then(|| values[0].parse().ok()).flatten()
}

/// The steps of the metrics rows; a damaged row is an error (its line number) unless it is the
/// last line, which a crash may have cut off.
fn metrics_steps<'a>(lines: impl Iterator<Item = &'a str>, cells: usize) -> Result<Vec<usize>, usize> {
    let lines: Vec<&str> = lines.collect();
    let mut steps = Vec::new();
    for (index, line) in lines.iter().enumerate() {
        match metrics_step(line, cells) {
            Some(step) => steps.push(step),
            None if index + 1 == lines.len() => {}
            None => return Err(index + 2),
        }
    }
    Ok(steps)
}

/// The records of `evaluations.jsonl`; a damaged line is an error (its number) unless it is
/// the last, and so is a record that disagrees with itself ([`EvaluationRecord::is_consistent`])
/// wherever it is.
fn evaluation_records(text: &str) -> Result<Vec<EvaluationRecord>, usize> {
    let lines: Vec<&str> = finished_lines(text).into_iter().filter(|l| !l.trim().is_empty()).collect();
    let mut records = Vec::new();
    for (index, line) in lines.iter().enumerate() {
        match serde_json::from_str::<EvaluationRecord>(line) {
            Ok(record) if record.is_consistent() => records.push(record),
            Ok(_) => return Err(index + 1),
            Err(_) if index + 1 == lines.len() => {}
            Err(_) => return Err(index + 1),
        }
    }
    Ok(records)
}

/// Refuses `found` steps of `file` that are not the `expected` ones, naming the first
/// difference.
fn compare_steps(
    file: &Path,
    what: &str,
    found: &[usize],
    expected: &[usize],
    env_steps: usize,
) -> Result<(), RunFilesError> {
    if found == expected {
        return Ok(());
    }
    let at = found.iter().zip(expected).position(|(a, b)| a != b).unwrap_or(found.len().min(expected.len()));
    let show = |steps: &[usize]| steps.get(at).map_or("none".to_string(), |s| format!("step {s}"));
    Err(RunFilesError::Damaged(format!(
        "{} does not hold the {what}s of the run up to its checkpoint at step {env_steps}: its {what} {} is at {}, expected {} ({} found, {} expected); it was edited, damaged or deleted (restore it, or train afresh into another --out)",
        file.display(),
        at + 1,
        show(found),
        show(expected),
        found.len(),
        expected.len()
    )))
}

/// Writes `bytes` to `path` through a temporary file, synced, renamed, and the directory
/// synced: after a crash the file holds the old bytes or the new ones, never a part. A failed
/// write (a full disk) removes its temporary file and names `path` in its error.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut partial = path.as_os_str().to_owned();
    partial.push(".partial");
    let partial = PathBuf::from(partial);
    let written = (|| {
        let mut file = fs::File::create(&partial)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        fs::rename(&partial, path)
    })();
    if let Err(error) = written {
        let _ = fs::remove_file(&partial);
        return Err(FileError::of("write", path)(error).into_io());
    }
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    fs::File::open(dir)?.sync_all()
}
