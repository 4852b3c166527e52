//! A run directory's configuration and one of its checkpoints, for the commands that work on
//! a saved agent (`eval`, `viz`, `collect --run`).

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use pigoal_experiment::{Checkpoint, RunConfig, RunDir};

/// A saved run, opened.
pub struct SavedRun {
    pub run_dir: RunDir,
    pub config: RunConfig,
    pub checkpoint_path: PathBuf,
    pub checkpoint: Checkpoint,
}

/// Opens the run in `run`, with `checkpoint` or else its newest; refuses a directory that is
/// not a run, a run without checkpoints, and a checkpoint of another run.
pub fn open(run: &Path, checkpoint: Option<PathBuf>) -> Result<SavedRun> {
    let run_dir = RunDir::new(run);
    if !run_dir.config_path().exists() {
        bail!("{} is not a run directory: it has no config.toml", run.display());
    }
    let config = run_dir.read_config()?;
    let checkpoint_path = match checkpoint {
        Some(path) if !path.is_file() => bail!(
            "--checkpoint {}: no such file (accepted: a checkpoint of the run, in {})",
            path.display(),
            run_dir.checkpoints_dir().display()
        ),
        Some(path) => path,
        None => match Checkpoint::latest(&run_dir.checkpoints_dir())? {
            Some(path) => path,
            None => bail!(
                "{} has no checkpoint yet (accepted: a run with one, or --checkpoint FILE)",
                run.display()
            ),
        },
    };
    let checkpoint = Checkpoint::read(&checkpoint_path)?;
    if !checkpoint.is_of(&config) {
        bail!("checkpoint {} belongs to another run than {}", checkpoint_path.display(), run.display());
    }
    Ok(SavedRun { run_dir, config, checkpoint_path, checkpoint })
}
