//! What a benchmark is to the rest of pigoal: a name, presets, a configuration whose fields are
//! the keys of a run's `[env]` table, a way to build the world the configuration describes, and
//! a picture of it. The three benchmarks of the paper and world files implement [`Benchmark`];
//! the registry ([`crate::registry`]) lists them once and dispatches on a configuration's kind,
//! so that nothing outside a benchmark's own folder matches on its name.
//!
//! A new benchmark is a folder with its configuration and a [`Benchmark`] implementation, and
//! one line in the registry's table (docs/benchmarks.md, "Adding a benchmark").

use std::fmt::Debug;
use std::sync::Arc;

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::contact_sheet::contact_sheet;
use crate::error::ConfigError;
use crate::spec::{EnvSpec, InputForm};
use crate::tabular::GoalMdp;

/// A benchmark: its names, its presets, and what can be done with one of its configurations.
/// Implemented by a marker type, so that two benchmarks may share a configuration type (Object
/// Search and Embodied QA share the apartment's).
pub trait Benchmark {
    /// The name a run's config.toml records (`[env] env = "NAME"`); for a built-in benchmark,
    /// also the one `--env` takes.
    const NAME: &'static str;
    /// The names of its presets.
    const PRESETS: &'static [&'static str];
    /// Whether it is one of the benchmarks pigoal ships (listed by `pigoal env list --all` and
    /// in the errors that list accepted names), rather than a form of one's own world.
    const BUILT_IN: bool = true;
    /// Whether a recorded `[env]` table is the whole configuration, read as it is, rather than
    /// changes to a preset (a world file: its path, name and hash).
    const RECORDED_WHOLE: bool = false;
    /// The fields of its `[env]` table; serde names the keys `--set env.KEY=VALUE` accepts.
    type Config: Clone + Debug + PartialEq + Eq + Serialize + DeserializeOwned;

    /// Whether `env`, as a command line or a config names a world, names this benchmark.
    fn is_named(env: &str) -> bool {
        env == Self::NAME
    }

    /// The preset `preset` of the benchmark that `env` names (the error names the accepted).
    fn preset(env: &str, preset: &str) -> Result<Self::Config, ConfigError>;

    /// The world's name: the benchmark's, or one a configuration gives itself.
    fn name(_config: &Self::Config) -> &str {
        Self::NAME
    }

    /// The world's part of a run directory's name.
    fn label(config: &Self::Config) -> String {
        Self::name(config).to_string()
    }

    /// The same, from the name alone (`env` as [`Self::is_named`] takes it), without opening
    /// or building anything: for planning a sweep's run directories.
    fn label_of_name(env: &str) -> String {
        env.to_string()
    }

    fn spec(config: &Self::Config) -> Result<EnvSpec, ConfigError>;

    /// The number of states.
    fn num_states(config: &Self::Config) -> Result<usize, ConfigError>;

    /// The number of goals and how many of them are held out.
    fn num_goals(config: &Self::Config) -> Result<(usize, usize), ConfigError>;

    fn layout_seed(config: &Self::Config) -> Result<u64, ConfigError>;

    /// Sets the seed of a generated world; the error says why a world cannot take one.
    fn set_layout_seed(config: &mut Self::Config, seed: u64) -> Result<(), ConfigError>;

    /// Checks the configuration, naming the bad value and what is accepted.
    fn validate(config: &Self::Config) -> Result<(), ConfigError>;

    /// Generates (or reads) the world: every state's observation, every goal's input and goal
    /// states, and the transitions.
    fn build(config: &Self::Config) -> Result<Arc<GoalMdp>, ConfigError>;

    /// A picture of the world for `pigoal env show`, up to `columns` goals at `zoom`: by
    /// default a contact sheet of goal inputs above their goal states.
    fn show(config: &Self::Config, columns: usize, zoom: usize) -> Result<Shown, ConfigError> {
        let world = Self::build(config)?;
        Shown::contact_sheet(&world, columns, zoom)
    }
}

/// A picture of a world, what it shows, and a caption for each goal in it.
#[derive(Clone, Debug)]
pub struct Shown {
    pub width: usize,
    pub height: usize,
    pub colour: Colour,
    /// Row-major pixels: one byte each in grey, three in RGB.
    pub pixels: Vec<u8>,
    /// What the picture shows, for the line that announces it.
    pub about: String,
    pub captions: Vec<String>,
}

/// The pixels of a [`Shown`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Colour {
    Grey,
    Rgb,
}

impl Shown {
    /// The goal inputs of up to `columns` training goals above their first goal states, as the
    /// agent sees them, each where it is an image; refused where neither is.
    pub fn contact_sheet(world: &GoalMdp, columns: usize, zoom: usize) -> Result<Self, ConfigError> {
        let (sheet, goals) = contact_sheet(world, columns, zoom).ok_or(ConfigError::NoPicture)?;
        Ok(Shown {
            width: sheet.width,
            height: sheet.height,
            colour: Colour::Grey,
            pixels: sheet.pixels,
            about: match (world.spec().goal, world.spec().observation) {
                (InputForm::Image(_), InputForm::Image(_)) => {
                    "top row the goal inputs, bottom row their goal states as the agent sees them"
                }
                (InputForm::Image(_), _) => "the goal inputs (the observations are vectors)",
                _ => "the goal states as the agent sees them (the goal inputs are vectors)",
            }
            .into(),
            captions: goals
                .iter()
                .enumerate()
                .map(|(column, goal)| {
                    format!("column {}: goal {} — {}", column + 1, goal.0, world.goal_label(*goal))
                })
                .collect(),
        })
    }
}
