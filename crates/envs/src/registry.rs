//! The worlds a run can name: the built-in benchmarks with their presets, and world files
//! (`file:PATH.npz`, [`crate::world_file`]).

use std::path::Path;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::apartment::{self, ApartmentConfig, Task};
use crate::error::ConfigError;
use crate::object_manipulation::{self, ObjectManipulationConfig};
use crate::spec::EnvSpec;
use crate::tabular::GoalMdp;
use crate::world_file::{self, FILE_PREFIX, WorldFile};

/// The names of the built-in benchmarks.
pub const ENV_NAMES: [&str; 3] =
    [object_manipulation::NAME, apartment::OBJECT_SEARCH, apartment::EMBODIED_QA];

/// The error for a name that is neither a built-in benchmark nor `file:PATH`.
fn unknown_env(env: &str) -> ConfigError {
    ConfigError::UnknownEnv {
        name: env.into(),
        accepted: format!("{}, or {FILE_PREFIX}PATH.npz", ENV_NAMES.join(", ")),
    }
}

/// Whether `env` names a world file (`file:PATH`) rather than a built-in benchmark.
pub fn is_world_file(env: &str) -> bool {
    env.starts_with(FILE_PREFIX)
}

/// The configuration of one world: a built-in benchmark, or a world file.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "env", rename_all = "kebab-case")]
pub enum EnvConfig {
    ObjectManipulation(ObjectManipulationConfig),
    ObjectSearch(ApartmentConfig),
    EmbodiedQa(ApartmentConfig),
    /// A world read from a `pigoal-mdp/1` file; its one preset is `file`.
    File(WorldFile),
}

impl EnvConfig {
    /// The preset `preset` of benchmark `env`, or the world in file PATH for `env` = `file:PATH`
    /// (preset `file`).
    pub fn preset(env: &str, preset: &str) -> Result<Self, ConfigError> {
        if let Some(path) = env.strip_prefix(FILE_PREFIX) {
            if preset != world_file::PRESET {
                return Err(ConfigError::UnknownPreset {
                    env: env.into(),
                    name: preset.into(),
                    accepted: format!("{}: a world file is its own, only preset", world_file::PRESET),
                });
            }
            return Ok(EnvConfig::File(WorldFile::open(Path::new(path))?));
        }
        match env {
            object_manipulation::NAME => {
                Ok(EnvConfig::ObjectManipulation(ObjectManipulationConfig::preset(preset)?))
            }
            apartment::OBJECT_SEARCH => {
                Ok(EnvConfig::ObjectSearch(ApartmentConfig::preset(Task::ObjectSearch, preset)?))
            }
            apartment::EMBODIED_QA => {
                Ok(EnvConfig::EmbodiedQa(ApartmentConfig::preset(Task::EmbodiedQa, preset)?))
            }
            _ => Err(unknown_env(env)),
        }
    }

    /// The preset names of benchmark `env`.
    pub fn preset_names(env: &str) -> Result<&'static [&'static str], ConfigError> {
        if is_world_file(env) {
            return Ok(&[world_file::PRESET]);
        }
        match env {
            object_manipulation::NAME => Ok(&object_manipulation::PRESETS),
            apartment::OBJECT_SEARCH | apartment::EMBODIED_QA => Ok(&apartment::PRESETS),
            _ => Err(unknown_env(env)),
        }
    }

    /// The world's name: a built-in benchmark's, or the one a world file gives itself.
    pub fn name(&self) -> &str {
        match self {
            EnvConfig::ObjectManipulation(_) => object_manipulation::NAME,
            EnvConfig::ObjectSearch(_) => apartment::OBJECT_SEARCH,
            EnvConfig::EmbodiedQa(_) => apartment::EMBODIED_QA,
            EnvConfig::File(file) => &file.name,
        }
    }

    pub fn spec(&self) -> Result<EnvSpec, ConfigError> {
        match self {
            EnvConfig::ObjectManipulation(config) => Ok(config.spec()),
            EnvConfig::ObjectSearch(config) | EnvConfig::EmbodiedQa(config) => Ok(config.spec()),
            EnvConfig::File(file) => Ok(*file.world()?.spec()),
        }
    }

    /// The number of states; an apartment's is known once it is generated (a fraction of a second).
    pub fn num_states(&self) -> Result<usize, ConfigError> {
        match self {
            EnvConfig::ObjectManipulation(config) => Ok(config.num_states()),
            EnvConfig::ObjectSearch(config) => Ok(config.generate(Task::ObjectSearch)?.0.num_states()),
            EnvConfig::EmbodiedQa(config) => Ok(config.generate(Task::EmbodiedQa)?.0.num_states()),
            EnvConfig::File(file) => Ok(file.world()?.num_states()),
        }
    }

    /// Total number of goals and how many of them are held out.
    pub fn num_goals(&self) -> Result<(usize, usize), ConfigError> {
        match self {
            EnvConfig::ObjectManipulation(config) => Ok((config.goals, config.held_out_goals)),
            EnvConfig::ObjectSearch(config) | EnvConfig::EmbodiedQa(config) => {
                Ok((config.goals, config.held_out_goals))
            }
            EnvConfig::File(file) => {
                let world = file.world()?;
                Ok((world.num_goals(), world.goals(crate::GoalPool::HeldOut).len()))
            }
        }
    }

    pub fn layout_seed(&self) -> Result<u64, ConfigError> {
        match self {
            EnvConfig::ObjectManipulation(config) => Ok(config.layout_seed),
            EnvConfig::ObjectSearch(config) | EnvConfig::EmbodiedQa(config) => Ok(config.layout_seed),
            EnvConfig::File(file) => Ok(file.world()?.layout_seed()),
        }
    }

    /// Sets the seed of a generated world; a world file's layout is fixed.
    pub fn set_layout_seed(&mut self, seed: u64) -> Result<(), ConfigError> {
        match self {
            EnvConfig::ObjectManipulation(config) => config.layout_seed = seed,
            EnvConfig::ObjectSearch(config) | EnvConfig::EmbodiedQa(config) => config.layout_seed = seed,
            EnvConfig::File(file) => {
                return Err(ConfigError::invalid(
                    "layout_seed",
                    seed,
                    format!(
                        "{} is a world file, whose layout is fixed: accepted no layout seed",
                        file.path.display()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Checks the configuration; for a world file, that the file still holds the recorded world.
    pub fn validate(&self) -> Result<(), ConfigError> {
        match self {
            EnvConfig::ObjectManipulation(config) => config.validate(),
            EnvConfig::ObjectSearch(config) => config.validate(Task::ObjectSearch),
            EnvConfig::EmbodiedQa(config) => config.validate(Task::EmbodiedQa),
            EnvConfig::File(file) => file.world().map(|_| ()).map_err(ConfigError::from),
        }
    }

    /// Generates the world (renders every state and goal, embeds text goals), or reads it.
    pub fn build(&self) -> Result<Arc<GoalMdp>, ConfigError> {
        match self {
            EnvConfig::ObjectManipulation(config) => config.build().map(Arc::new),
            EnvConfig::ObjectSearch(config) => config.build(Task::ObjectSearch).map(Arc::new),
            EnvConfig::EmbodiedQa(config) => config.build(Task::EmbodiedQa).map(Arc::new),
            EnvConfig::File(file) => Ok(file.world()?),
        }
    }
}
