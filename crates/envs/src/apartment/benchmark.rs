//! Object Search and Embodied QA as [`Benchmark`]s: two tasks in the same generated apartments,
//! sharing [`ApartmentConfig`], each a marker type that names its [`Task`].

use std::sync::Arc;

use super::{ApartmentConfig, EMBODIED_QA, OBJECT_SEARCH, PRESETS, Task, map};
use crate::benchmark::{Benchmark, Colour, Shown};
use crate::error::ConfigError;
use crate::spec::EnvSpec;
use crate::tabular::GoalMdp;

/// Section V-A's Object Search: find the product a text goal names.
pub struct ObjectSearch;

/// Section V-A's Embodied QA: go where a question about a product can be answered.
pub struct EmbodiedQa;

/// The parts of a [`Benchmark`] that the two tasks share, given the task.
macro_rules! apartment_benchmark {
    ($benchmark:ty, $name:expr, $task:expr) => {
        impl Benchmark for $benchmark {
            const NAME: &'static str = $name;
            const PRESETS: &'static [&'static str] = &PRESETS;
            type Config = ApartmentConfig;

            fn preset(_env: &str, preset: &str) -> Result<ApartmentConfig, ConfigError> {
                ApartmentConfig::preset($task, preset)
            }

            fn spec(config: &ApartmentConfig) -> Result<EnvSpec, ConfigError> {
                Ok(config.spec())
            }

            fn num_states(config: &ApartmentConfig) -> Result<usize, ConfigError> {
                Ok(config.generate($task)?.0.num_states())
            }

            fn num_goals(config: &ApartmentConfig) -> Result<(usize, usize), ConfigError> {
                Ok((config.goals, config.held_out_goals))
            }

            fn layout_seed(config: &ApartmentConfig) -> Result<u64, ConfigError> {
                Ok(config.layout_seed)
            }

            fn set_layout_seed(config: &mut ApartmentConfig, seed: u64) -> Result<(), ConfigError> {
                config.layout_seed = seed;
                Ok(())
            }

            fn validate(config: &ApartmentConfig) -> Result<(), ConfigError> {
                config.validate($task)
            }

            fn build(config: &ApartmentConfig) -> Result<Arc<GoalMdp>, ConfigError> {
                config.build($task).map(Arc::new)
            }

            fn show(config: &ApartmentConfig, columns: usize, zoom: usize) -> Result<Shown, ConfigError> {
                floor_plan(config, $task, columns, zoom)
            }
        }
    };
}

apartment_benchmark!(ObjectSearch, OBJECT_SEARCH, Task::ObjectSearch);
apartment_benchmark!(EmbodiedQa, EMBODIED_QA, Task::EmbodiedQa);

/// The floor plan with numbered arrows at goal states, beside those states' views.
fn floor_plan(
    config: &ApartmentConfig,
    task: Task,
    columns: usize,
    zoom: usize,
) -> Result<Shown, ConfigError> {
    let (picture, captions) = map::overview(config, task, columns, zoom)?;
    Ok(Shown {
        width: picture.width,
        height: picture.height,
        colour: Colour::Rgb,
        pixels: picture.pixels,
        about: "the floor plan (walls dark, rooms tinted, furniture brown, products as grey dots) \
                with numbered arrows at goal states, beside those states' views as the agent sees them"
            .into(),
        captions,
    })
}
