//! The worlds a run can name: the built-in benchmarks with their presets, and world files
//! (`file:PATH.npz`, [`crate::world_file`]), each a [`Benchmark`], listed once in the table of
//! [`benchmarks!`] below. [`EnvConfig`] is a configuration of any of them, recorded in a run's
//! config.toml as its `[env]` table with the benchmark's name as `env`.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::apartment::{ApartmentConfig, EmbodiedQa, ObjectSearch};
use crate::benchmark::{Benchmark, Shown};
use crate::error::ConfigError;
use crate::object_manipulation::{ObjectManipulation, ObjectManipulationConfig};
use crate::spec::EnvSpec;
use crate::tabular::GoalMdp;
use crate::world_file::benchmark::WorldFiles;
use crate::world_file::{FILE_PREFIX, WorldFile};

/// Declares the benchmarks once: the [`EnvConfig`] enum, one variant per benchmark holding its
/// configuration, and every dispatch from a configuration to its benchmark.
macro_rules! benchmarks {
    ($($(#[doc = $doc:literal])* $(#[cfg($cfg:meta)])? $variant:ident($config:ty) = $tag:literal => $benchmark:ty,)+) => {
        /// The configuration of one world: a built-in benchmark, or a world file.
        #[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
        #[serde(tag = "env", rename_all = "kebab-case")]
        pub enum EnvConfig {
            $($(#[doc = $doc])* $(#[cfg($cfg)])? #[serde(rename = $tag)] $variant($config),)+
        }

        /// Calls `$call` with the benchmark of `$config` as `B` and its configuration as `c`.
        macro_rules! dispatch {
            ($config_value:expr, |$c:ident| $call:expr) => {
                match $config_value {
                    $($(#[cfg($cfg)])? EnvConfig::$variant($c) => {
                        type B = $benchmark;
                        $call
                    })+
                }
            };
        }

        /// Calls `$call` with the benchmark that `$env` names as `B` and its variant's
        /// constructor as `$make`; `None` if no benchmark takes the name.
        macro_rules! named {
            ($env:expr, |$make:ident| $call:expr) => {{
                let env: &str = $env;
                let mut found = None;
                $($(#[cfg($cfg)])? {
                    type B = $benchmark;
                    let $make = EnvConfig::$variant;
                    if found.is_none() && B::is_named(env) {
                        found = Some($call);
                    }
                })+
                found
            }};
        }

        /// Calls `$call` for every benchmark as `B`.
        macro_rules! each {
            ($call:expr) => {{
                $($(#[cfg($cfg)])? {
                    type B = $benchmark;
                    $call;
                })+
            }};
        }

        // The tags above are the benchmarks' own names.
        const _: () = {
            $($(#[cfg($cfg)])? assert!(same(<$benchmark as Benchmark>::NAME, $tag));)+
        };
    };
}

/// Whether two strings are equal, at compile time.
const fn same(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

benchmarks! {
    ObjectManipulation(ObjectManipulationConfig) = "object-manipulation" => ObjectManipulation,
    ObjectSearch(ApartmentConfig) = "object-search" => ObjectSearch,
    EmbodiedQa(ApartmentConfig) = "embodied-qa" => EmbodiedQa,
    /// A world read from a `pigoal-mdp/1` file; its one preset is `file`.
    File(WorldFile) = "file" => WorldFiles,
    #[cfg(test)]
    Toy(crate::toy_benchmark::ToyConfig) = "toy" => crate::toy_benchmark::Toy,
}

/// The names of the built-in benchmarks, in the registry's order.
pub fn env_names() -> Vec<&'static str> {
    let mut names = Vec::new();
    each!(if B::BUILT_IN {
        names.push(B::NAME)
    });
    names
}

/// The error for a name that no benchmark takes.
fn unknown_env(env: &str) -> ConfigError {
    ConfigError::UnknownEnv {
        name: env.into(),
        accepted: format!("{}, or {FILE_PREFIX}PATH.npz", env_names().join(", ")),
    }
}

impl EnvConfig {
    /// The preset `preset` of benchmark `env`, or the world in file PATH for `env` = `file:PATH`
    /// (preset `file`).
    pub fn preset(env: &str, preset: &str) -> Result<Self, ConfigError> {
        let found: Option<Result<Self, ConfigError>> = named!(env, |make| B::preset(env, preset).map(make));
        found.unwrap_or_else(|| Err(unknown_env(env)))
    }

    /// The preset names of benchmark `env`.
    pub fn preset_names(env: &str) -> Result<&'static [&'static str], ConfigError> {
        named!(env, |_make| B::PRESETS).ok_or_else(|| unknown_env(env))
    }

    /// The preset a run of `env` takes when it names none: a benchmark's only preset, if it
    /// has one alone (a world file's `file`); `None` where it has several.
    pub fn only_preset(env: &str) -> Option<&'static str> {
        match Self::preset_names(env) {
            Ok([only]) => Some(only),
            _ => None,
        }
    }

    /// Whether a recorded `[env]` table with `env = "TAG"` is the whole configuration, read as
    /// it is rather than laid over a preset ([`Benchmark::RECORDED_WHOLE`]).
    pub fn is_recorded_whole(tag: &str) -> bool {
        let mut whole = false;
        each!(if B::NAME == tag && B::RECORDED_WHOLE {
            whole = true
        });
        whole
    }

    /// The world's part of a run directory's name, from the name `env` alone
    /// ([`Benchmark::label_of_name`]); an unknown name is its own label.
    pub fn label_of(env: &str) -> String {
        named!(env, |_make| B::label_of_name(env)).unwrap_or_else(|| env.to_string())
    }

    /// The world's name: a built-in benchmark's, or the one a world file gives itself.
    pub fn name(&self) -> &str {
        dispatch!(self, |c| B::name(c))
    }

    /// The world's part of a run directory's name (a world file's is its stem).
    pub fn label(&self) -> String {
        dispatch!(self, |c| B::label(c))
    }

    pub fn spec(&self) -> Result<EnvSpec, ConfigError> {
        dispatch!(self, |c| B::spec(c))
    }

    /// The number of states; an apartment's is known once it is generated (a fraction of a second).
    pub fn num_states(&self) -> Result<usize, ConfigError> {
        dispatch!(self, |c| B::num_states(c))
    }

    /// Total number of goals and how many of them are held out.
    pub fn num_goals(&self) -> Result<(usize, usize), ConfigError> {
        dispatch!(self, |c| B::num_goals(c))
    }

    pub fn layout_seed(&self) -> Result<u64, ConfigError> {
        dispatch!(self, |c| B::layout_seed(c))
    }

    /// Sets the seed of a generated world; a world file's layout is fixed.
    pub fn set_layout_seed(&mut self, seed: u64) -> Result<(), ConfigError> {
        dispatch!(self, |c| B::set_layout_seed(c, seed))
    }

    /// Checks the configuration; for a world file, that the file still holds the recorded world.
    pub fn validate(&self) -> Result<(), ConfigError> {
        dispatch!(self, |c| B::validate(c))
    }

    /// Generates the world (renders every state and goal, embeds text goals), or reads it.
    pub fn build(&self) -> Result<Arc<GoalMdp>, ConfigError> {
        dispatch!(self, |c| B::build(c))
    }

    /// A picture of the world, for `pigoal env show` ([`Benchmark::show`]).
    pub fn show(&self, columns: usize, zoom: usize) -> Result<Shown, ConfigError> {
        dispatch!(self, |c| B::show(c, columns, zoom))
    }
}
