//! The built-in benchmarks and their presets, by name.

use serde::{Deserialize, Serialize};

use crate::apartment::{self, ApartmentConfig, Task};
use crate::error::ConfigError;
use crate::object_manipulation::{self, ObjectManipulationConfig};
use crate::spec::EnvSpec;
use crate::tabular::GoalMdp;

/// The names of the built-in benchmarks.
pub const ENV_NAMES: [&str; 3] =
    [object_manipulation::NAME, apartment::OBJECT_SEARCH, apartment::EMBODIED_QA];

/// The configuration of one built-in benchmark.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "env", rename_all = "kebab-case")]
pub enum EnvConfig {
    ObjectManipulation(ObjectManipulationConfig),
    ObjectSearch(ApartmentConfig),
    EmbodiedQa(ApartmentConfig),
}

impl EnvConfig {
    /// The preset `preset` of benchmark `env`.
    pub fn preset(env: &str, preset: &str) -> Result<Self, ConfigError> {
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
            _ => Err(ConfigError::UnknownEnv { name: env.into(), accepted: ENV_NAMES.join(", ") }),
        }
    }

    /// The preset names of benchmark `env`.
    pub fn preset_names(env: &str) -> Result<&'static [&'static str], ConfigError> {
        match env {
            object_manipulation::NAME => Ok(&object_manipulation::PRESETS),
            apartment::OBJECT_SEARCH | apartment::EMBODIED_QA => Ok(&apartment::PRESETS),
            _ => Err(ConfigError::UnknownEnv { name: env.into(), accepted: ENV_NAMES.join(", ") }),
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            EnvConfig::ObjectManipulation(_) => object_manipulation::NAME,
            EnvConfig::ObjectSearch(_) => apartment::OBJECT_SEARCH,
            EnvConfig::EmbodiedQa(_) => apartment::EMBODIED_QA,
        }
    }

    pub fn spec(&self) -> EnvSpec {
        match self {
            EnvConfig::ObjectManipulation(config) => config.spec(),
            EnvConfig::ObjectSearch(config) | EnvConfig::EmbodiedQa(config) => config.spec(),
        }
    }

    /// The number of states; an apartment's is known once it is generated (a fraction of a second).
    pub fn num_states(&self) -> Result<usize, ConfigError> {
        match self {
            EnvConfig::ObjectManipulation(config) => Ok(config.num_states()),
            EnvConfig::ObjectSearch(config) => Ok(config.generate(Task::ObjectSearch)?.0.num_states()),
            EnvConfig::EmbodiedQa(config) => Ok(config.generate(Task::EmbodiedQa)?.0.num_states()),
        }
    }

    /// Total number of goals and how many of them are held out.
    pub fn num_goals(&self) -> (usize, usize) {
        match self {
            EnvConfig::ObjectManipulation(config) => (config.goals, config.held_out_goals),
            EnvConfig::ObjectSearch(config) | EnvConfig::EmbodiedQa(config) => {
                (config.goals, config.held_out_goals)
            }
        }
    }

    pub fn layout_seed(&self) -> u64 {
        match self {
            EnvConfig::ObjectManipulation(config) => config.layout_seed,
            EnvConfig::ObjectSearch(config) | EnvConfig::EmbodiedQa(config) => config.layout_seed,
        }
    }

    pub fn set_layout_seed(&mut self, seed: u64) {
        match self {
            EnvConfig::ObjectManipulation(config) => config.layout_seed = seed,
            EnvConfig::ObjectSearch(config) | EnvConfig::EmbodiedQa(config) => config.layout_seed = seed,
        }
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        match self {
            EnvConfig::ObjectManipulation(config) => config.validate(),
            EnvConfig::ObjectSearch(config) => config.validate(Task::ObjectSearch),
            EnvConfig::EmbodiedQa(config) => config.validate(Task::EmbodiedQa),
        }
    }

    /// Generates the world: renders every state and goal, embeds text goals.
    pub fn build(&self) -> Result<GoalMdp, ConfigError> {
        match self {
            EnvConfig::ObjectManipulation(config) => config.build(),
            EnvConfig::ObjectSearch(config) => config.build(Task::ObjectSearch),
            EnvConfig::EmbodiedQa(config) => config.build(Task::EmbodiedQa),
        }
    }
}
