//! The local launcher of a sweep: its runs as separate `pigoal train` processes, `jobs` at a
//! time with the cores shared out between them, and [`train_one`], the step that both this
//! launcher and a Slurm array task (`pigoal sweep task`) take for one run.
//!
//! A process per run keeps one run's crash, NaN or exhausted memory from taking the others
//! down, and makes a local sweep and a cluster's job array the same sequence of `pigoal train
//! --config RUN/config.toml --out RUN --resume` calls on the same files.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use crate::sweep::{PlannedRun, SweepDir};

/// How a run's `pigoal train` failed.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{reason}")]
pub struct RunFailure {
    /// Its exit status; `None` when a signal ended it or it never started.
    pub exit_code: Option<i32>,
    /// One line: the exit status and the last lines of the run's log, or what kept it from
    /// starting.
    pub reason: String,
    /// The system's error where the run could not start (its log or the executable).
    #[source]
    pub cause: Option<pigoal_envs::Cause>,
    /// It stopped on a signal the sweep forwarded, with a checkpoint: it resumes, it did not
    /// fail.
    pub interrupted: bool,
}

impl RunFailure {
    /// The reason with the cause beneath it, on one line.
    pub fn message(&self) -> String {
        pigoal_envs::with_causes(self)
    }
}

/// What the launcher tells as runs start and end (the command line shows it as progress).
pub trait LaunchObserver: Sync {
    fn started(&self, run: &PlannedRun);
    /// `seconds`: how long the run's process ran.
    fn ended(&self, run: &PlannedRun, seconds: f64, outcome: Result<(), &RunFailure>);
    /// The signal to stop on, once one was caught: it is forwarded to the runs going on, which
    /// checkpoint and stop, and no further run starts.
    fn stop(&self) -> Option<i32> {
        None
    }
}

/// Runs a sweep's runs here, `jobs` at a time.
#[derive(Clone, Debug)]
pub struct Launcher {
    /// The `pigoal` executable each run is a `train` of.
    pub pigoal: PathBuf,
    /// The `--device` of every run.
    pub device: String,
    pub jobs: usize,
    /// `RAYON_NUM_THREADS` of each run; `None` leaves the variable as this process has it.
    pub threads: Option<usize>,
}

impl Launcher {
    /// Runs (or resumes) every run of `runs`, in order, `jobs` at a time, and returns the ones
    /// that failed, in the same order. One run's failure does not stop the others.
    pub fn run(
        &self,
        sweep: &SweepDir,
        runs: &[&PlannedRun],
        observer: &impl LaunchObserver,
    ) -> Vec<(PlannedRun, RunFailure)> {
        let next = AtomicUsize::new(0);
        let failures = Mutex::new(Vec::new());
        std::thread::scope(|scope| {
            for _ in 0..self.jobs.min(runs.len()) {
                scope.spawn(|| {
                    while observer.stop().is_none() {
                        let index = next.fetch_add(1, Ordering::SeqCst);
                        let Some(&run) = runs.get(index) else { break };
                        observer.started(run);
                        let began = Instant::now();
                        let stop = || observer.stop();
                        let outcome = train_one(&self.pigoal, sweep, run, &self.device, self.threads, &stop);
                        observer.ended(run, began.elapsed().as_secs_f64(), outcome.as_ref().map(|_| ()));
                        if let Err(failure) = outcome {
                            failures.lock().unwrap_or_else(|p| p.into_inner()).push((index, failure));
                        }
                    }
                });
            }
        });
        let mut failures = failures.into_inner().unwrap_or_else(|p| p.into_inner());
        failures.sort_by_key(|(index, _)| *index);
        failures.into_iter().map(|(index, failure)| (runs[index].clone(), failure)).collect()
    }
}

/// The threads each of `jobs` runs at a time gets on this machine (see [`share_cores`]);
/// `None` where `RAYON_NUM_THREADS` is set, which the runs then inherit.
pub fn threads_per_run(jobs: usize) -> Option<usize> {
    if std::env::var_os("RAYON_NUM_THREADS").is_some() {
        return None;
    }
    Some(share_cores(cores(), jobs))
}

/// The cores shared out between `jobs` runs, at least one each (`bench/sweep-threads.sh`
/// measured one thread per run 5% faster than two at `--jobs 2` on 2 cores).
pub fn share_cores(cores: usize, jobs: usize) -> usize {
    (cores / jobs.max(1)).max(1)
}

/// The cores this process may use.
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Runs (or resumes) one run as its own `pigoal train` process, its output appended to the
/// run's `train.log`. A failure is recorded in the run's `status.json` with the exit status,
/// where the process could not say so itself. `stop` is asked while the run goes on: the
/// signal it names is forwarded to the run once, and the run, which checkpoints and stops on
/// it, is waited for.
pub fn train_one(
    pigoal: &Path,
    sweep: &SweepDir,
    run: &PlannedRun,
    device: &str,
    threads: Option<usize>,
    stop: &dyn Fn() -> Option<i32>,
) -> Result<(), RunFailure> {
    let run_dir = sweep.run_dir(run);
    let failure = |reason: String, cause: std::io::Error| RunFailure {
        exit_code: None,
        reason,
        cause: Some(pigoal_envs::Cause::new(cause)),
        interrupted: false,
    };
    let log_path = run_dir.log_path();
    let log = fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .map_err(|e| failure(format!("cannot open {}", log_path.display()), e))?;
    let log_err = log.try_clone().map_err(|e| failure(format!("cannot share {}", log_path.display()), e))?;
    let mut train = Command::new(pigoal);
    if let Some(threads) = threads {
        train.env("RAYON_NUM_THREADS", threads.to_string());
    }
    // Its own process group: a terminal's Ctrl-C reaches the sweep alone, which forwards it
    // once (a second signal would end the run without its checkpoint).
    #[cfg(unix)]
    std::os::unix::process::CommandExt::process_group(&mut train, 0);
    let mut child = train
        .arg("train")
        .arg("--config")
        .arg(run_dir.config_path())
        .arg("--out")
        .arg(run_dir.path())
        .arg("--resume")
        .arg("--device")
        .arg(device)
        .stdin(Stdio::null())
        .stdout(log)
        .stderr(log_err)
        .spawn()
        .map_err(|e| failure(format!("cannot start {}", pigoal.display()), e))?;
    let mut forwarded = None;
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) => {}
            Err(e) => return Err(failure(format!("cannot wait for {}", pigoal.display()), e)),
        }
        if forwarded.is_none()
            && let Some(signal) = stop()
        {
            forward(&child, signal);
            forwarded = Some(signal);
        }
        std::thread::sleep(POLL);
    };
    if status.success() {
        return Ok(());
    }
    if let Some(signal) = forwarded
        && status.code() == Some(128 + signal)
    {
        let reason =
            format!("interrupted by signal {signal} with a checkpoint; the sweep run again resumes it");
        return Err(RunFailure { exit_code: status.code(), reason, cause: None, interrupted: true });
    }
    if let Some(signal) = forwarded
        && ended_by(&status) == Some(signal)
    {
        // The signal came before the run's handler was in place: it stopped where it stood,
        // which is its last checkpoint.
        if let Err(e) = run_dir.record_interrupted(signal) {
            eprintln!("warning: cannot record the interruption in {}: {e}", run_dir.status_path().display());
        }
        let reason = format!("interrupted by signal {signal} as it started; the sweep run again resumes it");
        return Err(RunFailure { exit_code: None, reason, cause: None, interrupted: true });
    }
    let tail = fs::read_to_string(&log_path).unwrap_or_default();
    let last: Vec<&str> = tail.lines().rev().take(3).collect();
    let code = status.code().map_or("a signal".to_string(), |c| format!("status {c}"));
    let reason = format!(
        "exit {code}; log {}: {}",
        log_path.display(),
        last.into_iter().rev().collect::<Vec<_>>().join(" / ")
    );
    let said = tail.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("nothing");
    if let Err(e) = run_dir.record_exit(status.code(), &format!("pigoal train ended with {code}: {said}")) {
        eprintln!("warning: cannot record the failure in {}: {e}", run_dir.status_path().display());
    }
    Err(RunFailure { exit_code: status.code(), reason, cause: None, interrupted: false })
}

/// How often a running run is checked for its end and for a signal to forward.
const POLL: std::time::Duration = std::time::Duration::from_millis(50);

/// The signal that ended a process, where one did.
fn ended_by(status: &std::process::ExitStatus) -> Option<i32> {
    #[cfg(unix)]
    {
        std::os::unix::process::ExitStatusExt::signal(status)
    }
    #[cfg(not(unix))]
    {
        let _ = status;
        None
    }
}

/// Sends `signal` to the run `child`.
fn forward(child: &std::process::Child, signal: i32) {
    #[cfg(unix)]
    // SAFETY: kill(2) on our own child's PID, which stays ours (running or a zombie) until we
    // wait for it.
    unsafe {
        libc::kill(child.id() as libc::pid_t, signal);
    }
    #[cfg(not(unix))]
    let _ = (child, signal);
}

#[cfg(all(test, unix))]
mod tests {
    use std::os::unix::fs::PermissionsExt;

    use super::*;
    use crate::RunState;
    use crate::sweep::SweepSpec;

    /// A stand-in for `pigoal train`: it logs its threads and device, fails (exit 3) for the
    /// run of seed 1, and writes a finished status for the others.
    const FAKE_PIGOAL: &str = r#"#!/bin/sh
out=$5
echo "threads=${RAYON_NUM_THREADS:-unset} device=$8 resume=$6"
case "$out" in
  *-s1) echo "loss td became NaN at step 40"; exit 3 ;;
esac
printf '{"state":"finished","env_steps":10,"updated":0}' > "$out/status.json"
"#;

    #[derive(Default)]
    struct Seen {
        started: Mutex<Vec<String>>,
        ended: Mutex<Vec<(String, bool)>>,
    }

    impl LaunchObserver for Seen {
        fn started(&self, run: &PlannedRun) {
            self.started.lock().unwrap().push(run.name.clone());
        }

        fn ended(&self, run: &PlannedRun, seconds: f64, outcome: Result<(), &RunFailure>) {
            assert!(seconds >= 0.0);
            self.ended.lock().unwrap().push((run.name.clone(), outcome.is_ok()));
        }
    }

    fn sweep_of_three(dir: &Path) -> (SweepDir, Vec<PlannedRun>) {
        let spec = SweepSpec {
            envs: vec!["object-manipulation".into()],
            presets: vec!["tiny".into()],
            methods: vec![pigoal_agents::Method::Dqn],
            seeds: vec![0, 1, 2],
            ..SweepSpec::default()
        };
        let runs = spec.runs();
        let configs: Vec<_> = runs.iter().map(|r| spec.config_of(r).unwrap()).collect();
        let sweep = SweepDir::new(dir.join("sweep"));
        sweep.prepare(&runs, &configs).unwrap();
        (sweep, runs)
    }

    /// Held through each test that writes a stand-in or starts runs. Linux refuses to execute
    /// a file that any process holds open for writing ("Text file busy"), and a child forked by
    /// another test's thread holds a copy of every descriptor open at that moment until its own
    /// exec: a stand-in written while another test starts a run could then not be started.
    fn one_test_at_a_time() -> std::sync::MutexGuard<'static, ()> {
        static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());
        SERIAL.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// The stand-in `script` as an executable `name` in `dir`.
    fn stand_in(dir: &Path, name: &str, script: &str) -> PathBuf {
        let path = dir.join(name);
        fs::write(&path, script).unwrap();
        fs::set_permissions(&path, fs::Permissions::from_mode(0o755)).unwrap();
        path
    }

    fn fake_pigoal(dir: &Path) -> PathBuf {
        stand_in(dir, "fake-pigoal", FAKE_PIGOAL)
    }

    #[test]
    fn every_run_is_launched_and_a_failure_is_recorded_without_stopping_the_others() {
        let _serial = one_test_at_a_time();
        let dir = tempfile::tempdir().unwrap();
        let (sweep, runs) = sweep_of_three(dir.path());
        let launcher =
            Launcher { pigoal: fake_pigoal(dir.path()), device: "cpu".into(), jobs: 2, threads: Some(3) };
        let seen = Seen::default();
        let failures = launcher.run(&sweep, &runs.iter().collect::<Vec<_>>(), &seen);

        let mut started = seen.started.into_inner().unwrap();
        started.sort();
        assert_eq!(started, runs.iter().map(|r| r.name.clone()).collect::<Vec<_>>());
        assert_eq!(seen.ended.into_inner().unwrap().iter().filter(|(_, ok)| !ok).count(), 1);

        assert_eq!(failures.len(), 1);
        let (failed, failure) = &failures[0];
        assert_eq!(failed, &runs[1]);
        assert_eq!(failure.exit_code, Some(3));
        assert!(failure.reason.starts_with("exit status 3; log "), "{}", failure.reason);
        assert!(failure.reason.ends_with("loss td became NaN at step 40"), "{}", failure.reason);

        let status = sweep.run_dir(&runs[1]).read_status().unwrap();
        assert_eq!((status.state, status.exit_code), (RunState::Failed, Some(3)));
        assert!(status.error.unwrap().contains("loss td became NaN"));
        assert_eq!(sweep.state(&runs[0]), RunState::Finished);
        assert_eq!(sweep.state(&runs[2]), RunState::Finished);
        let log = fs::read_to_string(sweep.run_dir(&runs[0]).log_path()).unwrap();
        assert_eq!(log.trim(), "threads=3 device=cpu resume=--resume");
    }

    #[test]
    fn a_missing_executable_fails_each_run_with_the_reason() {
        let _serial = one_test_at_a_time();
        let dir = tempfile::tempdir().unwrap();
        let (sweep, runs) = sweep_of_three(dir.path());
        let missing = dir.path().join("no-such-pigoal");
        let error = train_one(&missing, &sweep, &runs[0], "cpu", None, &|| None).unwrap_err();
        assert_eq!(error.exit_code, None);
        assert!(error.reason.starts_with("cannot start ") && error.reason.contains("no-such-pigoal"));
    }

    /// A stand-in for a long `pigoal train` that checkpoints and stops on SIGTERM, as the real
    /// one does (exit 143, status "interrupted").
    const PATIENT_PIGOAL: &str = r#"#!/bin/sh
out=$5
trap 'kill $pid; printf "{\"state\":\"interrupted\",\"env_steps\":8,\"updated\":0}" > "$out/status.json"; exit 143' TERM
sleep 60 & pid=$!
wait $pid
"#;

    /// Stops with SIGTERM once two runs have started.
    #[derive(Default)]
    struct StopAfterTwo {
        started: Mutex<Vec<String>>,
    }

    impl LaunchObserver for StopAfterTwo {
        fn started(&self, run: &PlannedRun) {
            self.started.lock().unwrap().push(run.name.clone());
        }

        fn ended(&self, _: &PlannedRun, _: f64, _: Result<(), &RunFailure>) {}

        fn stop(&self) -> Option<i32> {
            (self.started.lock().unwrap().len() >= 2).then_some(libc::SIGTERM)
        }
    }

    #[test]
    fn a_signal_is_forwarded_to_the_running_runs_which_are_waited_for_and_no_other_starts() {
        let _serial = one_test_at_a_time();
        let dir = tempfile::tempdir().unwrap();
        let (sweep, runs) = sweep_of_three(dir.path());
        let pigoal = stand_in(dir.path(), "patient-pigoal", PATIENT_PIGOAL);
        let launcher = Launcher { pigoal, device: "cpu".into(), jobs: 2, threads: None };
        let began = Instant::now();
        let failures = launcher.run(&sweep, &runs.iter().collect::<Vec<_>>(), &StopAfterTwo::default());
        assert!(began.elapsed().as_secs() < 30, "the runs stopped on the signal, not after their minute");
        assert_eq!(failures.len(), 2);
        for (run, failure) in &failures {
            // 143 where the run's handler caught the signal; none where it came first.
            assert!(
                failure.interrupted && matches!(failure.exit_code, Some(143) | None),
                "{}: {}",
                run.name,
                failure.reason
            );
            assert_eq!(sweep.state(run), RunState::Interrupted);
        }
        let started: Vec<&PlannedRun> = failures.iter().map(|(run, _)| run).collect();
        let never = runs.iter().find(|run| !started.contains(run)).unwrap();
        assert_eq!(sweep.state(never), RunState::Pending, "no run starts after the signal");
    }

    /// A `pigoal train` that the signal reaches before its handler is in place.
    const UNGUARDED_PIGOAL: &str = "#!/bin/sh\nexec sleep 60\n";

    #[test]
    fn a_run_the_signal_ends_before_its_handler_is_interrupted_not_failed() {
        let _serial = one_test_at_a_time();
        let dir = tempfile::tempdir().unwrap();
        let (sweep, runs) = sweep_of_three(dir.path());
        let pigoal = stand_in(dir.path(), "unguarded-pigoal", UNGUARDED_PIGOAL);
        let stop = || Some(libc::SIGTERM);
        let failure = train_one(&pigoal, &sweep, &runs[0], "cpu", None, &stop).unwrap_err();
        assert!(failure.interrupted && failure.exit_code.is_none(), "{}", failure.reason);
        let status = sweep.run_dir(&runs[0]).read_status().unwrap();
        assert_eq!(status.state, RunState::Interrupted);
        assert!(status.error.unwrap().contains("resumes from its last checkpoint"));
    }

    #[test]
    fn cores_are_shared_out_with_at_least_one_each() {
        assert_eq!(share_cores(16, 4), 4);
        assert_eq!(share_cores(2, 2), 1);
        assert_eq!(share_cores(2, 8), 1);
        assert_eq!(share_cores(3, 2), 1);
        assert_eq!(share_cores(8, 0), 8);
    }
}
