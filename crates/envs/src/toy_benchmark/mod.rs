//! A toy benchmark added as docs/benchmarks.md's "Adding a benchmark" says, to show that the
//! steps there are all it takes: this folder (a configuration and a [`Benchmark`]) and one line
//! in the registry's table. A corridor of `cells` cells, the agent's cell lit in an 8×8 image,
//! two moves, one goal per cell given as a one-hot vector. Built for the tests only.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::benchmark::Benchmark;
use crate::env::GoalId;
use crate::error::{ConfigError, check_range};
use crate::input_rows::InputRows;
use crate::spec::{EnvSpec, ImageShape, InputForm};
use crate::tabular::{GoalMdp, MdpParts};

/// The toy's `[env]` table: its keys are what `--set env.KEY=VALUE` accepts.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToyConfig {
    pub cells: usize,
    pub max_steps: usize,
    pub layout_seed: u64,
}

/// The benchmark's marker type, which the registry's line names.
pub struct Toy;

const SIDE: usize = 8;

impl Benchmark for Toy {
    const NAME: &'static str = "toy";
    const PRESETS: &'static [&'static str] = &["short", "long"];
    type Config = ToyConfig;

    fn preset(env: &str, preset: &str) -> Result<ToyConfig, ConfigError> {
        let cells = match preset {
            "short" => 4,
            "long" => 16,
            _ => {
                return Err(ConfigError::UnknownPreset {
                    env: env.into(),
                    name: preset.into(),
                    accepted: Self::PRESETS.join(", "),
                });
            }
        };
        Ok(ToyConfig { cells, max_steps: 2 * cells, layout_seed: 0 })
    }

    fn spec(config: &ToyConfig) -> Result<EnvSpec, ConfigError> {
        Ok(EnvSpec {
            observation: InputForm::Image(ImageShape::new(SIDE, SIDE)),
            goal: InputForm::Vector { dim: config.cells },
            num_actions: 2,
            max_steps: config.max_steps,
        })
    }

    fn num_states(config: &ToyConfig) -> Result<usize, ConfigError> {
        Ok(config.cells)
    }

    fn num_goals(config: &ToyConfig) -> Result<(usize, usize), ConfigError> {
        Ok((config.cells, 0))
    }

    fn layout_seed(config: &ToyConfig) -> Result<u64, ConfigError> {
        Ok(config.layout_seed)
    }

    fn set_layout_seed(config: &mut ToyConfig, seed: u64) -> Result<(), ConfigError> {
        config.layout_seed = seed;
        Ok(())
    }

    fn validate(config: &ToyConfig) -> Result<(), ConfigError> {
        check_range("cells", config.cells, 2, SIDE * SIDE)?;
        check_range("max_steps", config.max_steps, 1, 1000)
    }

    fn build(config: &ToyConfig) -> Result<Arc<GoalMdp>, ConfigError> {
        Self::validate(config)?;
        let cells = config.cells;
        let lit =
            |cell: usize| (0..SIDE * SIDE).map(|p| if p == cell { 255 } else { 0 }).collect::<Vec<u8>>();
        let one_hot = |goal: usize| (0..cells).map(|i| f32::from(u8::from(i == goal))).collect::<Vec<f32>>();
        let parts = MdpParts {
            name: Self::NAME.into(),
            spec: Self::spec(config)?,
            layout_seed: config.layout_seed,
            observations: InputRows::Images((0..cells).flat_map(lit).collect()),
            transitions: (0..cells)
                .flat_map(|c| [c.saturating_sub(1) as u32, (c + 1).min(cells - 1) as u32])
                .collect(),
            goal_inputs: InputRows::Vectors((0..cells).flat_map(one_hot).collect()),
            goal_states: (0..cells as u32).map(|c| vec![c]).collect(),
            goal_labels: (0..cells).map(|c| format!("cell {c}")).collect(),
            state_labels: (0..cells).map(|c| format!("at cell {c}")).collect(),
            held_out: Vec::<GoalId>::new(),
        };
        Ok(Arc::new(GoalMdp::new(parts).expect("the corridor is a well-formed world")))
    }
}

#[cfg(test)]
mod tests {
    use crate::{EnvConfig, GoalPool, env_names};

    /// The registry's one line makes the toy a benchmark like the others: named, listed, built,
    /// described, recorded in a run's `[env]` table and read back, its keys and bounds checked.
    #[test]
    fn a_benchmark_added_as_the_docs_say_works_everywhere_a_benchmark_does() {
        assert!(env_names().contains(&"toy"));
        assert_eq!(EnvConfig::preset_names("toy").unwrap(), ["short", "long"]);
        let mut config = EnvConfig::preset("toy", "short").unwrap();
        assert_eq!((config.name(), config.label()), ("toy", "toy".to_string()));
        assert_eq!((config.num_states().unwrap(), config.num_goals().unwrap()), (4, (4, 0)));
        config.set_layout_seed(7).unwrap();
        assert_eq!(config.layout_seed().unwrap(), 7);
        let world = config.build().unwrap();
        assert_eq!(world.goals(GoalPool::Train).len(), 4);
        let shown = config.show(4, 2).unwrap();
        assert_eq!(shown.captions.len(), 4);

        let recorded = serde_json::to_value(&config).unwrap();
        assert_eq!(recorded["env"], "toy");
        assert_eq!(recorded["cells"], 4);
        assert_eq!(serde_json::from_value::<EnvConfig>(recorded).unwrap(), config);

        let error = EnvConfig::preset("toy", "huge").unwrap_err().to_string();
        assert_eq!(error, "unknown preset 'huge' for toy (accepted: short, long)");
        let EnvConfig::Toy(mut toy) = config else { panic!("the toy's variant") };
        toy.cells = 1;
        let error = EnvConfig::Toy(toy).validate().unwrap_err().to_string();
        assert_eq!(error, "cells = 1 cannot work: accepted 2 to 64");
    }
}
