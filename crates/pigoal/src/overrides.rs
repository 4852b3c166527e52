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
    let accepted = || table_keys(config, fixed);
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

fn parse_value(raw: &str) -> toml::Value {
    toml::from_str::<toml::Table>(&format!("value = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("value"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()))
}

fn table_keys<T: Serialize>(config: &T, fixed: &[&str]) -> String {
    toml::Table::try_from(config)
        .map(|t| t.keys().filter(|k| !fixed.contains(&k.as_str())).cloned().collect::<Vec<_>>().join(", "))
        .unwrap_or_default()
}
