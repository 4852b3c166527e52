//! Errors in choosing or configuring a benchmark, written for the person who made the choice.

/// A benchmark configuration that cannot work, or a name that is not known.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum ConfigError {
    #[error("unknown environment '{name}' (accepted: {accepted})")]
    UnknownEnv { name: String, accepted: String },
    #[error("unknown preset '{name}' for {env} (accepted: {accepted})")]
    UnknownPreset { env: String, name: String, accepted: String },
    #[error("{0}")]
    GoalVectors(String),
    #[error("{key} = {value} cannot work: {accepted}")]
    Invalid { key: &'static str, value: String, accepted: String },
    #[error(transparent)]
    WorldFile(#[from] crate::world_file::WorldFileError),
}

impl ConfigError {
    pub(crate) fn invalid(key: &'static str, value: impl ToString, accepted: impl Into<String>) -> Self {
        ConfigError::Invalid { key, value: value.to_string(), accepted: accepted.into() }
    }
}

/// Fails with [`ConfigError::Invalid`] unless `min <= value <= max`.
pub(crate) fn check_range(
    key: &'static str,
    value: usize,
    min: usize,
    max: usize,
) -> Result<(), ConfigError> {
    if (min..=max).contains(&value) {
        Ok(())
    } else {
        Err(ConfigError::invalid(key, value, format!("accepted {min} to {max}")))
    }
}
