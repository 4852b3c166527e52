//! The Slurm launcher of a sweep: one job array whose task index is the manifest's line.
//!
//! Slurm schedules, requeues and limits; pigoal only writes the script and reads back what
//! happened. Each task runs `pigoal sweep task DIR INDEX`, the same step the local launcher
//! runs for a run, which writes the run's `status.json` (started, finished, failed with the
//! exit code). Where a run stands is read from those files and, while Slurm still knows the
//! job, from `squeue`: never from `sacct`, which a cluster without slurmdbd lacks.
//!
//! ```text
//! SWEEP/
//!   manifest.tsv        one line per run (shared with the local launcher)
//!   sweep.sbatch        the job array's script; `sbatch --array=0-7 SWEEP/sweep.sbatch` by hand
//!   slurm/jobs.tsv      every submission: job id, array indices, time
//!   slurm/JOB_TASK.out  Slurm's own output of each task (the run's output is in its train.log)
//! ```

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::FileError;
use crate::run_dir::{RunState, write_atomically};

/// The `#SBATCH` options of a sweep's job array.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SlurmOptions {
    pub partition: Option<String>,
    /// Slurm's time limit: `MM`, `MM:SS`, `HH:MM:SS`, `D-HH`, `D-HH:MM` or `D-HH:MM:SS`.
    pub time: Option<String>,
    pub cpus_per_task: Option<usize>,
    /// e.g. `gpu:1`.
    pub gres: Option<String>,
    /// At most this many tasks at once (the array's `%K`).
    pub max_parallel: Option<usize>,
    /// Further options, each one `#SBATCH` line, e.g. `--account=rl` or `--mem=8G`.
    pub extra: Vec<String>,
}

impl SlurmOptions {
    /// Checks every value before anything is written; the error names the flag and the value.
    pub fn validate(&self) -> Result<(), SlurmError> {
        if let Some(time) = &self.time
            && !is_slurm_time(time)
        {
            return Err(SlurmError::Invalid(format!(
                "--time '{time}' is not a Slurm time (accepted: MM, MM:SS, HH:MM:SS, D-HH, D-HH:MM, D-HH:MM:SS)"
            )));
        }
        for (flag, value) in [("--partition", &self.partition), ("--gres", &self.gres)] {
            if let Some(value) = value
                && (value.is_empty() || value.contains(char::is_whitespace))
            {
                return Err(SlurmError::Invalid(format!(
                    "{flag} '{value}' cannot be used (accepted: one word, e.g. gpu or gpu:1)"
                )));
            }
        }
        for (flag, value) in [("--cpus-per-task", self.cpus_per_task), ("--max-parallel", self.max_parallel)]
        {
            if value == Some(0) {
                return Err(SlurmError::Invalid(format!("{flag} 0 cannot work (accepted: 1 or more)")));
            }
        }
        for arg in &self.extra {
            if !arg.starts_with('-') || arg.contains(['\n', '\r']) {
                return Err(SlurmError::Invalid(format!(
                    "--sbatch-arg '{}' is not one sbatch option (accepted: e.g. --mem=8G or --account=rl)",
                    arg.escape_debug()
                )));
            }
        }
        Ok(())
    }

    /// The options as sbatch flags, to override the script's on a resubmission.
    fn as_flags(&self) -> Vec<String> {
        let mut flags = Vec::new();
        flags.extend(self.partition.iter().map(|p| format!("--partition={p}")));
        flags.extend(self.time.iter().map(|t| format!("--time={t}")));
        flags.extend(self.cpus_per_task.iter().map(|c| format!("--cpus-per-task={c}")));
        flags.extend(self.gres.iter().map(|g| format!("--gres={g}")));
        flags.extend(self.extra.iter().cloned());
        flags
    }
}

fn is_slurm_time(text: &str) -> bool {
    let numbers = |s: &str, most: usize| {
        let parts: Vec<&str> = s.split(':').collect();
        parts.len() <= most && parts.iter().all(|p| !p.is_empty() && p.chars().all(|c| c.is_ascii_digit()))
    };
    match text.split_once('-') {
        Some((days, rest)) => numbers(days, 1) && numbers(rest, 3),
        None => numbers(text, 3),
    }
}

/// What the job array runs: the sweep directory and how to start pigoal there.
#[derive(Clone, Debug)]
pub struct JobArray {
    /// The sweep directory, absolute (tasks start in Slurm's working directory).
    pub sweep_dir: PathBuf,
    /// The pigoal executable, absolute; `PIGOAL=…` in a task's environment replaces it.
    pub pigoal: PathBuf,
    /// `--device` of every run.
    pub device: String,
    pub runs: usize,
    pub options: SlurmOptions,
}

impl JobArray {
    pub fn script_path(sweep_dir: &Path) -> PathBuf {
        sweep_dir.join("sweep.sbatch")
    }

    /// The sbatch script: readable, and submittable by hand.
    pub fn script(&self) -> Result<String, SlurmError> {
        let dir = self.sweep_dir.display().to_string();
        if dir.contains(char::is_whitespace) {
            return Err(SlurmError::Invalid(format!(
                "the sweep directory '{dir}' has white space, which #SBATCH lines cannot hold (accepted: another --out)"
            )));
        }
        let name = self.sweep_dir.file_name().map_or("sweep".into(), |n| n.to_string_lossy().into_owned());
        let all = array_spec(&(0..self.runs).collect::<Vec<_>>(), self.options.max_parallel);
        let mut s = String::new();
        let _ = writeln!(s, "#!/bin/bash");
        let _ =
            writeln!(s, "# pigoal sweep {dir}: {} runs, one array task per line of manifest.tsv.", self.runs);
        let _ =
            writeln!(s, "# Task I runs `pigoal sweep task {dir} I`, i.e. `pigoal train --resume` into the");
        let _ = writeln!(
            s,
            "# run directory of manifest line I, and records how it ended in that run's status.json."
        );
        let _ = writeln!(s, "# A requeued or restarted task resumes from the run's newest checkpoint.");
        let _ = writeln!(s, "# By hand: sbatch {dir}/sweep.sbatch  (or --array=3,5 for some runs only)");
        let _ = writeln!(s, "#SBATCH --job-name=pigoal-{name}");
        let _ = writeln!(s, "#SBATCH --array={all}");
        let _ = writeln!(s, "#SBATCH --output={dir}/slurm/%A_%a.out");
        let _ = writeln!(s, "#SBATCH --open-mode=append");
        let _ = writeln!(s, "#SBATCH --requeue");
        for flag in self.options.as_flags() {
            let _ = writeln!(s, "#SBATCH {flag}");
        }
        let _ = writeln!(s, "set -euo pipefail");
        let _ = writeln!(s, "PIGOAL=${{PIGOAL:-{}}}", shell_quote(&self.pigoal.display().to_string()));
        let _ = writeln!(s, "# The networks use the CPUs Slurm gave the task.");
        let _ = writeln!(s, "export RAYON_NUM_THREADS=${{SLURM_CPUS_PER_TASK:-1}}");
        let _ = writeln!(
            s,
            "exec \"$PIGOAL\" sweep task {} \"$SLURM_ARRAY_TASK_ID\" --device {}",
            shell_quote(&dir),
            self.device
        );
        Ok(s)
    }
}

/// Single quotes where a word needs them.
fn shell_quote(word: &str) -> String {
    if !word.is_empty() && word.chars().all(|c| c.is_ascii_alphanumeric() || "/._-+=:,@".contains(c)) {
        word.to_string()
    } else {
        format!("'{}'", word.replace('\'', r"'\''"))
    }
}

/// Slurm's `--array` value for these indices: ranges joined by commas, then `%K`.
pub fn array_spec(indices: &[usize], max_parallel: Option<usize>) -> String {
    let mut sorted = indices.to_vec();
    sorted.sort_unstable();
    sorted.dedup();
    let mut parts: Vec<String> = Vec::new();
    let mut i = 0;
    while i < sorted.len() {
        let mut j = i;
        while j + 1 < sorted.len() && sorted[j + 1] == sorted[j] + 1 {
            j += 1;
        }
        parts.push(if i == j { sorted[i].to_string() } else { format!("{}-{}", sorted[i], sorted[j]) });
        i = j + 1;
    }
    let mut spec = parts.join(",");
    if let Some(k) = max_parallel {
        let _ = write!(spec, "%{k}");
    }
    spec
}

/// Why a sweep cannot go to Slurm: a flag Slurm cannot take, Slurm's own refusal, or the
/// sweep's record of its submissions.
#[derive(Debug, thiserror::Error)]
pub enum SlurmError {
    /// A Slurm flag or the sweep directory cannot be written into a script: the message names
    /// the value and what is accepted.
    #[error("{0}")]
    Invalid(String),
    /// The command is not installed here.
    #[error(
        "{0} was not found on PATH: run on a machine with Slurm's client commands (a login node), or use --backend local"
    )]
    NotInstalled(&'static str),
    /// It ran and refused: its exit status and what it printed.
    #[error("{command} said: {message}")]
    Refused { command: &'static str, message: String },
    /// `slurm/jobs.tsv` has a row that is not a submission.
    #[error("{}: '{line}' is not a submission row", path.display())]
    Submissions { path: PathBuf, line: String },
    #[error(transparent)]
    File(#[from] FileError),
}

/// Runs a Slurm command and returns its standard output.
fn slurm(command: &'static str, args: &[String]) -> Result<String, SlurmError> {
    let output = Command::new(command).args(args).output().map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => SlurmError::NotInstalled(command),
        _ => SlurmError::Refused { command, message: e.to_string() },
    })?;
    if output.status.success() {
        return Ok(String::from_utf8_lossy(&output.stdout).into_owned());
    }
    let said = String::from_utf8_lossy(&output.stderr);
    let said: Vec<&str> = said.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
    let code = output.status.code().map_or("a signal".to_string(), |c| format!("status {c}"));
    let message = if said.is_empty() { format!("nothing (exit {code})") } else { said.join(" / ") };
    Err(SlurmError::Refused { command, message })
}

/// Submits the script as an array over `indices`; returns the job id. `options` given here
/// override the script's own (a resubmission with a longer `--time`, say).
pub fn submit(
    script: &Path,
    indices: &[usize],
    max_parallel: Option<usize>,
    options: &SlurmOptions,
) -> Result<String, SlurmError> {
    let mut args = vec!["--parsable".to_string(), format!("--array={}", array_spec(indices, max_parallel))];
    args.extend(options.as_flags());
    args.push(script.display().to_string());
    let out = slurm("sbatch", &args)?;
    // `--parsable` prints "JOB" or "JOB;CLUSTER".
    let job = out.trim().split(';').next().unwrap_or_default().to_string();
    if job.is_empty() || !job.chars().all(|c| c.is_ascii_digit()) {
        return Err(SlurmError::Refused {
            command: "sbatch",
            message: format!("no job id in '{}'", out.trim()),
        });
    }
    Ok(job)
}

/// What Slurm says of one array task: its word (PENDING, RUNNING, COMPLETED, FAILED,
/// CANCELLED, TIMEOUT, …) and the run state that word means.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TaskState {
    /// `Queued`, `Running`, or, once the task has ended, `Finished` (COMPLETED) or `Failed`.
    pub state: RunState,
    pub word: String,
}

impl TaskState {
    fn from_slurm(word: &str) -> Self {
        let state = match word {
            "PENDING" | "REQUEUED" | "REQUEUE_HOLD" | "REQUEUE_FED" | "RESV_DEL_HOLD" => RunState::Queued,
            "RUNNING" | "COMPLETING" | "CONFIGURING" | "SIGNALING" | "STAGE_OUT" | "RESIZING"
            | "SUSPENDED" | "STOPPED" => RunState::Running,
            "COMPLETED" => RunState::Finished,
            _ => RunState::Failed,
        };
        TaskState { state, word: word.to_string() }
    }

    /// Whether Slurm still has the task to run: queued or running.
    pub fn is_active(&self) -> bool {
        matches!(self.state, RunState::Queued | RunState::Running)
    }
}

/// The state of every task of these jobs that Slurm still knows, by array index; where a run
/// was submitted more than once, the latest job's word counts. Jobs Slurm has forgotten
/// (older than its `MinJobAge`) are left out.
pub fn task_states(jobs: &[Submission]) -> Result<BTreeMap<usize, TaskState>, SlurmError> {
    let mut states = BTreeMap::new();
    for job in jobs {
        let args: Vec<String> =
            ["-h", "-r", "-t", "all", "-j", &job.job, "-o", "%K %T"].iter().map(|s| s.to_string()).collect();
        let out = match slurm("squeue", &args) {
            Ok(out) => out,
            Err(SlurmError::Refused { message, .. }) if message.contains("Invalid job id") => continue,
            Err(e) => return Err(e),
        };
        for line in out.lines() {
            let mut words = line.split_whitespace();
            if let (Some(index), Some(state)) = (words.next(), words.next())
                && let Ok(index) = index.parse::<usize>()
            {
                states.insert(index, TaskState::from_slurm(state));
            }
        }
    }
    Ok(states)
}

/// One submission of a sweep's array.
#[derive(Clone, Debug, PartialEq)]
pub struct Submission {
    pub job: String,
    /// The array indices, as `--array` had them.
    pub array: String,
    /// Seconds since the Unix epoch.
    pub submitted: u64,
}

const JOBS_HEADER: &str = "job\tarray\tsubmitted";

pub fn jobs_path(sweep_dir: &Path) -> PathBuf {
    sweep_dir.join("slurm").join("jobs.tsv")
}

/// The sweep's submissions, oldest first; none when it was never submitted to Slurm.
pub fn read_submissions(sweep_dir: &Path) -> Result<Vec<Submission>, SlurmError> {
    let path = jobs_path(sweep_dir);
    let text = match fs::read_to_string(&path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(source) => return Err(FileError { action: "read", path, source }.into()),
    };
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|line| {
            let cells: Vec<&str> = line.split('\t').collect();
            match cells[..] {
                [job, array, submitted] => Ok(Submission {
                    job: job.to_string(),
                    array: array.to_string(),
                    submitted: submitted.parse().unwrap_or(0),
                }),
                _ => Err(SlurmError::Submissions { path: path.clone(), line: line.to_string() }),
            }
        })
        .collect()
}

/// Adds a submission to `slurm/jobs.tsv` (rewritten whole, atomically).
pub fn record_submission(sweep_dir: &Path, submission: &Submission) -> Result<(), SlurmError> {
    let mut all = read_submissions(sweep_dir)?;
    all.push(submission.clone());
    let mut text = format!("{JOBS_HEADER}\n");
    for s in &all {
        let _ = writeln!(text, "{}\t{}\t{}", s.job, s.array, s.submitted);
    }
    let path = jobs_path(sweep_dir);
    Ok(write_atomically(&path, text.as_bytes()).map_err(FileError::of("write", &path))?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_specs_join_ranges_and_limit_parallel_tasks() {
        assert_eq!(array_spec(&[0, 1, 2, 3], None), "0-3");
        assert_eq!(array_spec(&[5, 0, 1, 3, 7, 8, 9], Some(4)), "0-1,3,5,7-9%4");
        assert_eq!(array_spec(&[2], None), "2");
    }

    #[test]
    fn options_are_checked_by_flag() {
        let ok = SlurmOptions {
            time: Some("1-02:00:00".into()),
            partition: Some("gpu".into()),
            gres: Some("gpu:1".into()),
            cpus_per_task: Some(2),
            max_parallel: Some(8),
            extra: vec!["--mem=8G".into()],
        };
        assert!(ok.validate().is_ok());
        for time in ["30", "30:00", "02:00:00", "1-2", "1-2:30"] {
            assert!(is_slurm_time(time), "{time}");
        }
        let bad = |o: SlurmOptions| o.validate().unwrap_err().to_string();
        assert!(bad(SlurmOptions { time: Some("2h".into()), ..ok.clone() }).starts_with("--time '2h'"));
        assert!(
            bad(SlurmOptions { partition: Some("a b".into()), ..ok.clone() })
                .starts_with("--partition 'a b'")
        );
        assert!(bad(SlurmOptions { max_parallel: Some(0), ..ok.clone() }).starts_with("--max-parallel 0"));
        assert!(
            bad(SlurmOptions { extra: vec!["mem=8G".into()], ..ok }).starts_with("--sbatch-arg 'mem=8G'")
        );
    }

    #[test]
    fn the_script_runs_the_task_of_its_index_with_the_options() {
        let array = JobArray {
            sweep_dir: "/scratch/sw".into(),
            pigoal: "/opt/pigoal bin/pigoal".into(),
            device: "flex".into(),
            runs: 6,
            options: SlurmOptions {
                time: Some("01:00:00".into()),
                max_parallel: Some(2),
                ..Default::default()
            },
        };
        let script = array.script().unwrap();
        assert!(script.starts_with("#!/bin/bash\n"));
        for line in [
            "#SBATCH --array=0-5%2",
            "#SBATCH --time=01:00:00",
            "#SBATCH --output=/scratch/sw/slurm/%A_%a.out",
            "PIGOAL=${PIGOAL:-'/opt/pigoal bin/pigoal'}",
            "exec \"$PIGOAL\" sweep task /scratch/sw \"$SLURM_ARRAY_TASK_ID\" --device flex",
        ] {
            assert!(script.lines().any(|l| l == line), "{line} not in\n{script}");
        }
        let spaced = JobArray { sweep_dir: "/a b".into(), ..array };
        assert!(spaced.script().unwrap_err().to_string().contains("white space"));
    }

    #[test]
    fn slurm_words_map_to_queued_running_and_ended() {
        assert_eq!(TaskState::from_slurm("PENDING").state, RunState::Queued);
        assert_eq!(TaskState::from_slurm("RUNNING").state, RunState::Running);
        assert_eq!(TaskState::from_slurm("COMPLETED").state, RunState::Finished);
        assert_eq!(
            TaskState::from_slurm("CANCELLED"),
            TaskState { state: RunState::Failed, word: "CANCELLED".into() }
        );
        assert!(!TaskState::from_slurm("TIMEOUT").is_active());
        assert!(TaskState::from_slurm("REQUEUED").is_active());
    }

    #[test]
    fn submissions_append_and_read_back() {
        let dir = tempfile::tempdir().unwrap();
        assert!(read_submissions(dir.path()).unwrap().is_empty());
        fs::create_dir_all(dir.path().join("slurm")).unwrap();
        let first = Submission { job: "41".into(), array: "0-3".into(), submitted: 7 };
        let second = Submission { job: "42".into(), array: "2".into(), submitted: 9 };
        record_submission(dir.path(), &first).unwrap();
        record_submission(dir.path(), &second).unwrap();
        assert_eq!(read_submissions(dir.path()).unwrap(), [first, second]);
    }
}
