//! The paper's Table I in Markdown: success rate at chosen step counts for every method and
//! task, mean ± standard deviation over seeds, the best in bold and the second underlined;
//! the interquartile mean over all tasks with its 95% stratified-bootstrap interval; and the
//! probability that one method improves on each other one, with its interval.
//!
//! A cell whose runs have not all reached the step says how many seeds it holds, and the
//! missing runs are listed under the table: nothing is dropped silently.

use pigoal_experiment::statistics::{
    TaskPair, average_probability_of_improvement, mean_and_std, pooled_iqm, stratified_bootstrap_improvement,
    stratified_bootstrap_iqm,
};

use crate::results::{RunResult, distinct};

/// Bootstrap replicates of the IQM interval (rliable's default is 50,000; 10,000 puts the
/// interval's ends within about 0.002 of it for the sizes of a sweep here).
pub const BOOTSTRAP_REPLICATES: usize = 10_000;
pub const BOOTSTRAP_SEED: u64 = 0x1D0_2021;

/// One cell: the values of the seeds that reached the step, and how many seeds there are.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    pub values: Vec<f64>,
    pub seeds: usize,
}

impl Cell {
    pub fn mean(&self) -> Option<f64> {
        (!self.values.is_empty()).then(|| mean_and_std(&self.values).0)
    }
}

/// How a table format writes a cell: its ± sign, how it marks the best and the second, and
/// how it says that a cell holds `have` of its `of` seeds.
pub struct CellStyle {
    pub plus_minus: &'static str,
    pub best: fn(String) -> String,
    pub second: fn(String) -> String,
    pub seeds: fn(String, usize, usize) -> String,
}

/// The table at one step: a row per method, a column per task.
#[derive(Clone, Debug)]
pub struct StepTable {
    /// `None`: each run's last row.
    pub step: Option<usize>,
    pub tasks: Vec<String>,
    pub methods: Vec<String>,
    /// `cells[method][task]`.
    pub cells: Vec<Vec<Cell>>,
    /// Runs without a value at the step: (run name, why).
    pub missing: Vec<(String, String)>,
}

impl StepTable {
    pub fn new(results: &[RunResult], step: Option<usize>) -> Self {
        let tasks = distinct(results, RunResult::task);
        let methods = distinct(results, RunResult::method);
        let mut missing = Vec::new();
        let cells = methods
            .iter()
            .map(|method| {
                tasks
                    .iter()
                    .map(|task| {
                        let runs: Vec<&RunResult> =
                            results.iter().filter(|r| &r.method() == method && &r.task() == task).collect();
                        let mut values = Vec::new();
                        for run in &runs {
                            match step.map_or(run.last(), |s| run.at(s)) {
                                Some(value) => values.push(value),
                                None => missing.push((run.run.name.clone(), describe_missing(run, step))),
                            }
                        }
                        Cell { values, seeds: runs.len() }
                    })
                    .collect()
            })
            .collect();
        Self { step, tasks, methods, cells, missing }
    }

    /// The Markdown table.
    pub fn markdown(&self) -> String {
        let mut out =
            format!("| method | {} |\n|---|{}\n", self.tasks.join(" | "), "---|".repeat(self.tasks.len()));
        let style = CellStyle {
            plus_minus: "±",
            best: |text| format!("**{text}**"),
            second: |text| format!("<u>{text}</u>"),
            seeds: |text, have, of| format!("{text} ({have}/{of} seeds)"),
        };
        for (m, method) in self.methods.iter().enumerate() {
            let cells: Vec<String> = (0..self.tasks.len())
                .map(|t| {
                    self.cell_text(m, t, &style)
                        .unwrap_or_else(|| format!("— (0/{} seeds)", self.cells[m][t].seeds))
                })
                .collect();
            out.push_str(&format!("| {method} | {} |\n", cells.join(" | ")));
        }
        out
    }

    /// Method `m`'s cell in column `task` as `style` writes it: mean ± std, the best and the
    /// second marked, and the seeds it holds where some lack a value; `None` where none has.
    pub fn cell_text(&self, m: usize, task: usize, style: &CellStyle) -> Option<String> {
        let (mean, std, rank) = self.summary(m, task)?;
        let text = format!("{mean:.3} {} {std:.3}", style.plus_minus);
        let text = match rank {
            0 => (style.best)(text),
            1 => (style.second)(text),
            _ => text,
        };
        let cell = &self.cells[m][task];
        Some(if cell.values.len() < cell.seeds {
            (style.seeds)(text, cell.values.len(), cell.seeds)
        } else {
            text
        })
    }

    /// Method `m`'s cell in column `task`: mean, standard deviation and rank by mean (0 the
    /// best); `None` where no seed has a value.
    fn summary(&self, m: usize, task: usize) -> Option<(f64, f64, usize)> {
        let cell = &self.cells[m][task];
        let mean = cell.mean()?;
        Some((mean, mean_and_std(&cell.values).1, self.ranks(task)[m]?))
    }

    /// Each method's rank by mean in column `task` (0 the best); ties share the better rank.
    fn ranks(&self, task: usize) -> Vec<Option<usize>> {
        let means: Vec<Option<f64>> = self.cells.iter().map(|row| row[task].mean()).collect();
        means
            .iter()
            .map(|mean| {
                let mean = (*mean)?;
                let distinct_better: Vec<f64> = {
                    let mut better: Vec<f64> =
                        means.iter().flatten().copied().filter(|&m| m > mean + 1e-12).collect();
                    better.sort_by(f64::total_cmp);
                    better.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
                    better
                };
                Some(distinct_better.len())
            })
            .collect()
    }

    /// Per method: the IQM of all runs of all tasks with a value, and its 95% interval
    /// (stratified over tasks), where every task has at least one value.
    pub fn iqm_markdown(&self) -> String {
        let mut out = String::from("| method | IQM | 95% CI | runs |\n|---|---|---|---|\n");
        for (m, method) in self.methods.iter().enumerate() {
            let tasks: Vec<Vec<f64>> =
                self.cells[m].iter().map(|c| c.values.clone()).filter(|v| !v.is_empty()).collect();
            let runs: usize = tasks.iter().map(Vec::len).sum();
            let seeds: usize = self.cells[m].iter().map(|c| c.seeds).sum();
            if tasks.is_empty() {
                out.push_str(&format!("| {method} | — | — | 0/{seeds} |\n"));
                continue;
            }
            let iqm = pooled_iqm(&tasks);
            let ci = stratified_bootstrap_iqm(&tasks, BOOTSTRAP_REPLICATES, 0.95, BOOTSTRAP_SEED);
            out.push_str(&format!(
                "| {method} | {iqm:.3} | [{:.3}, {:.3}] | {runs}/{seeds} |\n",
                ci.low, ci.high
            ));
        }
        out
    }

    /// Per other method: P(`reference` > method) averaged over the tasks where both have
    /// values, with its 95% interval; `None` where `reference` is not in the table.
    pub fn improvement_markdown(&self, reference: &str) -> Option<String> {
        let r = self.methods.iter().position(|m| m == reference)?;
        let mut out = format!("| method X | P({reference} > X) | 95% CI | tasks |\n|---|---|---|---|\n");
        for (m, method) in self.methods.iter().enumerate().filter(|(m, _)| *m != r) {
            let tasks: Vec<TaskPair> = (0..self.tasks.len())
                .map(|t| (self.cells[r][t].values.clone(), self.cells[m][t].values.clone()))
                .filter(|(x, y)| !x.is_empty() && !y.is_empty())
                .collect();
            if tasks.is_empty() {
                out.push_str(&format!("| {method} | — | — | 0 |\n"));
                continue;
            }
            let p = average_probability_of_improvement(&tasks);
            let ci = stratified_bootstrap_improvement(&tasks, BOOTSTRAP_REPLICATES, 0.95, BOOTSTRAP_SEED);
            out.push_str(&format!(
                "| {method} | {p:.3} | [{:.3}, {:.3}] | {} |\n",
                ci.low,
                ci.high,
                tasks.len()
            ));
        }
        Some(out)
    }
}

fn describe_missing(run: &RunResult, step: Option<usize>) -> String {
    let reached = run
        .curve
        .last()
        .map_or("no evaluation yet".to_string(), |(s, _)| format!("last evaluated at step {s}"));
    match step {
        Some(step) => format!("{} ({reached}, short of {step})", run.state),
        None => format!("{} ({reached})", run.state),
    }
}

#[cfg(test)]
mod tests {
    use pigoal_experiment::RunState;
    use pigoal_experiment::sweep::PlannedRun;

    use super::*;

    fn run(method: &str, env: &str, seed: u64, curve: &[(usize, f64)]) -> RunResult {
        RunResult {
            run: PlannedRun {
                name: format!("{env}-{method}-s{seed}"),
                env: env.into(),
                preset: "tiny".into(),
                method: method.into(),
                seed,
                grid: Vec::new(),
            },
            state: if curve.last().is_some_and(|(s, _)| *s >= 200) {
                RunState::Finished
            } else {
                RunState::Running
            },
            curve: curve.to_vec(),
            commit: None,
        }
    }

    #[test]
    fn the_best_mean_is_bold_the_second_underlined_and_missing_seeds_are_marked() {
        let results = vec![
            run("dqn", "a", 0, &[(100, 0.1), (200, 0.2)]),
            run("dqn", "a", 1, &[(100, 0.3), (200, 0.4)]),
            run("pi-goal", "a", 0, &[(100, 0.5), (200, 0.9)]),
            run("pi-goal", "a", 1, &[(100, 0.7)]),
            run("vae", "a", 0, &[(100, 0.0), (200, 0.25)]),
            run("vae", "a", 1, &[(100, 0.0), (200, 0.35)]),
        ];
        let table = StepTable::new(&results, Some(200));
        let markdown = table.markdown();
        assert!(markdown.contains("| pi-goal | **0.900 ± 0.000** (1/2 seeds) |"), "{markdown}");
        // dqn and vae tie at 0.300: both second.
        assert!(markdown.contains("| dqn | <u>0.300 ± 0.141</u> |"), "{markdown}");
        assert!(markdown.contains("| vae | <u>0.300 ± 0.071</u> |"), "{markdown}");
        assert_eq!(
            table.missing,
            [("a-pi-goal-s1".to_string(), "running (last evaluated at step 100, short of 200)".to_string())]
        );
        let iqm = table.iqm_markdown();
        assert!(iqm.contains("| pi-goal | 0.900 | [0.900, 0.900] | 1/2 |"), "{iqm}");
        // pi-goal's one value beats both of dqn's and both of vae's.
        let improvement = table.improvement_markdown("pi-goal").unwrap();
        assert!(improvement.contains("| dqn | 1.000 | [1.000, 1.000] | 1 |"), "{improvement}");
        assert!(improvement.contains("| vae | 1.000 | [1.000, 1.000] | 1 |"), "{improvement}");
        assert_eq!(table.improvement_markdown("rad"), None);
    }
}
