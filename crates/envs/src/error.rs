//! Errors in choosing or configuring a benchmark, written for the person who made the choice.

/// A benchmark configuration that cannot work, or a name that is not known.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum ConfigError {
    #[error("unknown environment '{name}' (accepted: {accepted})")]
    UnknownEnv { name: String, accepted: String },
    #[error("unknown preset '{name}' for {env} (accepted: {accepted})")]
    UnknownPreset { env: String, name: String, accepted: String },
    /// The goal texts' sentence vectors cannot be had: `reason` says which, `cause` (where there is one) why.
    #[error("{reason}")]
    GoalVectors {
        reason: String,
        #[source]
        cause: Option<crate::Cause>,
    },
    #[error("{key} = {value} cannot work: {accepted}")]
    Invalid { key: &'static str, value: String, accepted: String },
    /// A file a key names cannot be read.
    #[error("{key} = {path} cannot be read")]
    Unreadable {
        key: &'static str,
        path: String,
        #[source]
        cause: crate::Cause,
    },
    /// A world whose images would take more than [`crate::MAX_WORLD_BYTES`]: refused before
    /// any is rendered.
    #[error(
        "{what} would take about {:.2} GB, more than the {:.2} GB a world may hold (accepted: fewer states or smaller images)",
        *bytes as f64 / 1e9,
        crate::MAX_WORLD_BYTES as f64 / 1e9
    )]
    TooLarge { what: String, bytes: u64 },
    #[error(transparent)]
    WorldFile(#[from] crate::world_file::WorldFileError),
    /// `env show` of a world with neither image observations nor image goals.
    #[error(
        "this world's observations and goal inputs are vectors, so there is no picture to draw (env show draws image observations and image goals)"
    )]
    NoPicture,
}

impl ConfigError {
    pub(crate) fn unreadable(key: &'static str, path: &str, cause: std::io::Error) -> Self {
        ConfigError::Unreadable { key, path: path.into(), cause: crate::Cause::new(cause) }
    }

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

/// Fails with [`ConfigError::TooLarge`] where `images` images of `shape` would take more than
/// [`crate::MAX_WORLD_BYTES`]; `what` names them and where their number comes from.
pub(crate) fn check_world_size(
    images: usize,
    shape: crate::ImageShape,
    what: impl FnOnce() -> String,
) -> Result<(), ConfigError> {
    let bytes = (images as u64).saturating_mul(shape.len() as u64);
    if bytes <= crate::MAX_WORLD_BYTES { Ok(()) } else { Err(ConfigError::TooLarge { what: what(), bytes }) }
}
