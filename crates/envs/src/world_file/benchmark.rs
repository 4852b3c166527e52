//! World files as a [`Benchmark`], the form of one's own world that needs no Rust.

use std::path::Path;
use std::sync::Arc;

use super::{FILE_PREFIX, PRESET, WorldFile, label};
use crate::benchmark::Benchmark;
use crate::env::GoalPool;
use crate::error::ConfigError;
use crate::spec::EnvSpec;
use crate::tabular::GoalMdp;

/// World files as a [`Benchmark`]: `--env file:PATH.npz` names one, whose one preset is `file`;
/// a run records its path, name and hash, and reads the file again only if its hash is unchanged.
pub struct WorldFiles;

impl Benchmark for WorldFiles {
    const NAME: &'static str = "file";
    const PRESETS: &'static [&'static str] = &[PRESET];
    const BUILT_IN: bool = false;
    const RECORDED_WHOLE: bool = true;
    type Config = WorldFile;

    fn is_named(env: &str) -> bool {
        env.starts_with(FILE_PREFIX)
    }

    fn preset(env: &str, preset: &str) -> Result<WorldFile, ConfigError> {
        if preset != PRESET {
            return Err(ConfigError::UnknownPreset {
                env: env.into(),
                name: preset.into(),
                accepted: format!("{PRESET}: a world file is its own, only preset"),
            });
        }
        let path = env.strip_prefix(FILE_PREFIX).unwrap_or(env);
        Ok(WorldFile::open(Path::new(path))?)
    }

    fn name(file: &WorldFile) -> &str {
        &file.name
    }

    fn label(file: &WorldFile) -> String {
        label(&file.path)
    }

    fn label_of_name(env: &str) -> String {
        label(Path::new(env.strip_prefix(FILE_PREFIX).unwrap_or(env)))
    }

    fn spec(file: &WorldFile) -> Result<EnvSpec, ConfigError> {
        Ok(*file.world()?.spec())
    }

    fn num_states(file: &WorldFile) -> Result<usize, ConfigError> {
        Ok(file.world()?.num_states())
    }

    fn num_goals(file: &WorldFile) -> Result<(usize, usize), ConfigError> {
        let world = file.world()?;
        Ok((world.num_goals(), world.goals(GoalPool::HeldOut).len()))
    }

    fn layout_seed(file: &WorldFile) -> Result<u64, ConfigError> {
        Ok(file.world()?.layout_seed())
    }

    fn set_layout_seed(file: &mut WorldFile, seed: u64) -> Result<(), ConfigError> {
        Err(ConfigError::invalid(
            "layout_seed",
            seed,
            format!(
                "{} is a world file, whose layout is fixed: accepted no layout seed",
                file.path.display()
            ),
        ))
    }

    fn validate(file: &WorldFile) -> Result<(), ConfigError> {
        file.world().map(|_| ()).map_err(ConfigError::from)
    }

    fn build(file: &WorldFile) -> Result<Arc<GoalMdp>, ConfigError> {
        Ok(file.world()?)
    }
}
