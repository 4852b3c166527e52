//! `--set KEY=VALUE` overrides of a configuration, for any serde-serialisable config.
//!
//! The config is turned into a TOML table, each key is replaced by its value (parsed as a TOML
//! value, so `goals=16` is an integer and `name=abc` a string), and the table is read back,
//! so the config's own type checks every value.

use anyhow::{Context, Result, bail};
use serde::Serialize;
use serde::de::DeserializeOwned;

/// Applies `overrides` (each `KEY=VALUE`) to `config`; `fixed` keys may not be overridden.
pub fn apply<T: Serialize + DeserializeOwned + Clone>(
    config: &T,
    overrides: &[String],
    fixed: &[&str],
) -> Result<T> {
    if overrides.is_empty() {
        return Ok(config.clone());
    }
    let mut table = toml::Table::try_from(config).context("cannot represent the configuration as TOML")?;
    let accepted = || keys(config, fixed).join(", ");
    for assignment in overrides {
        let Some((key, raw)) = assignment.split_once('=') else {
            bail!("--set '{assignment}' is not KEY=VALUE (accepted keys: {})", accepted());
        };
        let key = key.trim();
        if fixed.contains(&key) || !table.contains_key(key) {
            bail!("--set: unknown key '{key}' (accepted: {})", accepted());
        }
        table.insert(key.to_string(), parse_value(raw.trim()));
        // Read back after each key, so a type error names the key that caused it.
        if let Err(error) = table.clone().try_into::<T>() {
            bail!("--set {key}={}: {}", raw.trim(), error.message().trim());
        }
    }
    Ok(table.try_into()?)
}

/// Splits `KEY=VALUE` overrides between two configs by the keys each has; a key that neither
/// has is an error naming the keys of both.
pub fn split<A: Serialize, B: Serialize>(
    overrides: &[String],
    (first, first_fixed): (&A, &[&str]),
    (second, second_fixed): (&B, &[&str]),
) -> Result<(Vec<String>, Vec<String>)> {
    let (first_keys, second_keys) = (keys(first, first_fixed), keys(second, second_fixed));
    let (mut to_first, mut to_second) = (Vec::new(), Vec::new());
    for assignment in overrides {
        let key = assignment.split_once('=').map_or(assignment.as_str(), |(key, _)| key.trim());
        if first_keys.iter().any(|k| k == key) {
            to_first.push(assignment.clone());
        } else if second_keys.iter().any(|k| k == key) {
            to_second.push(assignment.clone());
        } else {
            bail!(
                "--set: unknown key '{key}' (accepted: {}, {})",
                first_keys.join(", "),
                second_keys.join(", ")
            );
        }
    }
    Ok((to_first, to_second))
}

/// The top-level keys of a config, less the `fixed` ones.
fn keys<T: Serialize>(config: &T, fixed: &[&str]) -> Vec<String> {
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
