//! A model's hyper-parameters from Python keyword arguments: the command line's `agent` keys,
//! with its names and defaults (`pigoal train --set KEY=VALUE`), checked by the same code, so
//! an unknown key or a bad value is refused with the message the command line gives.

use pigoal_agents::{AgentConfig, Method};
use pigoal_experiment::overrides;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyString};

/// The names of the methods, in the registry's order.
#[pyfunction]
pub fn methods() -> Vec<&'static str> {
    Method::ALL.iter().map(|method| method.name()).collect()
}

/// Every hyper-parameter with its default, as the command line has them.
#[pyfunction]
pub fn defaults(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let table = toml::Table::try_from(AgentConfig::default()).expect("configurations are TOML tables");
    let dict = PyDict::new(py);
    for (key, value) in table {
        match value {
            toml::Value::Boolean(b) => dict.set_item(key, b)?,
            toml::Value::Integer(i) => dict.set_item(key, i)?,
            toml::Value::Float(f) => dict.set_item(key, f)?,
            other => dict.set_item(key, other.to_string())?,
        }
    }
    Ok(dict)
}

/// The defaults with `settings` (keyword arguments) over them; `caller` names the model in
/// errors (`pigoal.PIGoal`).
pub fn agent_config(settings: Option<&Bound<'_, PyDict>>, caller: &str) -> PyResult<AgentConfig> {
    let mut values = Vec::new();
    for (key, value) in settings.into_iter().flat_map(|s| s.iter()) {
        let key: String = key.extract()?;
        values.push((
            key.clone(),
            toml_value(&value).map_err(|accepted| bad_value(caller, &key, &value, accepted))?,
        ));
    }
    overrides::apply_values(&AgentConfig::default(), &values, &[], caller)
        .map_err(|error| PyValueError::new_err(error.to_string()))
}

/// A Python scalar as a TOML value; bool before int, since Python's `True` is an int too.
fn toml_value(value: &Bound<'_, PyAny>) -> Result<toml::Value, &'static str> {
    if value.is_instance_of::<PyBool>() {
        Ok(toml::Value::Boolean(value.extract().map_err(|_| SCALARS)?))
    } else if value.is_instance_of::<PyInt>() {
        Ok(toml::Value::Integer(value.extract().map_err(|_| "an integer within 64 bits")?))
    } else if value.is_instance_of::<PyFloat>() {
        Ok(toml::Value::Float(value.extract().map_err(|_| SCALARS)?))
    } else if value.is_instance_of::<PyString>() {
        Ok(toml::Value::String(value.extract().map_err(|_| SCALARS)?))
    } else {
        Err(SCALARS)
    }
}

const SCALARS: &str = "a bool, an int, a float or a str";

fn bad_value(caller: &str, key: &str, value: &Bound<'_, PyAny>, accepted: &str) -> PyErr {
    let shown = value.repr().map(|r| r.to_string()).unwrap_or_else(|_| "?".into());
    PyValueError::new_err(format!(
        "{caller}: {key}={shown} is not a hyper-parameter value (accepted: {accepted})"
    ))
}
