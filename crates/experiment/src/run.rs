//! A run from start to finish, owned here so that `pigoal train` (and through it every run of
//! `pigoal sweep`), the examples and the Python API take one and the same way through it:
//!
//! 1. [`Run::open`] claims each run directory under its lock, checks it against the request
//!    (fresh, resumable from a checkpoint, or finished) without writing anything, builds the
//!    training (afresh, pre-training ψ where asked, or from the checkpoints), and only then
//!    writes the first files. A start that fails on any input leaves nothing behind: the
//!    directories it made go again.
//! 2. [`Run::train`] trains, writing each run's metrics.csv, TensorBoard events,
//!    evaluations.jsonl, checkpoints and status.json as it goes, and tells the caller's
//!    [`RunWatcher`] of every row and step; the watcher says when to stop.
//! 3. The run ends [`Ended::Finished`], [`Ended::Interrupted`] (each run checkpointed where it
//!    stopped, so that resuming continues it) or failed (its status says why).
//!
//! Several runs of one method and world train as one computation (a group of seeds), each into
//! its own directory, each writing what it would write alone.

use std::fs;
use std::io::BufWriter;
use std::path::PathBuf;
use std::sync::Arc;

use burn::tensor::Device;
use pigoal_envs::{ConfigError, GoalMdp, GoalPool, World};

use crate::FileError;
use crate::checkpoint::{Checkpoint, CheckpointError, ResumeError};
use crate::evaluate::Evaluation;
use crate::metrics::{MetricsRow, MetricsWriter, metrics_header};
use crate::run_config::{RunConfig, RunConfigError};
use crate::run_dir::{
    EvaluationRecord, LockError, Provenance, RunDir, RunFilesError, RunLock, RunState, this_machine,
    unix_now, write_atomically,
};
use crate::tensorboard::{EventWriter, row_scalars};
use crate::train::{Observer, PretrainSummary, TrainError, Training};

/// What to run: each run's configuration and directory (several: a group trained as one
/// computation), whether to continue runs that have started, where the networks run, and who
/// asked, for each run's provenance.json.
pub struct RunRequest {
    pub runs: Vec<(RunConfig, RunDir)>,
    /// Continue a run from its last checkpoint (start it if it has none); without it, a
    /// directory that holds a run is refused.
    pub resume: bool,
    pub device: Device,
    pub origin: Origin,
}

/// The program that starts a run, as its provenance.json records it.
#[derive(Clone, Debug)]
pub struct Origin {
    pub pigoal_version: String,
    pub git_commit: String,
    /// The command line, or what stands for it (a Python call).
    pub command: Vec<String>,
}

/// Why a run could not start, or failed while it trained.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Lock(#[from] LockError),
    /// A fresh start asked of a directory that holds a run.
    #[error("{} holds a run already: add --resume to continue it, or choose another --out", dir.display())]
    HoldsRun { dir: PathBuf },
    #[error(
        "{} belongs to a different config: its {difference} here (accepted: the run's own config, or another --out)",
        dir.display()
    )]
    DifferentConfig { dir: PathBuf, difference: String },
    /// A group whose runs would not start at one step: some resume, others do not.
    #[error(
        "{} is {}, beside runs that resume from a checkpoint: resume the runs of this group one by one (--seed)",
        dir.display(),
        if *finished { "finished" } else { "not started" }
    )]
    MixedGroup { dir: PathBuf, finished: bool },
    #[error(transparent)]
    Config(#[from] RunConfigError),
    #[error(transparent)]
    World(#[from] ConfigError),
    #[error(transparent)]
    Resume(#[from] ResumeError),
    #[error(transparent)]
    Files(#[from] RunFilesError),
    #[error(transparent)]
    Train(#[from] TrainError),
    #[error("cannot write {}", path.display())]
    Write { path: PathBuf, source: std::io::Error },
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

impl RunError {
    /// Whether the run exists but cannot be continued as it is: its checkpoints are corrupt or
    /// foreign, or its files disagree with its checkpoint.
    pub fn cannot_resume(&self) -> bool {
        match self {
            RunError::Resume(_) | RunError::Files(_) => true,
            RunError::Train(error) => error.cannot_resume(),
            _ => false,
        }
    }

    /// The failure of the machine beneath the error, if it is one.
    pub fn io(&self) -> Option<&std::io::Error> {
        match self {
            RunError::Io(error) | RunError::Write { source: error, .. } => Some(error),
            RunError::Train(TrainError::Io(error)) => Some(error),
            _ => None,
        }
    }
}

/// What the caller of [`Run::train`] sees while it trains, and what it says back.
pub trait RunWatcher {
    /// Seed `seed`'s metrics row, once it is written.
    fn row(&mut self, _seed: usize, _row: &MetricsRow) {}
    /// The environment steps done so far, after every step.
    fn progress(&mut self, _env_steps: usize) {}
    /// Why the run should stop now (a signal, an interrupt in Python), asked between steps;
    /// `None` to go on.
    fn stop(&self) -> Option<String> {
        None
    }
}

/// A watcher that watches nothing and never stops the run.
pub struct Unwatched;

impl RunWatcher for Unwatched {}

/// How a run's training ended, where it did not fail.
#[derive(Debug, PartialEq)]
pub enum Ended {
    Finished,
    /// Stopped between steps at `step` because the watcher said `message`'s reason; each run
    /// is checkpointed there and its status says `message`.
    Interrupted {
        step: usize,
        message: String,
    },
}

/// What [`Run::open`] found.
pub enum Opened<W: World = GoalMdp> {
    /// Every run was finished already: nothing to resume. Nothing was written.
    Finished(Vec<RunDir>),
    Ready(Box<Run<W>>),
}

/// One run, or a group of runs trained as one computation, from its directories' claim to its
/// end; the directories stay locked while it lives.
pub struct Run<W: World = GoalMdp> {
    training: Training<W>,
    world: Arc<W>,
    configs: Vec<RunConfig>,
    dirs: Vec<RunDir>,
    pretrained: Option<PretrainSummary>,
    _locks: Vec<RunLock>,
}

impl Run<GoalMdp> {
    /// Opens the runs of `request` on the benchmark their configuration names.
    pub fn open(request: RunRequest) -> Result<Opened, RunError> {
        Self::open_with(request, |config| Ok(config.env.build()?))
    }
}

impl<W: World> Run<W> {
    /// Opens the runs of `request` on the world `world` builds from the first run's
    /// configuration (one's own world, as crates/experiment/examples/point_room.rs: the
    /// configuration's `[env]` table is then the caller's to read or to ignore). The world is
    /// built only once every directory has been checked.
    pub fn open_with(
        request: RunRequest,
        world: impl FnOnce(&RunConfig) -> Result<Arc<W>, RunError>,
    ) -> Result<Opened<W>, RunError> {
        let mut claim = Claim::default();
        let opened = claim.lock(&request.runs).and_then(|()| start(request, world));
        match opened {
            Ok(Some((training, world, configs, dirs, pretrained))) => Ok(Opened::Ready(Box::new(Run {
                training,
                world,
                configs,
                dirs,
                pretrained,
                _locks: claim.locks,
            }))),
            Ok(None) => Ok(Opened::Finished(claim.dirs)),
            Err(error) => {
                claim.abandon();
                Err(error)
            }
        }
    }

    pub fn training(&self) -> &Training<W> {
        &self.training
    }

    pub fn world(&self) -> &Arc<W> {
        &self.world
    }

    /// Each run's configuration, in the group's order.
    pub fn configs(&self) -> &[RunConfig] {
        &self.configs
    }

    /// Each run's directory, in the group's order.
    pub fn dirs(&self) -> &[RunDir] {
        &self.dirs
    }

    /// What pre-training ψ did, where this start pre-trained it (also in pretrain.json).
    pub fn pretrained(&self) -> Option<&PretrainSummary> {
        self.pretrained.as_ref()
    }

    /// Trains to the end of the runs' steps, or until `watcher` says stop, writing every run's
    /// files as it goes. A run that fails has its status say why, and the error is returned.
    pub fn train(&mut self, watcher: &mut impl RunWatcher) -> Result<Ended, RunError> {
        let start = self.training.env_steps();
        let mut files = Vec::new();
        for (dir, config) in self.dirs.iter().zip(&self.configs) {
            files.push(RunFiles::open(dir, config, start)?);
            dir.write_status(RunState::Running, start, None)?;
        }
        let result = self.training.run(&mut Writing { files, watcher: &mut *watcher });
        let step = self.training.env_steps();
        match result {
            Ok(()) => {
                for dir in &self.dirs {
                    dir.write_status(RunState::Finished, step, None)?;
                }
                Ok(Ended::Finished)
            }
            Err(TrainError::Interrupted { step }) => {
                let message = format!(
                    "interrupted at step {step} by {}; `pigoal train --resume` continues it",
                    watcher.stop().unwrap_or_else(|| "request".into())
                );
                for (seed, dir) in self.dirs.iter().enumerate() {
                    self.training.checkpoint(seed).write_into(&dir.checkpoints_dir())?;
                    dir.write_status(RunState::Interrupted, step, Some(message.clone()))?;
                }
                Ok(Ended::Interrupted { step, message })
            }
            Err(error) => {
                let message = pigoal_envs::with_causes(&error);
                for dir in &self.dirs {
                    dir.write_status(RunState::Failed, step, Some(message.clone()))?;
                }
                Err(error.into())
            }
        }
    }
}

/// A started training with its world, configurations, directories and pre-training record.
type Started<W> = (Training<W>, Arc<W>, Vec<RunConfig>, Vec<RunDir>, Option<PretrainSummary>);

/// The run directories this start holds the locks of, and which of them it made.
#[derive(Default)]
struct Claim {
    locks: Vec<RunLock>,
    dirs: Vec<RunDir>,
    made: Vec<PathBuf>,
}

impl Claim {
    /// Locks every run directory (making those that do not exist), or says who holds one.
    fn lock(&mut self, runs: &[(RunConfig, RunDir)]) -> Result<(), RunError> {
        for (_, dir) in runs {
            if !dir.path().exists() {
                self.made.push(dir.path().to_path_buf());
            }
            self.locks.push(dir.lock()?);
            self.dirs.push(dir.clone());
        }
        Ok(())
    }

    /// Undoes a start that failed before writing anything: the directories made for it go
    /// (they hold only their lock file), so the corrected request starts cleanly.
    fn abandon(self) {
        drop(self.locks);
        for dir in &self.made {
            let _ = fs::remove_file(RunDir::new(dir).lock_path());
            let _ = fs::remove_dir(dir);
        }
    }
}

/// Checks every run directory against the request, builds the training, and only then writes
/// the runs' files. `None` when every run is finished.
fn start<W: World>(
    request: RunRequest,
    world: impl FnOnce(&RunConfig) -> Result<Arc<W>, RunError>,
) -> Result<Option<Started<W>>, RunError> {
    let RunRequest { runs, resume, device, origin } = request;
    let mut starts = Vec::new();
    for (config, dir) in &runs {
        starts.push(check(dir, config, resume)?);
    }
    if starts.iter().all(Option::is_none) {
        return Ok(None);
    }
    let (configs, dirs): (Vec<RunConfig>, Vec<RunDir>) = runs.into_iter().unzip();
    let world = world(&configs[0])?;
    if starts.iter().all(|s| matches!(s, Some(Resume::Fresh))) {
        let mut training = Training::group(world.clone(), configs.clone(), device)?;
        let pretrained = training.pretrain()?;
        for (config, dir) in configs.iter().zip(&dirs) {
            write_fresh(dir, config, &origin)?;
        }
        if let Some(summary) = &pretrained {
            let path = dirs[0].path().join("pretrain.json");
            let json = serde_json::to_string_pretty(summary).expect("a summary serialises");
            write_atomically(&path, json.as_bytes()).map_err(|source| RunError::Write { path, source })?;
        }
        return Ok(Some((training, world, configs, dirs, pretrained)));
    }
    let mut checkpoints = Vec::new();
    for (start, dir) in starts.into_iter().zip(&dirs) {
        match start {
            Some(Resume::FromCheckpoint(checkpoint)) => checkpoints.push(*checkpoint),
            _ => {
                let finished = start.is_none();
                return Err(RunError::MixedGroup { dir: dir.path().to_path_buf(), finished });
            }
        }
    }
    let steps: Vec<usize> = checkpoints.iter().map(|c| c.env_steps).collect();
    for ((config, dir), &step) in configs.iter().zip(&dirs).zip(&steps) {
        dir.check_files_until(step, &config.schedule.rows(config.steps, config.agent.num_envs))?;
    }
    let training = Training::resume_group(world.clone(), configs.clone(), device, checkpoints)?;
    for (dir, step) in dirs.iter().zip(steps) {
        dir.truncate_after(step)?;
    }
    Ok(Some((training, world, configs, dirs, None)))
}

/// How a run starts: afresh, or from a checkpoint.
enum Resume {
    Fresh,
    FromCheckpoint(Box<Checkpoint>),
}

/// Checks the run directory against the request, writing nothing: how the run starts, or
/// `None` for a finished run asked to resume. A damaged newest checkpoint gives way to the
/// older one kept, with a warning.
fn check(dir: &RunDir, config: &RunConfig, resume: bool) -> Result<Option<Resume>, RunError> {
    let path = dir.path();
    if !dir.config_path().exists() {
        return Ok(Some(Resume::Fresh));
    }
    if !resume {
        return Err(RunError::HoldsRun { dir: path.to_path_buf() });
    }
    let saved = dir.read_config()?;
    if let Some(difference) = saved.first_difference(config) {
        return Err(RunError::DifferentConfig { dir: path.to_path_buf(), difference });
    }
    if dir.read_status().is_some_and(|s| s.state == RunState::Finished) {
        return Ok(None);
    }
    let mut refused: Vec<CheckpointError> = Vec::new();
    for checkpoint_path in Checkpoint::newest_first(&dir.checkpoints_dir())? {
        match Checkpoint::read(&checkpoint_path) {
            Ok(checkpoint) if !checkpoint.is_of(config) => {
                let foreign = ResumeError::Foreign { checkpoint: checkpoint_path, dir: path.to_path_buf() };
                return Err(foreign.into());
            }
            Ok(checkpoint) => {
                for error in &refused {
                    eprintln!(
                        "warning: {error}; resuming from the older {} instead",
                        checkpoint_path.display()
                    );
                }
                return Ok(Some(Resume::FromCheckpoint(Box::new(checkpoint))));
            }
            Err(error) => refused.push(error),
        }
    }
    let older_too = refused.len() > 1;
    if let Some(newest) = refused.into_iter().next() {
        return Err(ResumeError::NoneReadable { dir: path.to_path_buf(), newest, older_too }.into());
    }
    Ok(Some(Resume::Fresh))
}

/// The files of a run that starts afresh (its directory exists and is locked).
fn write_fresh(dir: &RunDir, config: &RunConfig, origin: &Origin) -> Result<(), RunError> {
    let write = |path: PathBuf, bytes: &[u8]| {
        write_atomically(&path, bytes).map_err(|source| RunError::Write { path, source })
    };
    write(dir.config_path(), config.to_toml().as_bytes())?;
    let provenance = Provenance {
        pigoal_version: origin.pigoal_version.clone(),
        git_commit: origin.git_commit.clone(),
        command: origin.command.clone(),
        started: unix_now(),
        machine: Some(this_machine()),
    };
    let json = serde_json::to_string_pretty(&provenance).expect("provenance serialises");
    write(dir.provenance_path(), json.as_bytes())?;
    write(dir.metrics_path(), (metrics_header(config.method.loss_names()) + "\n").as_bytes())?;
    write(dir.evaluations_path(), b"")
}

/// One run's files, appended to as training reports.
struct RunFiles<'a> {
    dir: &'a RunDir,
    metrics: MetricsWriter<BufWriter<fs::File>>,
    /// TensorBoard's view of the same rows.
    events: EventWriter,
}

impl<'a> RunFiles<'a> {
    fn open(dir: &'a RunDir, config: &RunConfig, start: usize) -> Result<Self, RunError> {
        let metrics = fs::OpenOptions::new().append(true).open(dir.metrics_path())?;
        let events = EventWriter::create(dir.path(), start)
            .map_err(|e| FileError::of("write a TensorBoard file in", dir.path())(e).into_io())?;
        let metrics = MetricsWriter::appending(BufWriter::new(metrics), config.method.loss_names());
        Ok(Self { dir, metrics, events })
    }

    fn write(&mut self, row: &MetricsRow, evaluations: &[(GoalPool, Evaluation)]) -> std::io::Result<()> {
        let naming = |path: PathBuf| move |e: std::io::Error| FileError::of("write", &path)(e).into_io();
        self.metrics.write(row).map_err(naming(self.dir.metrics_path()))?;
        self.events
            .scalars(row.env_steps, &row_scalars(row))
            .map_err(naming(self.events.path().to_path_buf()))?;
        for (pool, evaluation) in evaluations {
            self.dir
                .append_evaluation(&EvaluationRecord::new(row.env_steps, *pool, evaluation))
                .map_err(naming(self.dir.evaluations_path()))?;
        }
        Ok(())
    }
}

/// The training's observer: writes each run's files, then tells the watcher.
struct Writing<'a, 'w, R: RunWatcher> {
    files: Vec<RunFiles<'a>>,
    watcher: &'w mut R,
}

impl<R: RunWatcher> Observer for Writing<'_, '_, R> {
    fn row(
        &mut self,
        seed: usize,
        row: &MetricsRow,
        evaluations: &[(GoalPool, Evaluation)],
    ) -> std::io::Result<()> {
        self.files[seed].write(row, evaluations)?;
        self.watcher.row(seed, row);
        Ok(())
    }

    fn checkpoint<V: World>(&mut self, seed: usize, training: &Training<V>) -> std::io::Result<()> {
        let dir = self.files[seed].dir;
        training.checkpoint(seed).write_into(&dir.checkpoints_dir())?;
        dir.write_status(RunState::Running, training.env_steps(), None)
    }

    fn progress(&mut self, env_steps: usize) {
        self.watcher.progress(env_steps);
    }

    fn stop_requested(&self) -> bool {
        self.watcher.stop().is_some()
    }
}
