//! `pigoal report`: from sweep directories, a Markdown report with the figures beside it, a
//! tidy CSV and Table I in LaTeX.

use std::fs;
use std::path::{Path, PathBuf};

use pigoal_experiment::run_dir::count_states;
use pigoal_experiment::statistics::mean_and_std;
use pigoal_experiment::sweep::SweepDir;
use pigoal_experiment::{FileError, Method};

use crate::ReportError;
use crate::formats::{self, Format};
use crate::paper::PaperColumn;
use crate::per_goal;
use crate::plots::{self, Bar, colour, mean_curve};
use crate::results::{self, Metric, RunResult, distinct};
use crate::table::{BOOTSTRAP_REPLICATES, StepTable, TableStep};

/// The methods of the paper's ablation figure (Fig. 6), PI-Goal first.
const ABLATIONS: [Method; 5] = [
    Method::PiGoal,
    Method::PiGoalShared,
    Method::PiGoalMean,
    Method::PiGoalNoInfomin,
    Method::PiGoalNoInfomax,
];

/// What to report.
#[derive(Clone, Debug)]
pub struct ReportOptions {
    /// Where the tables read the runs, one table each; empty: each run's last evaluation.
    pub tables: Vec<TableStep>,
    /// The paper's Table I column to set beside each of `tables`, in order; empty: none.
    pub paper: Vec<PaperColumn>,
    pub metric: Metric,
    /// Where report.md, the figures and the tables go.
    pub out: PathBuf,
    /// What to write; at least one.
    pub formats: Vec<Format>,
    /// The methods, as the tables name them, that the probability of improvement measures every
    /// other method against, one table each; empty: `pi-goal`, where the runs hold it.
    pub references: Vec<String>,
}

/// What was written.
#[derive(Clone, Debug, Default)]
pub struct Written {
    /// `report.md`, where Markdown was asked for.
    pub report: Option<PathBuf>,
    pub figures: Vec<PathBuf>,
    /// `results.csv` and `table1.tex`, where asked for.
    pub tables: Vec<PathBuf>,
}

/// The method the probability of improvement is measured against where none is asked for.
const DEFAULT_REFERENCE: Method = Method::PiGoal;

/// Writes the report of the runs of `sweeps`, taken together, into `options.out`, in each of
/// `options.formats`.
pub fn write_report(sweeps: &[SweepDir], options: &ReportOptions) -> Result<Written, ReportError> {
    if !options.paper.is_empty() && options.paper.len() != table_steps(options).len() {
        return Err(ReportError::Invalid(format!(
            "--paper names {} columns for {} tables: give one per table, in the order of --steps or --fractions",
            options.paper.len(),
            table_steps(options).len()
        )));
    }
    let results = load_all(sweeps, options.metric)?;
    check_references(&options.references, &results)?;
    fs::create_dir_all(&options.out).map_err(FileError::of("create", &options.out))?;
    let write = |name: &str, text: String| {
        let path = options.out.join(name);
        match fs::write(&path, text) {
            Ok(()) => Ok(path),
            Err(source) => Err(ReportError::from(FileError { action: "write", path, source })),
        }
    };
    let mut written = Written::default();
    if options.formats.contains(&Format::Markdown) {
        let (markdown, figures) = markdown_report(sweeps, &results, options)?;
        written.report = Some(write("report.md", markdown)?);
        written.figures = figures;
    }
    if options.formats.contains(&Format::Csv) {
        let metrics = [Metric::Eval, Metric::Train, Metric::HeldOut]
            .into_iter()
            .map(|metric| Ok((metric, load_all(sweeps, metric)?)))
            .collect::<Result<Vec<_>, ReportError>>()?;
        written.tables.push(write("results.csv", formats::tidy_csv(&metrics))?);
    }
    if options.formats.contains(&Format::Latex) {
        let tables: Vec<String> = table_steps(options)
            .into_iter()
            .map(|step| {
                let caption = format!("Table I: {}, {}", options.metric.describe(), step.describe(&results));
                formats::latex_table(&StepTable::new(&results, step), &caption)
            })
            .collect();
        written.tables.push(write("table1.tex", tables.join("\n"))?);
    }
    Ok(written)
}

/// The runs of every sweep, in order.
fn load_all(sweeps: &[SweepDir], metric: Metric) -> Result<Vec<RunResult>, ReportError> {
    let mut results = Vec::new();
    for sweep in sweeps {
        let runs = results::load(sweep, metric)?;
        if runs.is_empty() {
            return Err(ReportError::NoRuns { manifest: sweep.manifest_path() });
        }
        results.extend(runs);
    }
    results::tell_apart(&mut results);
    Ok(results)
}

/// An error naming the first of `references` that no run's method is, with the methods there are.
fn check_references(references: &[String], results: &[RunResult]) -> Result<(), ReportError> {
    let methods = distinct(results, RunResult::method);
    match references.iter().find(|r| !methods.contains(r)) {
        None => Ok(()),
        Some(unknown) => Err(ReportError::Invalid(format!(
            "--reference '{unknown}' is none of the runs' methods (accepted: {})",
            methods.join(", ")
        ))),
    }
}

/// Where the tables read the runs: as asked, or each run's last evaluation.
fn table_steps(options: &ReportOptions) -> Vec<TableStep> {
    if options.tables.is_empty() { vec![TableStep::Last] } else { options.tables.clone() }
}

/// The methods the probability of improvement is measured against: as asked, or `pi-goal`.
fn references(options: &ReportOptions) -> Vec<&str> {
    if options.references.is_empty() {
        vec![DEFAULT_REFERENCE.name()]
    } else {
        options.references.iter().map(String::as_str).collect()
    }
}

/// report.md's text and the figures written beside it.
fn markdown_report(
    sweeps: &[SweepDir],
    results: &[RunResult],
    options: &ReportOptions,
) -> Result<(String, Vec<PathBuf>), ReportError> {
    let io = ReportError::Figure;
    let methods = distinct(results, RunResult::method);
    let colour_of = |method: &str| colour(methods.iter().position(|m| m == method).unwrap_or(0));
    let mut figures = Vec::new();
    let mut md = header(sweeps, results, options);

    for (i, step) in table_steps(options).into_iter().enumerate() {
        let mut table = StepTable::new(results, step);
        if let Some(&column) = options.paper.get(i) {
            table = table.beside_paper(column);
        }
        let title = format!("## Table I: success rate at {}\n\n", step.describe(results));
        md.push_str(&format!("{title}{}\n", table.markdown()));
        if let Some(column) = table.paper {
            md.push_str(&format!(
                "Beside each benchmark of the paper: its Table I at {} environment steps, marked as the paper marks it.\n\n",
                column.name()
            ));
        }
        md.push_str(&format!(
            "Interquartile mean over every run of every task, with its 95% stratified-bootstrap confidence interval ({BOOTSTRAP_REPLICATES} replicates):\n\n{}\n",
            table.iqm_markdown()
        ));
        for reference in references(options) {
            if let Some(improvement) = table.improvement_markdown(reference) {
                md.push_str(&format!(
                    "Probability of improvement, as rliable computes it: the chance that a run of {reference} beats a run of X on the same task, averaged over tasks, with its 95% stratified-bootstrap interval:\n\n{improvement}\n"
                ));
            }
        }
        if !table.missing.is_empty() {
            md.push_str("Runs without a value here (counted in the seeds above, not in the means):\n\n");
            for (name, why) in &table.missing {
                md.push_str(&format!("- `{name}`: {why}\n"));
            }
            md.push('\n');
        }
    }

    md.push_str("## Learning curves\n\nMean over seeds, shaded ±1 standard deviation.\n\n");
    for task in distinct(results, RunResult::task) {
        let curves: Vec<_> = methods
            .iter()
            .map(|method| {
                let runs: Vec<&RunResult> =
                    results.iter().filter(|r| r.task() == task && &r.method() == method).collect();
                mean_curve(method.clone(), colour_of(method), &runs)
            })
            .filter(|c| !c.points.is_empty())
            .collect();
        if curves.is_empty() {
            continue;
        }
        let stem = options.out.join(format!("curves-{}", slug(&task)));
        let (png, svg) =
            plots::learning_curves(&stem, &task, &y_label(options.metric), &curves).map_err(io)?;
        md.push_str(&format!("![{task}]({}) ([SVG]({}))\n\n", file_name(&png), file_name(&svg)));
        figures.extend([png, svg]);
    }

    per_goal_tables(results, &methods, &mut md);
    let beta_figures = beta_figures(results, options, &mut md).map_err(io)?;
    figures.extend(beta_figures);
    let ablation_figures = ablation_figures(results, options, &mut md, &colour_of).map_err(io)?;
    figures.extend(ablation_figures);

    Ok((md, figures))
}

/// The success of every goal of each task, per method, where the metric is kept per goal.
fn per_goal_tables(results: &[RunResult], methods: &[String], md: &mut String) {
    let tables: Vec<(String, String)> = distinct(results, RunResult::task)
        .into_iter()
        .filter_map(|task| per_goal::per_goal_markdown(results, &task, methods).map(|table| (task, table)))
        .collect();
    if tables.is_empty() {
        return;
    }
    md.push_str(
        "## Success per goal\n\nEach finished run's last evaluation, mean over seeds; per row the best in **bold**.\n\n",
    );
    for (task, table) in tables {
        md.push_str(&format!("### {task}\n\n{table}\n"));
    }
}

fn header(sweeps: &[SweepDir], results: &[RunResult], options: &ReportOptions) -> String {
    let names: Vec<String> = sweeps.iter().map(|s| format!("`{}`", s.path().display())).collect();
    let title = match sweeps {
        [sweep] => sweep.path().display().to_string(),
        _ => format!("{} sweeps", sweeps.len()),
    };
    format!(
        "# pigoal report: {}\n\n\
         Made by pigoal {} from the {} runs of {}: {}.\n\n\
         {}\
         Success rate: the {}. Cells give the mean ± sample standard deviation over seeds; \
         per column the best mean is **bold** and the second <u>underlined</u>. \
         A cell whose runs did not all reach the step says how many seeds it holds.\n\n",
        title,
        env!("CARGO_PKG_VERSION"),
        results.len(),
        names.join(", "),
        count_states(results.iter().map(|r| r.state)),
        builds(results),
        options.metric.describe(),
    )
}

/// The build the runs came from, or a warning where they came from several.
fn builds(results: &[RunResult]) -> String {
    match results::commits(results).as_slice() {
        [] => String::new(),
        [(commit, _)] => format!("Every run came from the build of commit `{commit}`.\n\n"),
        several => {
            let list: Vec<String> = several
                .iter()
                .map(|(c, n)| format!("`{c}` ({n} run{})", if *n == 1 { "" } else { "s" }))
                .collect();
            format!(
                "**Warning: these runs come from {} different builds**: {}. Runs of different commits are comparable only where the commits between them leave the numerics alone.\n\n",
                several.len(),
                list.join(", ")
            )
        }
    }
}

/// Fig. 5: the success per β value at each of the report's table steps (the paper's 1M and
/// 5M), per task and method, wherever a method's runs on a task differ in their configured β
/// (a grid over β, or Table I's runs at the tuned β beside such a grid's runs at the others).
/// PI-Goal's figure also takes the runs of `pi-goal-no-infomin`, which is PI-Goal at β = 0, as
/// its β = 0 bar.
fn beta_figures(
    results: &[RunResult],
    options: &ReportOptions,
    md: &mut String,
) -> std::io::Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for task in &distinct(results, RunResult::task) {
        for method in &distinct(results, |r| r.run.method) {
            let on_task = results.iter().filter(|r| &r.task() == task);
            let mut runs: Vec<&RunResult> = on_task.clone().filter(|r| &r.run.method == method).collect();
            if betas_of(&runs).len() < 2 {
                continue;
            }
            if *method == Method::PiGoal {
                runs.extend(on_task.filter(|r| r.run.method == results::WITHOUT_INFOMIN));
            }
            if written.is_empty() {
                md.push_str("## Success against β (Fig. 5)\n\nMean ± std over seeds.\n\n");
            }
            for step in table_steps(options) {
                let (title, png, svg) = beta_figure(&runs, step, task, method.name(), options)?;
                md.push_str(&format!("![{title}]({}) ([SVG]({}))\n\n", file_name(&png), file_name(&svg)));
                written.extend([png, svg]);
            }
        }
    }
    Ok(written)
}

/// One Fig. 5 panel, `runs`' success at `step` with a bar per β: its title and files.
fn beta_figure(
    runs: &[&RunResult],
    step: TableStep,
    task: &str,
    method: &str,
    options: &ReportOptions,
) -> std::io::Result<(String, PathBuf, PathBuf)> {
    let bars: Vec<Bar> = betas_of(runs)
        .into_iter()
        .enumerate()
        .map(|(i, beta)| {
            let values: Vec<f64> =
                runs.iter().filter(|r| r.beta == Some(beta)).filter_map(|r| step.value_of(r)).collect();
            let (mean, std) = mean_and_std(&values);
            Bar { label: format!("β={beta}"), colour: colour(i), mean, std, runs: values.len() }
        })
        .collect();
    let (suffix, when) = match runs.iter().find_map(|r| step.step_of(r)) {
        Some(at) => (format!("-at-{at}"), format!("at step {at}")),
        _ => (String::new(), "at the last evaluation".to_string()),
    };
    let stem = options.out.join(format!("beta-{}-{}{suffix}", slug(task), slug(method)));
    let title = format!("{method} on {task}, {when}");
    let (png, svg) = plots::bars(&stem, &title, "β", &y_label(options.metric), &bars)?;
    Ok((title, png, svg))
}

/// The distinct configured β of `runs`, ascending.
fn betas_of(runs: &[&RunResult]) -> Vec<f64> {
    let mut betas: Vec<f64> = runs.iter().filter_map(|r| r.beta).collect();
    betas.sort_by(f64::total_cmp);
    betas.dedup();
    betas
}

/// Fig. 6: where the sweep holds PI-Goal and its ablations, their final success per task.
fn ablation_figures(
    results: &[RunResult],
    options: &ReportOptions,
    md: &mut String,
    colour_of: &dyn Fn(&str) -> plotters::style::RGBColor,
) -> std::io::Result<Vec<PathBuf>> {
    let present: Vec<Method> = ABLATIONS
        .into_iter()
        .filter(|m| results.iter().any(|r| r.run.grid.is_empty() && r.run.method == *m))
        .collect();
    if present.len() < 2 || !present.contains(&Method::PiGoal) {
        return Ok(Vec::new());
    }
    md.push_str("## Ablations (Fig. 6)\n\nEach run's last evaluation, mean ± std over seeds.\n\n");
    let mut written = Vec::new();
    for task in distinct(results, RunResult::task) {
        let bars: Vec<Bar> = present
            .iter()
            .map(|method| {
                let values: Vec<f64> = results
                    .iter()
                    .filter(|r| r.task() == task && r.run.grid.is_empty() && r.run.method == *method)
                    .filter_map(RunResult::last)
                    .collect();
                let (mean, std) = mean_and_std(&values);
                Bar {
                    label: method.to_string(),
                    colour: colour_of(method.name()),
                    mean,
                    std,
                    runs: values.len(),
                }
            })
            .collect();
        let stem = options.out.join(format!("ablations-{}", slug(&task)));
        let (png, svg) = plots::bars(&stem, &task, "method", &y_label(options.metric), &bars)?;
        md.push_str(&format!("![ablations on {task}]({}) ([SVG]({}))\n\n", file_name(&png), file_name(&svg)));
        written.extend([png, svg]);
    }
    Ok(written)
}

fn y_label(metric: Metric) -> String {
    match metric {
        Metric::Eval => "success rate (greedy, evaluation)".into(),
        Metric::Train => "success rate (training)".into(),
        Metric::HeldOut => "success rate (held-out goals)".into(),
    }
}

fn slug(text: &str) -> String {
    let slug: String =
        text.chars().map(|c| if c.is_ascii_alphanumeric() || c == '.' { c } else { '-' }).collect();
    slug.split('-').filter(|s| !s.is_empty()).collect::<Vec<_>>().join("-")
}

fn file_name(path: &Path) -> String {
    path.file_name().map_or(String::new(), |n| n.to_string_lossy().into_owned())
}
