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

use crate::ReportError;
use crate::paper::PaperColumn;
use crate::results::{RunResult, distinct};

/// Where a table reads each run's success rate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TableStep {
    /// Each run's last evaluation.
    Last,
    /// The first evaluation at or after this step, for every run.
    At(usize),
    /// The first evaluation at or after this fraction of each run's planned steps (its
    /// `config.toml`'s `steps`): with runs of different lengths, a step per benchmark, as the
    /// study's B1 (2/3 of B2 = 1.5 × B1) is 20,000 steps on one benchmark and 40,000 on another.
    Fraction { numerator: usize, denominator: usize },
}

impl TableStep {
    /// A fraction of each run's steps: "2/3", or "1" for the planned end.
    pub fn parse_fraction(text: &str) -> Result<Self, ReportError> {
        let invalid = || {
            ReportError::Invalid(format!(
                "--fractions {text} is not a fraction of a run's steps in (0, 1] (accepted: N/D with 0 < N ≤ D, or 1)"
            ))
        };
        let (numerator, denominator) = match text.split_once('/') {
            Some((n, d)) => {
                (n.trim().parse().map_err(|_| invalid())?, d.trim().parse().map_err(|_| invalid())?)
            }
            None => (text.trim().parse().map_err(|_| invalid())?, 1),
        };
        if numerator == 0 || numerator > denominator {
            return Err(invalid());
        }
        Ok(Self::Fraction { numerator, denominator })
    }

    /// The step this table reads `run` at; `None` for its last evaluation, or where a fraction's
    /// run has no planned steps.
    pub(crate) fn step_of(self, run: &RunResult) -> Option<usize> {
        match self {
            Self::Last => None,
            Self::At(step) => Some(step),
            Self::Fraction { numerator, denominator } => {
                run.planned_steps.map(|p| p * numerator / denominator)
            }
        }
    }

    pub(crate) fn value_of(self, run: &RunResult) -> Option<f64> {
        match (self, self.step_of(run)) {
            (Self::Last, _) => run.last(),
            (_, Some(step)) => run.at(step),
            (_, None) => None,
        }
    }

    /// "20000 environment steps", or for a fraction the step of each task's runs.
    pub fn describe(self, results: &[RunResult]) -> String {
        match self {
            Self::Last => "the last evaluation of each run".to_string(),
            Self::At(step) => format!("{step} environment steps"),
            Self::Fraction { numerator, denominator } => {
                let per_task: Vec<String> = distinct(results, RunResult::task)
                    .into_iter()
                    .map(|task| {
                        // A run with no readable configuration yet (one not started) has no
                        // step of its own; the missing runs under the table say so.
                        let steps: Vec<String> =
                            distinct(results.iter().filter(|r| r.task() == task), |r| self.step_of(r))
                                .into_iter()
                                .flatten()
                                .map(|step| step.to_string())
                                .collect();
                        let steps = if steps.is_empty() { "?".to_string() } else { steps.join(" or ") };
                        format!("{steps} on {task}")
                    })
                    .collect();
                let fraction =
                    if denominator == 1 { String::new() } else { format!("{numerator}/{denominator} of ") };
                format!("{fraction}each run's planned steps ({})", per_task.join("; "))
            }
        }
    }
}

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

impl CellStyle {
    /// `text` marked for its rank in its column: the best, the second, or neither.
    pub fn mark(&self, text: String, rank: usize) -> String {
        match rank {
            0 => (self.best)(text),
            1 => (self.second)(text),
            _ => text,
        }
    }
}

/// The table at one step: a row per method, a column per task.
#[derive(Clone, Debug)]
pub struct StepTable {
    pub step: TableStep,
    pub tasks: Vec<String>,
    /// Each task's benchmark, for the paper's figures beside it.
    envs: Vec<String>,
    /// The paper's column set beside each task's, if any.
    pub paper: Option<PaperColumn>,
    pub methods: Vec<String>,
    /// `cells[method][task]`.
    pub cells: Vec<Vec<Cell>>,
    /// Runs without a value at the step: (run name, why).
    pub missing: Vec<(String, String)>,
}

impl StepTable {
    pub fn new(results: &[RunResult], step: TableStep) -> Self {
        let tasks = distinct(results, RunResult::task);
        let envs = tasks
            .iter()
            .map(|task| {
                results.iter().find(|r| &r.task() == task).map_or(String::new(), |r| r.run.env.clone())
            })
            .collect();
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
                            match step.value_of(run) {
                                Some(value) => values.push(value),
                                None => missing.push((run.run.name.clone(), describe_missing(run, step))),
                            }
                        }
                        Cell { values, seeds: runs.len() }
                    })
                    .collect()
            })
            .collect();
        Self { step, tasks, envs, paper: None, methods, cells, missing }
    }

    /// The table with the paper's `column` beside each task of a benchmark of the paper.
    pub fn beside_paper(self, column: PaperColumn) -> Self {
        Self { paper: Some(column), ..self }
    }

    /// The Markdown table; with [`Self::paper`], a column of the paper's figures (marked as
    /// the paper marks them) after each task's.
    pub fn markdown(&self) -> String {
        let mut header = Vec::new();
        for (task, env) in self.tasks.iter().zip(&self.envs) {
            header.push(task.clone());
            if let Some(column) = self.paper_beside(env) {
                header.push(format!("paper, {}", column.name()));
            }
        }
        let mut out = format!("| method | {} |\n|---|{}\n", header.join(" | "), "---|".repeat(header.len()));
        let style = CellStyle {
            plus_minus: "±",
            best: |text| format!("**{text}**"),
            second: |text| format!("<u>{text}</u>"),
            seeds: |text, have, of| format!("{text} ({have}/{of} seeds)"),
        };
        for (m, method) in self.methods.iter().enumerate() {
            let mut cells = Vec::new();
            for (t, env) in self.envs.iter().enumerate() {
                cells.push(
                    self.cell_text(m, t, &style)
                        .unwrap_or_else(|| format!("— (0/{} seeds)", self.cells[m][t].seeds)),
                );
                if let Some(column) = self.paper_beside(env) {
                    cells.push(
                        column.value(env, method).map_or("—".to_string(), |(value, rank)| {
                            style.mark(format!("{value:.2}"), rank)
                        }),
                    );
                }
            }
            out.push_str(&format!("| {method} | {} |\n", cells.join(" | ")));
        }
        out
    }

    /// The paper's column to set beside a task of benchmark `env`, where the paper has it.
    fn paper_beside(&self, env: &str) -> Option<PaperColumn> {
        self.paper.filter(|_| PaperColumn::has_benchmark(env))
    }

    /// Method `m`'s cell in column `task` as `style` writes it: mean ± std, the best and the
    /// second marked, and the seeds it holds where some lack a value; `None` where none has.
    pub fn cell_text(&self, m: usize, task: usize, style: &CellStyle) -> Option<String> {
        let (mean, std, rank) = self.summary(m, task)?;
        let text = style.mark(format!("{mean:.3} {} {std:.3}", style.plus_minus), rank);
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

fn describe_missing(run: &RunResult, step: TableStep) -> String {
    let reached = run
        .curve
        .last()
        .map_or("no evaluation yet".to_string(), |(s, _)| format!("last evaluated at step {s}"));
    match (step, step.step_of(run)) {
        (TableStep::Last, _) => format!("{} ({reached})", run.state),
        (_, Some(step)) => format!("{} ({reached}, short of {step})", run.state),
        (_, None) => format!("{} ({reached}; no readable config.toml, so no planned steps)", run.state),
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
                method: pigoal_experiment::Method::parse(method).unwrap(),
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
            planned_steps: Some(200),
            beta: None,
            pretrain_steps: None,
            settings: None,
            apart: Vec::new(),
            per_goal: Vec::new(),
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
        let table = StepTable::new(&results, TableStep::At(200));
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

    #[test]
    fn a_fraction_reads_each_run_at_its_own_share_of_its_planned_steps() {
        let mut long = run("dqn", "object-search", 0, &[(200, 0.2), (400, 0.4), (600, 0.6)]);
        long.planned_steps = Some(600);
        let mut short = run("dqn", "object-manipulation", 0, &[(100, 0.1), (200, 0.3), (300, 0.5)]);
        short.planned_steps = Some(300);
        let mut unplanned = run("pi-goal", "object-manipulation", 0, &[(200, 0.9)]);
        unplanned.planned_steps = None;
        let results = vec![short, long, unplanned];
        let two_thirds = TableStep::parse_fraction("2/3").unwrap();
        let table = StepTable::new(&results, two_thirds);
        assert_eq!(table.cells[0][0].values, [0.3]);
        assert_eq!(table.cells[0][1].values, [0.4]);
        assert_eq!(
            two_thirds.describe(&results),
            "2/3 of each run's planned steps (200 on object-manipulation / tiny; 400 on object-search / tiny)"
        );
        assert!(table.missing[0].1.contains("no readable config.toml"), "{:?}", table.missing);
        // A task none of whose runs has planned steps yet says so.
        assert_eq!(
            two_thirds.describe(&results[2..]),
            "2/3 of each run's planned steps (? on object-manipulation / tiny)"
        );
        assert_eq!(
            TableStep::parse_fraction("1").unwrap(),
            TableStep::Fraction { numerator: 1, denominator: 1 }
        );
        for bad in ["0", "4/3", "a/3", "2/0"] {
            let message = TableStep::parse_fraction(bad).unwrap_err().to_string();
            assert!(
                message.contains(&format!("--fractions {bad} ")) && message.contains("accepted"),
                "{message}"
            );
        }
    }

    #[test]
    fn the_papers_figures_stand_beside_the_benchmarks_of_the_paper() {
        let results = vec![
            run("dqn", "object-manipulation", 0, &[(200, 0.5)]),
            run("pi-goal", "object-manipulation", 0, &[(200, 0.4)]),
            run("pi-goal-shared", "object-manipulation", 0, &[(200, 0.3)]),
            run("dqn", "grid", 0, &[(200, 0.7)]),
        ];
        let table = StepTable::new(&results, TableStep::Last).beside_paper(PaperColumn::OneMillion);
        let markdown = table.markdown();
        assert!(
            markdown.starts_with("| method | object-manipulation / tiny | paper, 1M | grid / tiny |\n"),
            "{markdown}"
        );
        assert!(markdown.contains("| dqn | **0.500 ± 0.000** | 0.46 | **0.700 ± 0.000** |"), "{markdown}");
        assert!(
            markdown.contains("| pi-goal | <u>0.400 ± 0.000</u> | **0.65** | — (0/0 seeds) |"),
            "{markdown}"
        );
        assert!(markdown.contains("| pi-goal-shared | 0.300 ± 0.000 | — |"), "{markdown}");
    }
}
