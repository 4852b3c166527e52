//! Key-by-key overrides of a configuration, for any serde configuration: from `--set KEY=VALUE`
//! flags and from the tables of a config file.
//!
//! The config is turned into a TOML table, each key is replaced by its value, and the table is
//! read back after each key, so the config's own type checks every value and an error names
//! the key (and the file or flag) that caused it.

use serde::Serialize;
use serde::de::DeserializeOwned;

/// A bad override: one line naming the source, the key or value, and what is accepted.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("{0}")]
pub struct OverrideError(pub String);

/// Applies `values` (key, value) to `config`, in order; `fixed` keys may not be overridden.
/// `source` names where the values came from in errors ("--set", "run.toml [agent]").
pub fn apply_values<T: Serialize + DeserializeOwned + Clone>(
    config: &T,
    values: &[(String, toml::Value)],
    fixed: &[&str],
    source: &str,
) -> Result<T, OverrideError> {
    if values.is_empty() {
        return Ok(config.clone());
    }
    let mut table = toml::Table::try_from(config).expect("configurations are TOML tables");
    for (key, value) in values {
        if fixed.contains(&key.as_str()) || !table.contains_key(key) {
            return Err(OverrideError(format!(
                "{source}: unknown key '{key}' (accepted: {})",
                keys(config, fixed).join(", ")
            )));
        }
        table.insert(key.clone(), value.clone());
        if let Err(error) = table.clone().try_into::<T>() {
            let message = error.message().trim();
            return Err(OverrideError(match (source, value) {
                ("--set", toml::Value::String(raw)) => format!("--set {key}={raw}: {message}"),
                ("--set", value) => format!("--set {key}={value}: {message}"),
                _ => format!("{source}: {key} = {value}: {message}"),
            }));
        }
    }
    Ok(table.try_into().expect("checked key by key"))
}

/// Applies `KEY=VALUE` flags to `config`; `fixed` keys may not be overridden.
pub fn apply<T: Serialize + DeserializeOwned + Clone>(
    config: &T,
    assignments: &[String],
    fixed: &[&str],
) -> Result<T, OverrideError> {
    let values = assignments
        .iter()
        .map(|a| parse_assignment(a, || keys(config, fixed)))
        .collect::<Result<Vec<_>, _>>()?;
    apply_values(config, &values, fixed, "--set")
}

/// Splits `KEY=VALUE` flags between two configs by the keys each has; a key that neither has
/// is an error naming the keys of both.
pub fn split<A: Serialize, B: Serialize>(
    assignments: &[String],
    (first, first_fixed): (&A, &[&str]),
    (second, second_fixed): (&B, &[&str]),
) -> Result<(Vec<String>, Vec<String>), OverrideError> {
    let (first_keys, second_keys) = (keys(first, first_fixed), keys(second, second_fixed));
    let (mut to_first, mut to_second) = (Vec::new(), Vec::new());
    for assignment in assignments {
        let key = assignment.split_once('=').map_or(assignment.as_str(), |(key, _)| key.trim());
        if first_keys.iter().any(|k| k == key) {
            to_first.push(assignment.clone());
        } else if second_keys.iter().any(|k| k == key) {
            to_second.push(assignment.clone());
        } else {
            return Err(OverrideError(format!(
                "--set: unknown key '{key}' (accepted: {}, {})",
                first_keys.join(", "),
                second_keys.join(", ")
            )));
        }
    }
    Ok((to_first, to_second))
}

/// `KEY=VALUE` as a key and a TOML value (`goals=16` an integer, `name=abc` a string).
pub fn parse_assignment(
    assignment: &str,
    accepted: impl FnOnce() -> Vec<String>,
) -> Result<(String, toml::Value), OverrideError> {
    let Some((key, raw)) = assignment.split_once('=') else {
        return Err(OverrideError(format!(
            "--set '{assignment}' is not KEY=VALUE (accepted keys: {})",
            accepted().join(", ")
        )));
    };
    Ok((key.trim().to_string(), parse_value(raw.trim())))
}

/// The top-level keys of a config, less the `fixed` ones.
pub fn keys<T: Serialize>(config: &T, fixed: &[&str]) -> Vec<String> {
    toml::Table::try_from(config)
        .map(|t| t.keys().filter(|k| !fixed.contains(&k.as_str())).cloned().collect())
        .unwrap_or_default()
}

fn parse_value(raw: &str) -> toml::Value {
    toml::from_str::<toml::Table>(&format!("value = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("value"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()))
}
