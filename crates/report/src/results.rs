//! A sweep's results as the report needs them: for every run of the manifest, where it stands,
//! its learning curve and its success per goal, grouped by task (benchmark and preset) and by
//! method (with the run's grid values), seeds as replicates.

use std::collections::{BTreeMap, BTreeSet};

use pigoal_experiment::RunState;
use pigoal_experiment::run_dir::{Provenance, RunDir};
use pigoal_experiment::sweep::{PlannedRun, SweepDir};
use pigoal_experiment::{FileError, Method, MetricsTable};

use crate::ReportError;

/// Which success rate a report is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Metric {
    /// Greedy success on the fixed evaluation episodes (`eval_success_rate`).
    Eval,
    /// ε-greedy success over the last training episodes (`train_success_rate`).
    Train,
    /// Greedy success on the held-out goals (`held_out_success_rate`).
    HeldOut,
}

impl Metric {
    pub fn column(self) -> &'static str {
        match self {
            Metric::Eval => "eval_success_rate",
            Metric::Train => "train_success_rate",
            Metric::HeldOut => "held_out_success_rate",
        }
    }

    /// The goal pool of `evaluations.jsonl` that holds this metric per goal; `None` for the
    /// training success, which is not kept per goal.
    pub fn pool(self) -> Option<&'static str> {
        match self {
            Metric::Eval => Some("train"),
            Metric::Train => None,
            Metric::HeldOut => Some("held-out"),
        }
    }

    pub fn describe(self) -> &'static str {
        match self {
            Metric::Eval => "greedy success rate on the fixed evaluation episodes of the train goals",
            Metric::Train => "ε-greedy success rate over the last 100 training episodes",
            Metric::HeldOut => "greedy success rate on the held-out goals",
        }
    }

    pub fn parse(name: &str) -> Result<Self, ReportError> {
        match name {
            "eval" => Ok(Metric::Eval),
            "train" => Ok(Metric::Train),
            "held-out" => Ok(Metric::HeldOut),
            _ => Err(ReportError::Invalid(format!(
                "unknown metric '{name}' (accepted: eval, train, held-out)"
            ))),
        }
    }
}

/// The PI-Goal variant without its infomin terms: PI-Goal at β = 0, as Fig. 5 reads it.
pub const WITHOUT_INFOMIN: Method = Method::PiGoalNoInfomin;

/// One run of the sweep and what it has written.
#[derive(Clone, Debug)]
pub struct RunResult {
    pub run: PlannedRun,
    pub state: RunState,
    /// (env steps, success rate) at every row that has the metric.
    pub curve: Vec<(usize, f64)>,
    /// The git commit of the build that made the run (`provenance.json`); `None` before it
    /// started.
    pub commit: Option<String>,
    /// The environment steps the run is configured for (its `config.toml`'s `steps`); `None`
    /// where it has no readable configuration.
    pub planned_steps: Option<usize>,
    /// PI-Goal's β as configured (its `config.toml`'s `agent.beta`), whether a grid, a `--set`
    /// or the default gave it, so that Fig. 5 can set the tuned β of Table I's runs beside a
    /// sweep of the others; 0 for `pi-goal-no-infomin`, which drops the terms β weighs.
    pub beta: Option<f64>,
    /// The gradient steps of ψ's pre-training before the run (its `config.toml`'s
    /// `[pretrain] steps`, section IV-D); `None` for a run without.
    pub pretrain_steps: Option<usize>,
    /// The run's configuration setting by setting, named as `--set` names them (`learning_rate`,
    /// `eval_interval`, `pretrain_data`), without its seed and its bookkeeping (`BOOKKEEPING`);
    /// `None` where it has no readable `config.toml`.
    pub settings: Option<BTreeMap<String, String>>,
    /// `KEY=VALUE` for each setting that sets this run apart from the other runs of its method,
    /// grid values and task in the same report ([`tell_apart`]); empty where none does.
    pub apart: Vec<String>,
    /// The success per goal at the run's last evaluation of the metric's pool, in the
    /// evaluation's goal order; empty before one, or for the training success.
    pub per_goal: Vec<GoalSuccess>,
}

/// One goal's greedy success at an evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct GoalSuccess {
    /// The goal as the benchmark names it (a pose, an instruction, a question).
    pub label: String,
    pub rate: f64,
}

impl RunResult {
    /// The task this run belongs to: "benchmark / preset".
    pub fn task(&self) -> String {
        format!("{} / {}", self.run.env, self.run.preset)
    }

    /// The method as the report names it: the method, then the run's grid values, then
    /// `pretrain_steps=N` where ψ was pre-trained (a config file's choice, not a grid's, which
    /// must still keep the run apart from the same method without), then the settings that
    /// set it apart from runs that would otherwise share its name ([`tell_apart`]).
    pub fn method(&self) -> String {
        self.name_before_apart().into_iter().chain(self.apart.iter().cloned()).collect::<Vec<_>>().join(" ")
    }

    fn name_before_apart(&self) -> Vec<String> {
        let pretrain = self.pretrain_steps.map(|steps| format!("pretrain_steps={steps}"));
        std::iter::once(self.run.method.to_string())
            .chain(self.run.grid.iter().cloned())
            .chain(pretrain)
            .collect()
    }

    /// The success rate at the first row at or after `step`, if the run got there.
    pub fn at(&self, step: usize) -> Option<f64> {
        self.curve.iter().find(|(s, _)| *s >= step).map(|(_, v)| *v)
    }

    /// The success rate of the last row.
    pub fn last(&self) -> Option<f64> {
        self.curve.last().map(|(_, v)| *v)
    }
}

/// Every run of a sweep, in manifest order.
pub fn load(sweep: &SweepDir, metric: Metric) -> Result<Vec<RunResult>, ReportError> {
    let runs = sweep.read_manifest()?;
    runs.into_iter()
        .map(|run| {
            let run_dir = sweep.run_dir(&run);
            if !sweep.has_run_dir(&run) {
                let dir = run_dir.path().to_path_buf();
                return Err(ReportError::MissingRun { manifest: sweep.manifest_path(), run: run.name, dir });
            }
            let state = sweep.state(&run);
            let path = run_dir.metrics_path();
            let curve = match std::fs::read_to_string(&path) {
                Ok(text) => curve(&text, metric).map_err(|reason| ReportError::Metrics { path, reason })?,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
                Err(source) => return Err(FileError { action: "read", path, source }.into()),
            };
            let commit = std::fs::read_to_string(run_dir.provenance_path())
                .ok()
                .and_then(|text| serde_json::from_str::<Provenance>(&text).ok())
                .map(|provenance| provenance.git_commit);
            let config = configuration(&run_dir.config_path());
            let planned_steps = config.as_ref().and_then(planned_steps);
            let beta = if run.method == WITHOUT_INFOMIN { Some(0.0) } else { config.as_ref().and_then(beta) };
            let pretrain_steps = config.as_ref().and_then(pretrain_steps);
            let settings = config.as_ref().map(settings);
            let per_goal = match metric.pool() {
                Some(pool) => last_per_goal(&run_dir, pool)?,
                None => Vec::new(),
            };
            Ok(RunResult {
                run,
                state,
                curve,
                commit,
                planned_steps,
                beta,
                pretrain_steps,
                settings,
                apart: Vec::new(),
                per_goal,
            })
        })
        .collect()
}

/// The settings in which one method's runs may differ and still be its replicates: the seed,
/// and where and how often a run writes (not what it learns or how it is measured).
const BOOKKEEPING: [&str; 3] = ["seed", "checkpoint_interval", "log_interval"];

/// Names apart the runs that one report would otherwise pool as seeds of one method although
/// their configurations differ in more than the seed: two sweeps of `pi-goal`, one at `--set
/// learning_rate=0.001` and one at 0.0003, are two methods. Among the runs of a task that
/// share a name, every setting in which their configurations differ is added to each one's
/// name as `KEY=VALUE` (`KEY=unset` where a run's configuration lacks it). A run without a
/// readable configuration keeps its name.
pub fn tell_apart(results: &mut [RunResult]) {
    let name = |r: &RunResult| (r.task(), r.name_before_apart());
    for shared in distinct(results.iter(), name) {
        let group: Vec<usize> = (0..results.len())
            .filter(|&i| name(&results[i]) == shared && results[i].settings.is_some())
            .collect();
        let settings = |i: usize| results[i].settings.as_ref().expect("the group holds runs with settings");
        let keys: BTreeSet<&String> = group.iter().flat_map(|&i| settings(i).keys()).collect();
        let differing: Vec<String> = keys
            .into_iter()
            .filter(|key| group.iter().any(|&i| settings(i).get(*key) != settings(group[0]).get(*key)))
            .cloned()
            .collect();
        let apart: Vec<Vec<String>> = group
            .iter()
            .map(|&i| {
                differing
                    .iter()
                    .map(|key| format!("{key}={}", settings(i).get(key).map_or("unset", String::as_str)))
                    .collect()
            })
            .collect();
        for (i, apart) in group.into_iter().zip(apart) {
            results[i].apart = apart;
        }
    }
}

/// A configuration's settings by the names `--set` takes: the `[env]`, `[agent]` and
/// `[schedule]` tables' keys bare, the top level's as they are, another table's as
/// `TABLE_KEY` (`pretrain_data`); values as TOML writes them, strings unquoted.
fn settings(config: &toml::Table) -> BTreeMap<String, String> {
    let render = |value: &toml::Value| value.as_str().map_or_else(|| value.to_string(), str::to_string);
    let mut settings = BTreeMap::new();
    for (key, value) in config {
        match value {
            toml::Value::Table(table) => {
                for (inner, value) in table {
                    let name = match key.as_str() {
                        "env" | "agent" | "schedule" => inner.clone(),
                        _ => format!("{key}_{inner}"),
                    };
                    settings.insert(name, render(value));
                }
            }
            value => {
                settings.insert(key.clone(), render(value));
            }
        }
    }
    settings.retain(|key, _| !BOOKKEEPING.contains(&key.as_str()));
    settings
}

/// The success per goal at the last evaluation of `pool` in the run's `evaluations.jsonl`; a
/// file that does not parse is refused, naming it.
fn last_per_goal(run_dir: &RunDir, pool: &str) -> Result<Vec<GoalSuccess>, ReportError> {
    let evaluations = run_dir
        .read_evaluations()
        .map_err(|e| ReportError::Metrics { path: run_dir.evaluations_path(), reason: e.to_string() })?;
    let Some(last) = evaluations.into_iter().rev().find(|e| e.pool == pool) else {
        return Ok(Vec::new());
    };
    Ok(last
        .per_goal
        .into_iter()
        .filter(|g| g.episodes > 0)
        .map(|g| GoalSuccess { rate: g.successes as f64 / g.episodes as f64, label: g.label })
        .collect())
}

/// A run's `config.toml`, where it reads.
fn configuration(config: &std::path::Path) -> Option<toml::Table> {
    toml::from_str(&std::fs::read_to_string(config).ok()?).ok()
}

fn planned_steps(config: &toml::Table) -> Option<usize> {
    usize::try_from(config.get("steps")?.as_integer()?).ok()
}

fn pretrain_steps(config: &toml::Table) -> Option<usize> {
    usize::try_from(config.get("pretrain")?.get("steps")?.as_integer()?).ok()
}

fn beta(config: &toml::Table) -> Option<f64> {
    let beta = config.get("agent")?.get("beta")?;
    beta.as_float().or_else(|| beta.as_integer().map(|b| b as f64))
}

/// The (step, success rate) rows of a metrics file that have `metric`: a file that does not
/// parse, lacks the columns, or holds a rate outside [0, 1] is refused, naming the row.
fn curve(text: &str, metric: Metric) -> Result<Vec<(usize, f64)>, String> {
    let table = MetricsTable::parse(text).map_err(|e| e.to_string())?;
    let column = |name: &str| table.column(name).ok_or_else(|| format!("no column {name}"));
    let (steps, values) = (column("env_steps")?, column(metric.column())?);
    let mut curve = Vec::new();
    for (row, (step, value)) in steps.into_iter().zip(values).enumerate() {
        let line = row + 2;
        let step = step.filter(|s| s.is_finite() && *s >= 0.0 && s.fract() == 0.0);
        let step = step.ok_or_else(|| format!("line {line}: env_steps is not a step"))?;
        match value {
            Some(rate) if (0.0..=1.0).contains(&rate) => curve.push((step as usize, rate)),
            Some(rate) => {
                return Err(format!("line {line}: {} = {rate} is not a rate in [0, 1]", metric.column()));
            }
            None => {}
        }
    }
    Ok(curve)
}

/// The builds the runs of `results` came from: each commit with its number of runs, the most
/// frequent first.
pub fn commits(results: &[RunResult]) -> Vec<(String, usize)> {
    let mut counts: Vec<(String, usize)> = distinct(results, |r| r.commit.clone())
        .into_iter()
        .flatten()
        .map(|commit| {
            let runs = results.iter().filter(|r| r.commit.as_ref() == Some(&commit)).count();
            (commit, runs)
        })
        .collect();
    counts.sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
    counts
}

/// The distinct values of `key` over `results`, in first-seen order.
pub fn distinct<'a, T: PartialEq + Clone>(
    results: impl IntoIterator<Item = &'a RunResult>,
    key: impl Fn(&RunResult) -> T,
) -> Vec<T> {
    let mut seen = Vec::new();
    for result in results {
        let value = key(result);
        if !seen.contains(&value) {
            seen.push(value);
        }
    }
    seen
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER: &str = "env_steps,episodes,train_success_rate,eval_success_rate,held_out_success_rate,epsilon,q_mean,sps,losses/td";

    #[test]
    fn a_curve_reads_its_rates_and_refuses_a_damaged_file_naming_the_row() {
        let good =
            format!("{HEADER}\n1000,5,0.2,,,0.5,0.1,900.0,NaN\n2000,9,0.4,0.25,,0.05,0.2,880.0,0.01\n");
        assert_eq!(curve(&good, Metric::Eval).unwrap(), [(2000, 0.25)]);
        assert_eq!(curve(&good, Metric::Train).unwrap(), [(1000, 0.2), (2000, 0.4)]);
        let rate = |value: &str| format!("{HEADER}\n1000,5,0.2,{value},,0.5,0.1,900.0,0.1\n");
        for bad in ["7.5", "NaN", "-0.1"] {
            let error = curve(&rate(bad), Metric::Eval).unwrap_err();
            assert!(error.starts_with("line 2: eval_success_rate = "), "{bad}: {error}");
            assert!(error.ends_with("is not a rate in [0, 1]"), "{bad}: {error}");
        }
        assert!(curve("\u{1}\u{2}garbage", Metric::Eval).is_err());
        assert!(curve(&format!("{HEADER}\n1000,5\n"), Metric::Eval).unwrap_err().contains("line 2"));
        assert_eq!(curve("env_steps\n1000\n", Metric::Eval).unwrap_err(), "no column eval_success_rate");
    }

    #[test]
    fn a_run_with_pretrained_psi_is_named_apart_from_the_same_method_without() {
        let config: toml::Table =
            toml::from_str("steps = 30000\n[pretrain]\ndata = \"d.safetensors\"\nsteps = 5000\n").unwrap();
        assert_eq!(pretrain_steps(&config), Some(5000));
        assert_eq!(pretrain_steps(&toml::from_str("steps = 30000\n").unwrap()), None);
        let run = |grid: &[&str], pretrain_steps| RunResult { pretrain_steps, ..configured(0, grid, None) };
        assert_eq!(run(&[], None).method(), "pi-goal");
        assert_eq!(run(&[], Some(5000)).method(), "pi-goal pretrain_steps=5000");
        assert_eq!(run(&["beta=0.01"], Some(5000)).method(), "pi-goal beta=0.01 pretrain_steps=5000");
    }

    /// A run of `pi-goal` on Object Manipulation at `seed` with `config.toml`'s text `config`.
    fn configured(seed: u64, grid: &[&str], config: Option<&str>) -> RunResult {
        let config: Option<toml::Table> = config.map(|text| toml::from_str(text).unwrap());
        RunResult {
            run: PlannedRun {
                name: format!("om-pi-goal-s{seed}"),
                env: "object-manipulation".into(),
                preset: "small".into(),
                method: Method::PiGoal,
                seed,
                grid: grid.iter().map(|g| g.to_string()).collect(),
            },
            state: RunState::Finished,
            curve: Vec::new(),
            commit: None,
            planned_steps: None,
            beta: None,
            pretrain_steps: None,
            settings: config.as_ref().map(settings),
            apart: Vec::new(),
            per_goal: Vec::new(),
        }
    }

    #[test]
    fn runs_of_one_name_whose_settings_differ_beyond_the_seed_are_named_apart() {
        let config = |seed: u64, learning_rate: &str, checkpoints: u64| {
            format!(
                "seed = {seed}\nsteps = 30000\n[agent]\nlearning_rate = {learning_rate}\n\
                 [schedule]\ncheckpoint_interval = {checkpoints}\nlog_interval = 1000\n\
                 [pretrain]\ndata = \"d.safetensors\"\n"
            )
        };
        let mut results = vec![
            configured(0, &[], Some(&config(0, "0.0003", 10000))),
            configured(1, &[], Some(&config(1, "0.0003", 5000))),
            configured(0, &[], Some(&config(0, "0.001", 10000))),
            configured(0, &["beta=0.01"], Some(&config(0, "0.0003", 10000))),
            configured(1, &["beta=0.01"], Some(&config(1, "0.0003", 10000))),
            configured(2, &[], None),
        ];
        assert_eq!(results[0].settings.as_ref().unwrap()["pretrain_data"], "d.safetensors");
        tell_apart(&mut results);
        let names: Vec<String> = results.iter().map(RunResult::method).collect();
        assert_eq!(
            names,
            [
                "pi-goal learning_rate=0.0003",
                "pi-goal learning_rate=0.0003",
                "pi-goal learning_rate=0.001",
                "pi-goal beta=0.01",
                "pi-goal beta=0.01",
                "pi-goal",
            ],
            "the seed and the checkpoint interval are not what sets runs apart"
        );
        let mut with_and_without = vec![
            configured(0, &[], Some("seed = 0\n[agent]\ndouble_dqn = true\n")),
            configured(1, &[], Some("seed = 1\n[agent]\n")),
        ];
        tell_apart(&mut with_and_without);
        assert_eq!(with_and_without[0].method(), "pi-goal double_dqn=true");
        assert_eq!(with_and_without[1].method(), "pi-goal double_dqn=unset");
    }
}
