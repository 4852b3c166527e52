//! Object Manipulation as a [`Benchmark`]: its presets and configuration, built by
//! [`ObjectManipulationConfig::build`].

use std::sync::Arc;

use super::{NAME, ObjectManipulationConfig, PRESETS};
use crate::benchmark::Benchmark;
use crate::error::ConfigError;
use crate::spec::EnvSpec;
use crate::tabular::GoalMdp;

/// Section V-A's Object Manipulation: images of objects in poses, goals that share poses.
pub struct ObjectManipulation;

impl Benchmark for ObjectManipulation {
    const NAME: &'static str = NAME;
    const PRESETS: &'static [&'static str] = &PRESETS;
    type Config = ObjectManipulationConfig;

    fn preset(_env: &str, preset: &str) -> Result<ObjectManipulationConfig, ConfigError> {
        ObjectManipulationConfig::preset(preset)
    }

    fn spec(config: &ObjectManipulationConfig) -> Result<EnvSpec, ConfigError> {
        Ok(config.spec())
    }

    fn num_states(config: &ObjectManipulationConfig) -> Result<usize, ConfigError> {
        Ok(config.num_states())
    }

    fn num_goals(config: &ObjectManipulationConfig) -> Result<(usize, usize), ConfigError> {
        Ok((config.goals, config.held_out_goals))
    }

    fn layout_seed(config: &ObjectManipulationConfig) -> Result<u64, ConfigError> {
        Ok(config.layout_seed)
    }

    fn set_layout_seed(config: &mut ObjectManipulationConfig, seed: u64) -> Result<(), ConfigError> {
        config.layout_seed = seed;
        Ok(())
    }

    fn validate(config: &ObjectManipulationConfig) -> Result<(), ConfigError> {
        config.validate()
    }

    fn build(config: &ObjectManipulationConfig) -> Result<Arc<GoalMdp>, ConfigError> {
        config.build().map(Arc::new)
    }
}
