//! The flags that choose a world, shared by `pigoal env`, `train` and `collect`: one set of
//! names, help texts and defaults ([`DEFAULT_ENV`] and [`DEFAULT_PRESET`], the run config's).

use clap::Args;
use pigoal_experiment::Choices;
use pigoal_experiment::run_config::{DEFAULT_ENV, DEFAULT_PRESET};

/// Which world to build.
#[derive(Args, Clone, Debug, Default)]
pub struct WorldArgs {
    /// Benchmark name (see `pigoal env list`), or `file:PATH.npz` for a world file
    /// [default: object-manipulation].
    #[arg(long)]
    pub env: Option<String>,
    /// Preset of the benchmark [default: tiny].
    #[arg(long)]
    pub preset: Option<String>,
    /// Seed of the world (goal poses, scenes); each preset has a fixed default.
    #[arg(long)]
    pub layout_seed: Option<u64>,
}

impl WorldArgs {
    /// The benchmark named, or the default one.
    pub fn env_name(&self) -> &str {
        self.env.as_deref().unwrap_or(DEFAULT_ENV)
    }

    /// The preset named, or the default one.
    pub fn preset_name(&self) -> &str {
        self.preset.as_deref().unwrap_or(DEFAULT_PRESET)
    }

    /// The world as a run's choices: what a config file does not say is the default.
    pub fn choices(&self) -> Choices {
        Choices {
            env: self.env.clone(),
            preset: self.preset.clone(),
            layout_seed: self.layout_seed,
            ..Choices::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

    #[derive(Parser)]
    struct Command {
        #[command(flatten)]
        world: WorldArgs,
    }

    #[test]
    fn unnamed_flags_take_the_run_configs_defaults() {
        let world = Command::parse_from(["pigoal"]).world;
        assert_eq!((world.env_name(), world.preset_name()), (DEFAULT_ENV, DEFAULT_PRESET));
        let named = Command::parse_from(["pigoal", "--env", "object-search", "--layout-seed", "7"]).world;
        let choices = named.choices();
        assert_eq!(choices.env.as_deref(), Some("object-search"));
        assert_eq!((choices.preset, choices.layout_seed), (None, Some(7)));
    }
}
