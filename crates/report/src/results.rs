//! A sweep's results as the report needs them: for every run of the manifest, where it stands
//! and its learning curve, grouped by task (benchmark and preset) and by method (with the
//! run's grid values), seeds as replicates.

use pigoal_experiment::MetricsTable;
use pigoal_experiment::sweep::{PlannedRun, RunProgress, SweepDir};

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

    pub fn describe(self) -> &'static str {
        match self {
            Metric::Eval => "greedy success rate on the fixed evaluation episodes of the train goals",
            Metric::Train => "ε-greedy success rate over the last 100 training episodes",
            Metric::HeldOut => "greedy success rate on the held-out goals",
        }
    }

    pub fn parse(name: &str) -> Result<Self, String> {
        match name {
            "eval" => Ok(Metric::Eval),
            "train" => Ok(Metric::Train),
            "held-out" => Ok(Metric::HeldOut),
            _ => Err(format!("unknown metric '{name}' (accepted: eval, train, held-out)")),
        }
    }
}

/// One run of the sweep and what it has written.
#[derive(Clone, Debug)]
pub struct RunResult {
    pub run: PlannedRun,
    pub progress: RunProgress,
    /// (env steps, success rate) at every row that has the metric.
    pub curve: Vec<(usize, f64)>,
}

impl RunResult {
    /// The task this run belongs to: "benchmark / preset".
    pub fn task(&self) -> String {
        format!("{} / {}", self.run.env, self.run.preset)
    }

    /// The method as the report names it: the method, then the run's grid values.
    pub fn method(&self) -> String {
        if self.run.grid.is_empty() {
            self.run.method.clone()
        } else {
            format!("{} {}", self.run.method, self.run.grid.join(" "))
        }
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
pub fn load(sweep: &SweepDir, metric: Metric) -> Result<Vec<RunResult>, String> {
    let runs = sweep.read_manifest()?;
    runs.into_iter()
        .map(|run| {
            let run_dir = sweep.run_dir(&run);
            let progress = sweep.progress(&run);
            let curve = match std::fs::read_to_string(run_dir.metrics_path()) {
                Ok(text) => {
                    let table = MetricsTable::parse(&text)
                        .map_err(|e| format!("{}: {e}", run_dir.metrics_path().display()))?;
                    let steps = table.column("env_steps").unwrap_or_default();
                    let values = table.column(metric.column()).unwrap_or_default();
                    steps
                        .iter()
                        .zip(values)
                        .filter_map(|(step, value)| Some((step.as_ref()?.round() as usize, value?)))
                        .collect()
                }
                Err(_) => Vec::new(),
            };
            Ok(RunResult { run, progress, curve })
        })
        .collect()
}

/// The distinct values of `key` over `results`, in first-seen order.
pub fn distinct<T: PartialEq + Clone>(results: &[RunResult], key: impl Fn(&RunResult) -> T) -> Vec<T> {
    let mut seen = Vec::new();
    for result in results {
        let value = key(result);
        if !seen.contains(&value) {
            seen.push(value);
        }
    }
    seen
}
