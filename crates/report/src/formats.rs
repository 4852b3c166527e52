//! The report's results in the forms other tools read: a tidy CSV (one value per row: run,
//! benchmark, method, seed, step, metric, value) that rliable, pandas and seaborn read as it
//! is, and Table I as a LaTeX `tabular`, the best in `\textbf` and the second `\underline`.

use std::fmt::Write;

use crate::ReportError;
use crate::results::{Metric, RunResult};
use crate::table::{CellStyle, StepTable};

/// What `pigoal report --format` can write.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// `report.md` with the figures beside it.
    Markdown,
    /// `results.csv`, tidy.
    Csv,
    /// `table1.tex`.
    Latex,
}

impl Format {
    pub const NAMES: &str = "md, csv, latex";

    pub fn parse(name: &str) -> Result<Self, ReportError> {
        match name {
            "md" => Ok(Format::Markdown),
            "csv" => Ok(Format::Csv),
            "latex" => Ok(Format::Latex),
            _ => Err(ReportError::Invalid(format!("unknown format '{name}' (accepted: {})", Format::NAMES))),
        }
    }
}

pub const TIDY_HEADER: &str = "run,benchmark,method,seed,step,metric,value";

/// The tidy CSV of every row of every run, one (metric, results) pair per metric.
pub fn tidy_csv(metrics: &[(Metric, Vec<RunResult>)]) -> String {
    let mut out = format!("{TIDY_HEADER}\n");
    for (metric, results) in metrics {
        for result in results {
            let run = &result.run;
            let benchmark = format!("{}/{}", run.env, run.preset);
            for (step, value) in &result.curve {
                let fields = [&run.name, &benchmark, &result.method(), &run.seed.to_string()];
                let fields: Vec<String> = fields.iter().map(|f| csv_field(f)).collect();
                writeln!(out, "{},{step},{},{value}", fields.join(","), metric.column()).unwrap();
            }
        }
    }
    out
}

/// A CSV field, quoted where it holds a comma, a quote or a line break.
fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

/// Table I at one step as a LaTeX `tabular` (needs no package beyond LaTeX's own).
pub fn latex_table(table: &StepTable, caption: &str) -> String {
    let mut out = format!("% {caption}\n\\begin{{tabular}}{{l{}}}\n\\hline\n", "c".repeat(table.tasks.len()));
    let tasks: Vec<String> = table.tasks.iter().map(|t| latex_escape(t)).collect();
    writeln!(out, "Method & {} \\\\\n\\hline", tasks.join(" & ")).unwrap();
    let style = CellStyle {
        plus_minus: "$\\pm$",
        best: |text| format!("\\textbf{{{text}}}"),
        second: |text| format!("\\underline{{{text}}}"),
        seeds: |text, have, of| format!("{text} ({have}/{of})"),
    };
    for (m, method) in table.methods.iter().enumerate() {
        let cells: Vec<String> = (0..table.tasks.len())
            .map(|t| table.cell_text(m, t, &style).unwrap_or_else(|| "--".into()))
            .collect();
        writeln!(out, "{} & {} \\\\", latex_escape(method), cells.join(" & ")).unwrap();
    }
    out.push_str("\\hline\n\\end{tabular}\n");
    out
}

fn latex_escape(text: &str) -> String {
    text.chars()
        .map(|c| match c {
            '_' | '%' | '&' | '#' | '$' | '{' | '}' => format!("\\{c}"),
            '~' => "\\textasciitilde{}".to_string(),
            '^' => "\\textasciicircum{}".to_string(),
            '\\' => "\\textbackslash{}".to_string(),
            c => c.to_string(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use pigoal_experiment::RunState;
    use pigoal_experiment::sweep::PlannedRun;

    use super::*;
    use crate::table::TableStep;

    fn run(method: &str, seed: u64, grid: &[&str], curve: &[(usize, f64)]) -> RunResult {
        RunResult {
            run: PlannedRun {
                name: format!("om-{method}-s{seed}"),
                env: "object-manipulation".into(),
                preset: "small".into(),
                method: pigoal_experiment::Method::parse(method).unwrap(),
                seed,
                grid: grid.iter().map(|g| g.to_string()).collect(),
            },
            state: RunState::Finished,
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
    fn the_tidy_csv_has_one_value_per_row() {
        let eval =
            vec![run("dqn", 0, &[], &[(100, 0.25), (200, 0.5)]), run("ib", 1, &["beta=0.1"], &[(200, 1.0)])];
        let train = vec![run("dqn", 0, &[], &[(200, 0.75)])];
        let csv = tidy_csv(&[(Metric::Eval, eval), (Metric::Train, train)]);
        assert_eq!(
            csv,
            "run,benchmark,method,seed,step,metric,value\n\
             om-dqn-s0,object-manipulation/small,dqn,0,100,eval_success_rate,0.25\n\
             om-dqn-s0,object-manipulation/small,dqn,0,200,eval_success_rate,0.5\n\
             om-ib-s1,object-manipulation/small,ib beta=0.1,1,200,eval_success_rate,1\n\
             om-dqn-s0,object-manipulation/small,dqn,0,200,train_success_rate,0.75\n"
        );
        assert_eq!(csv_field("a,b \"c\""), "\"a,b \"\"c\"\"\"");
    }

    #[test]
    fn the_latex_table_marks_the_best_bold_and_the_second_underlined() {
        let results = vec![
            run("dqn", 0, &[], &[(200, 0.2)]),
            run("pi-goal", 0, &[], &[(200, 0.9)]),
            run("pi-goal", 1, &[], &[(100, 0.1)]),
            run("vae", 0, &["vae_beta=1"], &[(200, 0.1)]),
        ];
        let latex = latex_table(&StepTable::new(&results, TableStep::At(200)), "Table I at 200 steps");
        assert!(latex.starts_with("% Table I at 200 steps\n\\begin{tabular}{lc}\n\\hline\n"), "{latex}");
        assert!(latex.contains("Method & object-manipulation / small \\\\\n"), "{latex}");
        assert!(latex.contains("pi-goal & \\textbf{0.900 $\\pm$ 0.000} (1/2) \\\\\n"), "{latex}");
        assert!(latex.contains("dqn & \\underline{0.200 $\\pm$ 0.000} \\\\\n"), "{latex}");
        assert!(latex.contains("vae vae\\_beta=1 & 0.100 $\\pm$ 0.000 \\\\\n"), "{latex}");
        assert!(latex.ends_with("\\hline\n\\end{tabular}\n"));
    }
}
