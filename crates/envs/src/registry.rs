//! The built-in benchmarks and their presets, by name.

use serde::{Deserialize, Serialize};

use crate::error::ConfigError;
use crate::object_manipulation::{self, ObjectManipulationConfig};
use crate::spec::EnvSpec;
use crate::tabular::GoalMdp;

/// The names of the built-in benchmarks.
pub const ENV_NAMES: [&str; 1] = [object_manipulation::NAME];

/// The configuration of one built-in benchmark.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "env", rename_all = "kebab-case")]
pub enum EnvConfig {
    ObjectManipulation(ObjectManipulationConfig),
}

impl EnvConfig {
    /// The preset `preset` of benchmark `env`.
    pub fn preset(env: &str, preset: &str) -> Result<Self, ConfigError> {
        match env {
            object_manipulation::NAME => {
                Ok(EnvConfig::ObjectManipulation(ObjectManipulationConfig::preset(preset)?))
            }
            _ => Err(ConfigError::UnknownEnv { name: env.into(), accepted: ENV_NAMES.join(", ") }),
        }
    }

    /// The preset names of benchmark `env`.
    pub fn preset_names(env: &str) -> Result<&'static [&'static str], ConfigError> {
        match env {
            object_manipulation::NAME => Ok(&object_manipulation::PRESETS),
            _ => Err(ConfigError::UnknownEnv { name: env.into(), accepted: ENV_NAMES.join(", ") }),
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            EnvConfig::ObjectManipulation(_) => object_manipulation::NAME,
        }
    }

    pub fn spec(&self) -> EnvSpec {
        match self {
            EnvConfig::ObjectManipulation(config) => config.spec(),
        }
    }

    pub fn num_states(&self) -> usize {
        match self {
            EnvConfig::ObjectManipulation(config) => config.num_states(),
        }
    }

    /// Total number of goals and how many of them are held out.
    pub fn num_goals(&self) -> (usize, usize) {
        match self {
            EnvConfig::ObjectManipulation(config) => (config.goals, config.held_out_goals),
        }
    }

    pub fn layout_seed(&self) -> u64 {
        match self {
            EnvConfig::ObjectManipulation(config) => config.layout_seed,
        }
    }

    pub fn set_layout_seed(&mut self, seed: u64) {
        match self {
            EnvConfig::ObjectManipulation(config) => config.layout_seed = seed,
        }
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        match self {
            EnvConfig::ObjectManipulation(config) => config.validate(),
        }
    }

    /// Generates the world: renders every state and goal.
    pub fn build(&self) -> Result<GoalMdp, ConfigError> {
        match self {
            EnvConfig::ObjectManipulation(config) => config.build(),
        }
    }
}
