//! The configuration of one run — what to train, on which benchmark, for how long, how often to
//! log, evaluate and checkpoint, and every hyper-parameter — as one TOML file.
//!
//! A run's `config.toml` is the fully resolved configuration. A user's config file may give any
//! part of it; it is layered as: the preset of the benchmark and the defaults (of
//! [`Schedule`] here, of [`AgentConfig`] in the agents crate), then the file, then the flags,
//! then `--set KEY=VALUE`. Every layer is checked key by key, so an error names the file or
//! flag, the key, and what is accepted.
//!
//! ```toml
//! method = "dqn"
//! seed = 3
//! steps = 20000
//! preset = "small"
//!
//! [schedule]
//! eval_interval = 2000
//!
//! [env]
//! env = "object-manipulation"
//! goals = 12
//!
//! [agent]
//! beta = 0.1
//! ```

use std::path::{Path, PathBuf};

use pigoal_agents::{AgentConfig, Method};
use pigoal_envs::{EnvConfig, object_manipulation};
use serde::{Deserialize, Serialize};

use crate::overrides::{self, OverrideError};

/// The built-in default run: PI-Goal on Object Manipulation `tiny` for 5,000 steps, which shows
/// learning in about five minutes on a 2-core CPU (README, Quick start).
pub const DEFAULT_ENV: &str = object_manipulation::NAME;
pub const DEFAULT_PRESET: &str = "tiny";
pub const DEFAULT_METHOD: Method = Method::PiGoal;
pub const DEFAULT_STEPS: usize = 5_000;

/// Everything that determines a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    pub method: Method,
    /// Seed of the networks, the agent's generator and the training episodes.
    pub seed: u64,
    /// Environment steps to train for.
    pub steps: usize,
    /// The preset the `env` table started from; the table itself is complete.
    pub preset: String,
    pub schedule: Schedule,
    pub env: EnvConfig,
    pub agent: AgentConfig,
    /// Pre-training of ψ before reinforcement learning; absent: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pretrain: Option<Pretrain>,
}

/// Pre-training of PI-Goal's state encoder ψ by Eq. (3) on collected trajectories before
/// reinforcement learning starts (section IV-D; `pigoal collect` makes the data).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pretrain {
    /// The trajectories file.
    pub data: PathBuf,
    /// Gradient steps of Eq. (3), each on `agent.batch_size` adjacent frame pairs.
    pub steps: usize,
}

/// How often a run logs, evaluates and checkpoints, in environment steps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Schedule {
    /// Steps between metrics rows.
    pub log_interval: usize,
    /// Steps between greedy evaluations (each at the first metrics row past a multiple).
    pub eval_interval: usize,
    /// Greedy evaluation episodes, rounded up to a multiple of the number of goals so that
    /// every goal is commanded equally often.
    pub eval_episodes: usize,
    /// ε of the evaluation policy: 0 is greedy. Greedy policies of DQN can loop for ever in a
    /// deterministic world (the apartments show it); DQN's Atari evaluations used 0.05.
    pub eval_epsilon: f64,
    /// Steps between checkpoints (each at the first metrics row past a multiple; the last
    /// step always gets one).
    pub checkpoint_interval: usize,
}

impl Default for Schedule {
    fn default() -> Self {
        Self {
            log_interval: 1_000,
            eval_interval: 1_000,
            eval_episodes: 200,
            eval_epsilon: 0.0,
            checkpoint_interval: 10_000,
        }
    }
}

/// The most environment steps a run may take: a billion, beyond any study of the paper's.
pub const MAX_STEPS: usize = 1_000_000_000;
/// The most evaluation episodes per evaluation: each runs at every evaluation.
pub const MAX_EVAL_EPISODES: usize = 100_000;

/// The largest seed: a run's config.toml holds it as a TOML integer, a signed 64-bit one.
pub const MAX_SEED: u64 = i64::MAX as u64;

/// This machine's physical memory, where it can be read (Linux).
pub fn physical_memory() -> Option<usize> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = meminfo.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: usize = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

impl Schedule {
    /// The steps at which a run of `steps` steps over `num_envs` environments writes a
    /// metrics row, each with whether an evaluation runs there: a row at the first step past
    /// each multiple of `log_interval` and at the last step; an evaluation at the rows past a
    /// multiple of `eval_interval` and at the last. What the training loop writes, so that
    /// `--resume` can check a run's files against it.
    pub fn rows(&self, steps: usize, num_envs: usize) -> Vec<(usize, bool)> {
        let crossed = |every: usize, now: usize| now / every > (now - num_envs) / every;
        (1..=steps / num_envs)
            .map(|k| k * num_envs)
            .filter(|&now| crossed(self.log_interval, now) || now == steps)
            .map(|now| (now, crossed(self.eval_interval, now) || now == steps))
            .collect()
    }
}

/// A configuration that cannot be used; one line naming the file or flag, the key or value,
/// and what is accepted.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RunConfigError {
    #[error("{0}")]
    Invalid(String),
    #[error("cannot read config {}", path.display())]
    Read { path: std::path::PathBuf, source: pigoal_envs::Cause },
    /// The benchmark's own error, with the causes beneath it (a world file's zip or JSON error).
    #[error(transparent)]
    World(#[from] pigoal_envs::ConfigError),
}

impl From<OverrideError> for RunConfigError {
    fn from(error: OverrideError) -> Self {
        RunConfigError::Invalid(error.0)
    }
}

/// The choices given on the command line, each overriding the file's.
#[derive(Clone, Debug, Default)]
pub struct Choices {
    pub env: Option<String>,
    pub preset: Option<String>,
    pub method: Option<Method>,
    pub seed: Option<u64>,
    pub steps: Option<usize>,
    pub layout_seed: Option<u64>,
    /// `KEY=VALUE`, where KEY is `env.K`, `agent.K`, `schedule.K` or a bare key of one of them.
    pub sets: Vec<String>,
    pub pretrain: Option<Pretrain>,
}

const TOP_LEVEL_KEYS: [&str; 8] =
    ["method", "seed", "steps", "preset", "schedule", "env", "agent", "pretrain"];

impl RunConfig {
    /// Reads a config file and layers `choices` over it (see the module docs).
    pub fn from_file(path: &Path, choices: &Choices) -> Result<Self, RunConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| RunConfigError::Read { path: path.into(), source: pigoal_envs::Cause::new(e) })?;
        let table: toml::Table = toml::from_str(&text).map_err(|e| {
            RunConfigError::Invalid(format!(
                "{}: {}",
                path.display(),
                e.to_string().replace('\n', " ").trim()
            ))
        })?;
        Self::resolve(&table, &path.display().to_string(), choices)
    }

    /// The defaults with `choices` layered over them.
    pub fn from_choices(choices: &Choices) -> Result<Self, RunConfigError> {
        Self::resolve(&toml::Table::new(), "", choices)
    }

    /// Layers `table` (from `source`) and then `choices` over the defaults.
    pub fn resolve(table: &toml::Table, source: &str, choices: &Choices) -> Result<Self, RunConfigError> {
        if let Some(key) = table.keys().find(|k| !TOP_LEVEL_KEYS.contains(&k.as_str())) {
            return Err(RunConfigError::Invalid(format!(
                "{source}: unknown key '{key}' (accepted: {})",
                TOP_LEVEL_KEYS.join(", ")
            )));
        }
        let sub_table = |name: &str| -> Result<Vec<(String, toml::Value)>, RunConfigError> {
            match table.get(name) {
                None => Ok(Vec::new()),
                Some(toml::Value::Table(t)) => Ok(t.iter().map(|(k, v)| (k.clone(), v.clone())).collect()),
                Some(other) => Err(RunConfigError::Invalid(format!(
                    "{source}: '{name}' is a {}, accepted: a table [{name}]",
                    other.type_str()
                ))),
            }
        };
        let file_env = sub_table("env")?;
        // The file's values are read (and type-checked) even where a flag overrides them: a
        // bad key in a file is refused whatever the command line says.
        let file_method = match table.get("method") {
            Some(value) => Some(
                Method::parse(&string(value, source, "method")?)
                    .map_err(|e| RunConfigError::Invalid(e.to_string()))?,
            ),
            None => None,
        };
        let method = choices.method.or(file_method).unwrap_or(DEFAULT_METHOD);
        let file_env_name = match file_env.iter().find(|(k, _)| k == "env") {
            Some((_, value)) => Some(string(value, source, "env.env")?),
            None => None,
        };
        let env_name = choices.env.clone().or(file_env_name).unwrap_or_else(|| DEFAULT_ENV.to_string());
        let file_preset = table.get("preset").map(|value| string(value, source, "preset")).transpose()?;
        let preset = choices
            .preset
            .clone()
            .or(file_preset)
            .unwrap_or_else(|| EnvConfig::only_preset(&env_name).unwrap_or(DEFAULT_PRESET).to_string());
        let file_seed = table.get("seed").map(|value| integer(value, source, "seed")).transpose()?;
        let seed = choices.seed.or(file_seed.map(|s| s as u64)).unwrap_or(0);
        let file_steps = table.get("steps").map(|value| integer(value, source, "steps")).transpose()?;
        let steps = choices.steps.or(file_steps.map(|s| s as usize)).unwrap_or(DEFAULT_STEPS);

        let mut env = if EnvConfig::is_recorded_whole(&env_name) && choices.env.is_none() {
            recorded_world_file(&file_env, source)?
        } else {
            let file_env: Vec<_> = file_env.into_iter().filter(|(k, _)| k != "env").collect();
            let env = EnvConfig::preset(&env_name, &preset)?;
            overrides::apply_values(&env, &file_env, &["env"], &format!("{source} [env]"))?
        };
        let (env_sets, agent_sets, schedule_sets) = split_sets(&choices.sets, &env)?;
        if let Some(layout_seed) = choices.layout_seed {
            env.set_layout_seed(layout_seed)?;
        }
        env = overrides::apply_values(&env, &env_sets, &["env"], "--set")?;
        let agent = overrides::apply_values(
            &AgentConfig::default(),
            &sub_table("agent")?,
            &[],
            &format!("{source} [agent]"),
        )?;
        let agent = overrides::apply_values(&agent, &agent_sets, &[], "--set")?;
        let schedule = overrides::apply_values(
            &Schedule::default(),
            &sub_table("schedule")?,
            &[],
            &format!("{source} [schedule]"),
        )?;
        let schedule = overrides::apply_values(&schedule, &schedule_sets, &[], "--set")?;
        let pretrain = match (&choices.pretrain, table.get("pretrain")) {
            (Some(pretrain), _) => Some(pretrain.clone()),
            (None, Some(value)) => Some(value.clone().try_into::<Pretrain>().map_err(|e| {
                RunConfigError::Invalid(format!(
                    "{source} [pretrain]: {} (accepted: data = \"FILE\", steps = N)",
                    e.message().trim()
                ))
            })?),
            (None, None) => None,
        };
        let config = RunConfig { method, seed, steps, preset, schedule, env, agent, pretrain };
        config.validate()?;
        Ok(config)
    }

    /// Checks the values that cannot work, naming the key and the accepted range.
    pub fn validate(&self) -> Result<(), RunConfigError> {
        self.env.validate()?;
        self.agent.validate().map_err(|e| RunConfigError::Invalid(e.0))?;
        for (key, value) in [
            ("steps", self.steps),
            ("schedule.log_interval", self.schedule.log_interval),
            ("schedule.eval_interval", self.schedule.eval_interval),
            ("schedule.eval_episodes", self.schedule.eval_episodes),
            ("schedule.checkpoint_interval", self.schedule.checkpoint_interval),
        ] {
            if value == 0 {
                return Err(RunConfigError::Invalid(format!("{key} = 0 cannot work (accepted 1 or more)")));
            }
        }
        let num_envs = self.agent.num_envs;
        if !self.steps.is_multiple_of(num_envs) {
            return Err(RunConfigError::Invalid(format!(
                "steps = {} is not a multiple of agent.num_envs = {num_envs}: every step steps all environments (accepted: e.g. {})",
                self.steps,
                self.steps.div_ceil(num_envs) * num_envs
            )));
        }
        if self.seed > MAX_SEED {
            return Err(RunConfigError::Invalid(format!(
                "seed = {} is too large: config.toml holds it as a TOML integer (accepted 0 to {MAX_SEED})",
                self.seed
            )));
        }
        for (key, value, most) in [
            ("steps", self.steps, MAX_STEPS),
            ("schedule.eval_episodes", self.schedule.eval_episodes, MAX_EVAL_EPISODES),
        ] {
            if value > most {
                return Err(RunConfigError::Invalid(format!(
                    "{key} = {value} is too large (accepted 1 to {most})"
                )));
            }
        }
        let needed = self.replay_bytes(&self.env.spec()?);
        if let Some(total) = physical_memory()
            && 2 * needed > total
        {
            let gib = |bytes: usize| bytes as f64 / (1u64 << 30) as f64;
            let per_frame = needed / self.agent.replay_capacity.min(self.steps + num_envs).max(1);
            return Err(RunConfigError::Invalid(format!(
                "agent.replay_capacity = {} needs about {:.1} GiB for the replay memory and as much again to checkpoint it, more than this machine's {:.1} GiB (accepted here: at most about {} frames)",
                self.agent.replay_capacity,
                gib(needed),
                gib(total),
                total / 2 / per_frame.max(1)
            )));
        }
        if !(0.0..=1.0).contains(&self.schedule.eval_epsilon) {
            return Err(RunConfigError::Invalid(format!(
                "schedule.eval_epsilon = {} cannot work (accepted 0 to 1)",
                self.schedule.eval_epsilon
            )));
        }
        if let Some(pretrain) = &self.pretrain {
            if !self.method.learns_state_encoder_psi() {
                return Err(RunConfigError::Invalid(format!(
                    "pre-training ψ needs a method with ψ, not {} (accepted: pi-goal and its variants)",
                    self.method
                )));
            }
            if pretrain.steps == 0 {
                return Err(RunConfigError::Invalid(
                    "pretrain.steps = 0 cannot work (accepted 1 or more)".into(),
                ));
            }
        }
        Ok(())
    }

    /// About how many bytes the replay memory reaches: the frames the run can store (its
    /// capacity, or all its steps if fewer) with their links, an episode's goal per two frames,
    /// and the goal-state pairs.
    fn replay_bytes(&self, spec: &pigoal_envs::EnvSpec) -> usize {
        let goal = match spec.goal {
            pigoal_envs::InputForm::Image(shape) => shape.len(),
            pigoal_envs::InputForm::Vector { dim } => 4 * dim,
        };
        let frames = self.agent.replay_capacity.min(self.steps + self.agent.num_envs);
        let pairs = self.agent.goal_state_capacity.min(self.steps);
        let frame = spec.observation.len() + 32;
        frames
            .saturating_mul(frame + goal / 2)
            .saturating_add(pairs.saturating_mul(spec.observation.len() + goal))
    }

    /// The resolved configuration as the TOML of a run's `config.toml`.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a run configuration is a TOML table")
    }

    /// The first key (dotted) whose value differs between two configurations, as
    /// "KEY = A, not B" (A this one's, B the other's), if any.
    pub fn first_difference(&self, other: &RunConfig) -> Option<String> {
        let (a, b) = (toml::Table::try_from(self).ok()?, toml::Table::try_from(other).ok()?);
        first_difference(&a, &b, "")
    }

    /// A run directory name: ENV-PRESET-METHOD-sSEED, where a world file's ENV is its stem.
    pub fn run_name(&self) -> String {
        format!("{}-{}-{}-s{}", self.env.label(), self.preset, self.method, self.seed)
    }
}

fn first_difference(a: &toml::Table, b: &toml::Table, prefix: &str) -> Option<String> {
    let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
    for key in keys {
        let path = if prefix.is_empty() { key.clone() } else { format!("{prefix}.{key}") };
        match (a.get(key), b.get(key)) {
            (Some(toml::Value::Table(x)), Some(toml::Value::Table(y))) => {
                if let Some(found) = first_difference(x, y, &path) {
                    return Some(found);
                }
            }
            (x, y) if x != y => {
                let show = |v: Option<&toml::Value>| match v {
                    // f32 keys come through TOML as f64: show them as the f32 they are.
                    Some(toml::Value::Float(f)) if (*f as f32) as f64 == *f => (*f as f32).to_string(),
                    Some(v) => v.to_string(),
                    None => "absent".to_string(),
                };
                return Some(format!("{path} = {}, not {}", show(x), show(y)));
            }
            _ => {}
        }
    }
    None
}

/// The world file a run's `config.toml` records (`[env] env = "file"`, its path, name and
/// SHA-256); checked against the file by [`RunConfig::validate`].
fn recorded_world_file(env: &[(String, toml::Value)], source: &str) -> Result<EnvConfig, RunConfigError> {
    let table: toml::Table = env.iter().cloned().collect();
    toml::Value::Table(table).try_into::<EnvConfig>().map_err(|e| {
        RunConfigError::Invalid(format!(
            "{source} [env]: {} (accepted for env = \"{WORLD_FILE_TAG}\": path, name and sha256, as a run records them; name a new world file as env = \"file:PATH\")",
            e.message().trim()
        ))
    })
}

/// The tag of a recorded world file in a run's `[env]` table.
const WORLD_FILE_TAG: &str = "file";

/// Sorts `--set` assignments into the env, agent and schedule tables.
#[allow(clippy::type_complexity)]
fn split_sets(
    sets: &[String],
    env: &EnvConfig,
) -> Result<
    (Vec<(String, toml::Value)>, Vec<(String, toml::Value)>, Vec<(String, toml::Value)>),
    RunConfigError,
> {
    let env_keys = overrides::keys(env, &["env"]);
    let agent_keys = overrides::keys(&AgentConfig::default(), &[]);
    let schedule_keys = overrides::keys(&Schedule::default(), &[]);
    let accepted = || {
        let mut all = Vec::new();
        for (table, keys) in [("env", &env_keys), ("agent", &agent_keys), ("schedule", &schedule_keys)] {
            all.extend(keys.iter().map(|k| format!("{table}.{k}")));
        }
        all
    };
    let (mut env, mut agent, mut schedule) = (Vec::new(), Vec::new(), Vec::new());
    for assignment in sets {
        let (key, value) = overrides::parse_assignment(assignment, accepted)?;
        let (table, bare) = match key.split_once('.') {
            Some((table, bare)) => (Some(table), bare.to_string()),
            None => (None, key.clone()),
        };
        let target = match table {
            Some("env") => &mut env,
            Some("agent") => &mut agent,
            Some("schedule") => &mut schedule,
            None if env_keys.contains(&bare) => &mut env,
            None if agent_keys.contains(&bare) => &mut agent,
            None if schedule_keys.contains(&bare) => &mut schedule,
            _ => {
                return Err(RunConfigError::Invalid(format!(
                    "--set: unknown key '{key}' (accepted: {})",
                    accepted().join(", ")
                )));
            }
        };
        target.push((bare, value));
    }
    Ok((env, agent, schedule))
}

fn string(value: &toml::Value, source: &str, key: &str) -> Result<String, RunConfigError> {
    value.as_str().map(str::to_string).ok_or_else(|| {
        RunConfigError::Invalid(format!(
            "{source}: {key} = {value} is a {}, accepted: a string",
            value.type_str()
        ))
    })
}

fn integer(value: &toml::Value, source: &str, key: &str) -> Result<i64, RunConfigError> {
    value.as_integer().filter(|&v| v >= 0).ok_or_else(|| {
        RunConfigError::Invalid(format!(
            "{source}: {key} = {value} cannot work, accepted: an integer, 0 or more"
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn resolve(text: &str, choices: &Choices) -> Result<RunConfig, RunConfigError> {
        RunConfig::resolve(&toml::from_str(text).unwrap(), "run.toml", choices)
    }

    #[test]
    fn a_files_bad_value_is_refused_even_where_a_flag_overrides_it() {
        let flags =
            Choices { steps: Some(800), seed: Some(1), preset: Some("tiny".into()), ..Choices::default() };
        for (text, expected) in [
            ("steps = \"ten\"", "run.toml: steps = \"ten\" cannot work"),
            ("seed = -1", "run.toml: seed = -1 cannot work"),
            ("preset = 3", "preset"),
        ] {
            let error = resolve(text, &flags).unwrap_err().to_string();
            assert!(error.contains(expected), "{text}: {error}");
        }
        let seed = Choices { seed: Some(u64::MAX), ..Choices::default() };
        assert!(resolve("", &seed).unwrap_err().to_string().contains("accepted 0 to 9223372036854775807"));
    }

    #[test]
    fn rows_fall_at_the_first_step_past_each_interval_and_at_the_last() {
        let schedule = Schedule { log_interval: 300, eval_interval: 600, ..Schedule::default() };
        // 8 environments: steps 8, 16, …; 304 is the first past 300, 600 itself is a multiple.
        assert_eq!(schedule.rows(1000, 8), [(304, false), (600, true), (904, false), (1000, true)]);
        assert_eq!(schedule.rows(16, 8), [(16, true)]);
    }

    /// A first-edition Object Search run (pinned build c62f2f1) predates `wordings_per_object`:
    /// its config reads back as the world it ran, one wording per product.
    #[test]
    fn a_config_from_before_wordings_reads_as_one_wording_per_product() {
        let file = include_str!(
            "../../../study/table1/object-search-dqn/runs/object-search-small-dqn-s0/config.toml"
        );
        assert!(!file.contains("wordings_per_object"));
        let config = resolve(file, &Choices::default()).unwrap();
        let EnvConfig::ObjectSearch(env) = &config.env else { panic!("an Object Search run") };
        assert_eq!(
            env,
            &pigoal_envs::apartment::ApartmentConfig::preset(
                pigoal_envs::apartment::Task::ObjectSearch,
                "small"
            )
            .unwrap()
        );
    }

    #[test]
    fn defaults_then_file_then_flags_then_sets() {
        let file = "method = \"dqn\"\nseed = 3\nsteps = 904\n[agent]\nbeta = 0.5\ngamma = 0.9\n[env]\ngoals = 8\n[schedule]\neval_episodes = 16\n";
        let choices = Choices {
            seed: Some(7),
            sets: vec!["agent.gamma=0.95".into(), "max_steps=12".into(), "log_interval=300".into()],
            ..Default::default()
        };
        let config = resolve(file, &choices).unwrap();
        assert_eq!(config.method, Method::Dqn);
        assert_eq!((config.seed, config.steps), (7, 904));
        assert_eq!((config.agent.beta, config.agent.gamma), (0.5, 0.95));
        assert_eq!(config.schedule, Schedule { eval_episodes: 16, log_interval: 300, ..Schedule::default() });
        let EnvConfig::ObjectManipulation(env) = &config.env else { panic!("the default benchmark") };
        assert_eq!((env.goals, env.max_steps), (8, 12));
        assert_eq!(config.agent.learning_rate, AgentConfig::default().learning_rate);

        // The resolved config reads back as itself, and changes are found by key.
        let again = resolve(&config.to_toml(), &Choices::default()).unwrap();
        assert_eq!(again, config);
        let other = RunConfig { agent: AgentConfig { beta: 0.1, ..config.agent.clone() }, ..config.clone() };
        assert_eq!(config.first_difference(&other).as_deref(), Some("agent.beta = 0.5, not 0.1"));
        assert_eq!(config.first_difference(&config), None);
    }

    #[test]
    fn bad_files_are_refused_naming_the_file_the_key_and_what_is_accepted() {
        let bad = |text: &str| resolve(text, &Choices::default()).unwrap_err().to_string();
        assert!(bad("colour = 1").starts_with("run.toml: unknown key 'colour' (accepted: method, seed"));
        assert!(
            bad("[agent]\ncolour = 1")
                .starts_with("run.toml [agent]: unknown key 'colour' (accepted: adam_epsilon")
        );
        let wrong_type = bad("[agent]\nbeta = \"high\"");
        assert!(wrong_type.starts_with("run.toml [agent]: beta = \"high\": invalid type"), "{wrong_type}");
        assert!(bad("[agent]\ngamma = 3.0").starts_with("gamma = 3"));
        assert!(bad("method = \"sac\"").starts_with("unknown method 'sac' (accepted: pi-goal, dqn"));
        assert!(bad("[env]\nenv = \"atari\"").contains("atari"));
        assert!(bad("steps = -4").starts_with("run.toml: steps = -4 cannot work"));
        assert!(bad("agent = 3").starts_with("run.toml: 'agent' is a integer, accepted: a table [agent]"));
        assert!(bad("[schedule]\nlog_interval = 0").starts_with("schedule.log_interval = 0 cannot work"));
        assert!(bad("[schedule]\neval_epsilon = 1.5").starts_with("schedule.eval_epsilon = 1.5 cannot work"));
        let set = Choices { sets: vec!["colour=1".into()], ..Default::default() };
        assert!(
            resolve("", &set)
                .unwrap_err()
                .to_string()
                .starts_with("--set: unknown key 'colour' (accepted: env.")
        );
    }
}
