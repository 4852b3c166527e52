//! NumPy arrays in, one [`ObservationBatch`] out: each array's dtype and shape are checked
//! against the learner's spec, and a mismatch is a `ValueError` naming the array, what it is
//! and what the spec accepts. The Python side has already put images, observations and goals
//! alike, in `N × H × W` grey or `N × H × W × C` colour pixels and vectors in `N × D` float32 rows.

use numpy::{PyReadonlyArray1, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pigoal_envs::{BatchParts, EnvSpec, InputForm, InputRows, ObservationBatch};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// One step's arrays of `rows` environments, as Python hands them over.
pub struct StepArrays<'py> {
    pub observations: Bound<'py, PyAny>,
    pub final_observations: Option<Bound<'py, PyAny>>,
    pub goals: Bound<'py, PyAny>,
    pub reached: Option<PyReadonlyArray1<'py, bool>>,
    pub truncated: Option<PyReadonlyArray1<'py, bool>>,
}

impl<'py> StepArrays<'py> {
    /// Observations and goals alone (acting, not a step's end).
    pub fn inputs(observations: Bound<'py, PyAny>, goals: Bound<'py, PyAny>) -> Self {
        Self { observations, final_observations: None, goals, reached: None, truncated: None }
    }

    /// The batch of these arrays; flags not given are false, and the final observations not
    /// given are the observations.
    pub fn batch(&self, spec: &EnvSpec) -> PyResult<ObservationBatch> {
        let observations = input_rows("observations", &self.observations, spec.observation)?;
        let rows = observations.values() / spec.observation.len();
        let final_observations = match &self.final_observations {
            Some(array) => input_rows("final_observations", array, spec.observation)?,
            None => observations.clone(),
        };
        let flags = |name: &str, array: &Option<PyReadonlyArray1<'_, bool>>| -> PyResult<Vec<bool>> {
            match array {
                Some(array) => Ok(contiguous(name, array.as_slice())?.to_vec()),
                None => Ok(vec![false; rows]),
            }
        };
        let parts = BatchParts {
            observations,
            final_observations,
            goal_inputs: input_rows("goals", &self.goals, spec.goal)?,
            reached: flags("reached", &self.reached)?,
            truncated: flags("truncated", &self.truncated)?,
        };
        ObservationBatch::from_parts(*spec, parts).map_err(|error| PyValueError::new_err(error.to_string()))
    }
}

/// The array `name` (observations or goals) in its form: `N × H × W` (grey) or `N × H × W × C`
/// uint8 images, or `N × D` finite float32 vectors.
fn input_rows(name: &str, array: &Bound<'_, PyAny>, form: InputForm) -> PyResult<InputRows> {
    match form {
        InputForm::Image(shape) => {
            let mut each = vec![shape.height, shape.width];
            if !shape.is_grey() {
                each.push(shape.channels);
            }
            let sides: Vec<String> = each.iter().map(usize::to_string).collect();
            let accepted = format!("(N, {}) uint8 images", sides.join(", "));
            let array: PyReadonlyArrayDyn<'_, u8> = array.extract().map_err(|_| {
                PyValueError::new_err(format!("{name} are not uint8 arrays; accepted: {accepted}"))
            })?;
            let dims = array.shape();
            if dims.len() != each.len() + 1 || dims[1..] != each[..] {
                return Err(PyValueError::new_err(format!(
                    "{name} have shape {dims:?}; accepted: {accepted}"
                )));
            }
            Ok(InputRows::Images(contiguous(name, array.as_slice())?.to_vec()))
        }
        InputForm::Vector { dim } => {
            let accepted = format!("(N, {dim}) float32 vectors");
            let array: PyReadonlyArrayDyn<'_, f32> = array.extract().map_err(|_| {
                PyValueError::new_err(format!("{name} are not float32 arrays; accepted: {accepted}"))
            })?;
            let dims = array.shape();
            if dims.len() != 2 || dims[1] != dim {
                return Err(PyValueError::new_err(format!(
                    "{name} have shape {dims:?}; accepted: {accepted}"
                )));
            }
            let values = contiguous(name, array.as_slice())?;
            if let Some(bad) = values.iter().find(|v| !v.is_finite()) {
                return Err(PyValueError::new_err(format!("{name} hold {bad}; accepted: finite values")));
            }
            Ok(InputRows::Vectors(values.to_vec()))
        }
    }
}

fn contiguous<'a, T>(name: &str, slice: Result<&'a [T], numpy::AsSliceError>) -> PyResult<&'a [T]> {
    slice.map_err(|_| {
        PyValueError::new_err(format!(
            "{name} is not a C-contiguous array; pass numpy.ascontiguousarray({name})"
        ))
    })
}
