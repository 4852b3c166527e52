//! A sweep's results as the report needs them: for every run of the manifest, where it stands,
//! its learning curve and its success per goal, grouped by task (benchmark and preset) and by
//! method (with the run's grid values), seeds as replicates.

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
    /// must still keep the run apart from the same method without).
    pub fn method(&self) -> String {
        let pretrain = self.pretrain_steps.map(|steps| format!("pretrain_steps={steps}"));
        std::iter::once(self.run.method.to_string())
            .chain(self.run.grid.iter().cloned())
            .chain(pretrain)
            .collect::<Vec<_>>()
            .join(" ")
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
            let per_goal = match metric.pool() {
                Some(pool) => last_per_goal(&run_dir, pool)?,
                None => Vec::new(),
            };
            Ok(RunResult { run, state, curve, commit, planned_steps, beta, pretrain_steps, per_goal })
        })
        .collect()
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
        let run = |grid: &[&str], pretrain_steps| RunResult {
            run: PlannedRun {
                name: "om-pi-goal-s0".into(),
                env: "object-manipulation".into(),
                preset: "small".into(),
                method: Method::PiGoal,
                seed: 0,
                grid: grid.iter().map(|g| g.to_string()).collect(),
            },
            state: RunState::Finished,
            curve: Vec::new(),
            commit: None,
            planned_steps: None,
            beta: None,
            pretrain_steps,
            per_goal: Vec::new(),
        };
        assert_eq!(run(&[], None).method(), "pi-goal");
        assert_eq!(run(&[], Some(5000)).method(), "pi-goal pretrain_steps=5000");
        assert_eq!(run(&["beta=0.01"], Some(5000)).method(), "pi-goal beta=0.01 pretrain_steps=5000");
    }
}
