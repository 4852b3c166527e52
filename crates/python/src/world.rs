//! `read_world`: a world file read and checked by pigoal's own reader, for
//! python/pigoal_env. One reader means one rule set: a file that `pigoal --env file:PATH`
//! refuses, the Python environments refuse with the same words, and the sizes that bound its
//! inflation bound it there too.

use std::path::PathBuf;

use numpy::{IntoPyArray, PyArrayMethods};
use pigoal_envs::world_file;
use pigoal_envs::{GoalId, GoalPool, InputForm, InputRows, with_causes};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The arrays of the world in `path` as `numpy.load` would give them (the dtypes and shapes
/// of the `pigoal-mdp/1` format, goal states sorted), with `"metadata"` the metadata's JSON
/// text; a `ValueError` naming the file and what is wrong with it where pigoal refuses it.
#[pyfunction]
pub fn read_world<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let (world, metadata) = py
        .detach(|| world_file::read_world(&path))
        .map_err(|error| PyValueError::new_err(with_causes(&error)))?;
    let spec = world.spec();
    let (states, actions) = (world.num_states(), spec.num_actions);
    let arrays = PyDict::new(py);
    arrays.set_item("observations", rows_array(py, world.all_observations(), spec.observation, states)?)?;
    let transitions = world.all_transitions().to_vec().into_pyarray(py);
    arrays.set_item("transitions", transitions.reshape([states, actions])?)?;
    arrays.set_item("goal_inputs", rows_array(py, world.all_goal_inputs(), spec.goal, world.num_goals())?)?;
    let (offsets, goal_states) = world_file::goal_state_table(&world);
    arrays.set_item("goal_state_offsets", offsets.into_pyarray(py))?;
    arrays.set_item("goal_states", goal_states.into_pyarray(py))?;
    for (name, pool) in [("train_goals", GoalPool::Train), ("held_out_goals", GoalPool::HeldOut)] {
        let ids: Vec<u32> = world.goals(pool).iter().map(|&GoalId(g)| g).collect();
        arrays.set_item(name, ids.into_pyarray(py))?;
    }
    let scalar = |value: u64| vec![value].into_pyarray(py).reshape([0usize; 0]);
    arrays.set_item("max_steps", scalar(spec.max_steps as u64)?)?;
    arrays.set_item("layout_seed", scalar(world.layout_seed())?)?;
    arrays.set_item("metadata", metadata.to_string())?;
    Ok(arrays)
}

/// `count` rows of `form` as numpy has them in a world file: uint8 [N, H, W] or float32 [N, D].
fn rows_array<'py>(
    py: Python<'py>,
    rows: &InputRows,
    form: InputForm,
    count: usize,
) -> PyResult<Bound<'py, PyAny>> {
    Ok(match (rows, form) {
        (InputRows::Images(pixels), InputForm::Image(shape)) => {
            pixels.clone().into_pyarray(py).reshape([count, shape.height, shape.width])?.into_any()
        }
        (InputRows::Vectors(values), InputForm::Vector { dim }) => {
            values.clone().into_pyarray(py).reshape([count, dim])?.into_any()
        }
        _ => unreachable!("GoalMdp::new checks that rows are of their form"),
    })
}
