//! `tensorboard_log`: a model's learning curve as a TensorBoard event file, written by the
//! same writer as `pigoal train`'s (crates/experiment/src/tensorboard.rs), under the same
//! CleanRL tags (`charts/episodic_return`, `losses/td_loss`, …).

use std::path::Path;

use pigoal_experiment::tensorboard::EventWriter;
use pyo3::exceptions::PyOSError;
use pyo3::prelude::*;

/// An open event file in a directory.
#[pyclass(module = "pigoal._native")]
pub struct EventLog {
    writer: EventWriter,
}

#[pymethods]
impl EventLog {
    /// A new event file in `directory` (made if missing), whose first step is `start_step`.
    #[new]
    fn new(directory: &str, start_step: usize) -> PyResult<Self> {
        let dir = Path::new(directory);
        std::fs::create_dir_all(dir)
            .and_then(|()| EventWriter::create(dir, start_step))
            .map(|writer| Self { writer })
            .map_err(|e| PyOSError::new_err(format!("cannot write a TensorBoard file in {directory}: {e}")))
    }

    /// The event file's path.
    #[getter]
    fn path(&self) -> String {
        self.writer.path().display().to_string()
    }

    /// One event at `step` with every `(tag, value)` of `scalars`.
    fn scalars(&mut self, step: usize, scalars: Vec<(String, f64)>) -> PyResult<()> {
        self.writer
            .scalars(step, &scalars)
            .map_err(|e| PyOSError::new_err(format!("cannot write {}: {e}", self.writer.path().display())))
    }
}
