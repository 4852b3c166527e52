//! `pigoal._native`: the part of the `pigoal` Python package that learns. A [`Learner`] is
//! one agent of one of pigoal's methods (the `Agent` of `pigoal-agents`), fed by a Gymnasium
//! environment that steps in Python (python/pigoal/model.py): the environment's arrays come in
//! as NumPy arrays, the agent acts, records and updates in Rust with the GIL released, and
//! the actions go back as a NumPy array.
//!
//! The agent sees what the command line's agents see and nothing more: observations, goal
//! inputs and, after each step, whether the commanded goal was reached (`info["is_success"]`)
//! or the episode ran out of time. The Python side checks the environment's contract; this
//! module checks every array's type and shape against the spec the learner was made for.

mod arrays;
mod event_log;
mod learner;
mod saved;
mod settings;
mod world;

use pyo3::prelude::*;

pub use event_log::EventLog;
pub use learner::Learner;

#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// The extension module: the learner, the event log, the methods' names, the
/// hyper-parameters' defaults, and the world-file reader of python/pigoal_env.
#[pymodule]
fn _native(module: &Bound<'_, PyModule>) -> PyResult<()> {
    module.add_class::<Learner>()?;
    module.add_class::<EventLog>()?;
    module.add_function(wrap_pyfunction!(settings::methods, module)?)?;
    module.add_function(wrap_pyfunction!(settings::defaults, module)?)?;
    module.add_function(wrap_pyfunction!(world::read_world, module)?)?;
    Ok(())
}
