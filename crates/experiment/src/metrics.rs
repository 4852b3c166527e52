//! The metrics of a run: one CSV row per logging interval, with stable column names.

use std::io::Write;

/// One logging interval of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricsRow {
    pub env_steps: usize,
    pub episodes: usize,
    /// Success rate of the last (up to 100) finished training episodes, ε-greedy.
    pub train_success_rate: f64,
    /// Greedy success rate on the evaluation episodes of the train goals, where one ran.
    pub eval_success_rate: Option<f64>,
    /// The same on the held-out goals, where the benchmark has them.
    pub held_out_success_rate: Option<f64>,
    pub epsilon: f64,
    /// Each loss by name, averaged over the interval's updates that computed it; a loss none
    /// did is absent (written as an empty cell).
    pub losses: Vec<(&'static str, f64)>,
    pub q_mean: f64,
    /// Environment steps per second over the interval, wall clock: updates and evaluation included.
    pub sps: f64,
}

/// Writes rows to `metrics.csv`, with one column per loss of the method.
pub struct MetricsWriter<W: Write> {
    out: W,
    loss_names: Vec<&'static str>,
}

/// The header of `metrics.csv` for a method with these losses.
pub fn metrics_header(loss_names: &[&str]) -> String {
    let losses: Vec<String> = loss_names.iter().map(|n| format!("losses/{n}")).collect();
    format!(
        "env_steps,episodes,train_success_rate,eval_success_rate,held_out_success_rate,epsilon,q_mean,sps,{}",
        losses.join(",")
    )
}

impl<W: Write> MetricsWriter<W> {
    /// A writer that starts with the header.
    pub fn new(mut out: W, loss_names: &[&'static str]) -> std::io::Result<Self> {
        writeln!(out, "{}", metrics_header(loss_names))?;
        Ok(Self { out, loss_names: loss_names.to_vec() })
    }

    /// A writer that appends rows to a file that has its header (a resumed run).
    pub fn appending(out: W, loss_names: &[&'static str]) -> Self {
        Self { out, loss_names: loss_names.to_vec() }
    }

    pub fn write(&mut self, row: &MetricsRow) -> std::io::Result<()> {
        let rate = |r: Option<f64>| r.map_or(String::new(), |r| format!("{r:.4}"));
        let (eval, held_out) = (rate(row.eval_success_rate), rate(row.held_out_success_rate));
        let losses: Vec<String> = self
            .loss_names
            .iter()
            .map(|name| {
                row.losses.iter().find(|(n, _)| n == name).map_or(String::new(), |(_, v)| format!("{v:.6}"))
            })
            .collect();
        writeln!(
            self.out,
            "{},{},{:.4},{eval},{held_out},{:.4},{:.5},{:.1},{}",
            row.env_steps,
            row.episodes,
            row.train_success_rate,
            row.epsilon,
            row.q_mean,
            row.sps,
            losses.join(",")
        )?;
        self.out.flush()
    }
}

/// A metrics CSV that does not parse: the line and what is wrong with it.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct MetricsError(pub String);

/// A metrics CSV read back: its columns and rows of values (empty cells as `None`).
#[derive(Clone, Debug, PartialEq)]
pub struct MetricsTable {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<Option<f64>>>,
}

impl MetricsTable {
    /// Parses a CSV written by [`MetricsWriter`]; the error names the line.
    pub fn parse(text: &str) -> Result<Self, MetricsError> {
        let mut lines = text.lines();
        let columns: Vec<String> =
            lines.next().ok_or(MetricsError("empty file".into()))?.split(',').map(str::to_string).collect();
        let mut rows = Vec::new();
        for (number, line) in lines.enumerate() {
            let cells: Vec<&str> = line.split(',').collect();
            if cells.len() != columns.len() {
                return Err(MetricsError(format!(
                    "line {} has {} cells, the header {}",
                    number + 2,
                    cells.len(),
                    columns.len()
                )));
            }
            let values = cells
                .iter()
                .map(|c| if c.is_empty() { Ok(None) } else { c.parse::<f64>().map(Some) })
                .collect::<Result<Vec<_>, _>>()
                .map_err(|_| MetricsError(format!("line {} has a cell that is not a number", number + 2)))?;
            rows.push(values);
        }
        Ok(Self { columns, rows })
    }

    /// The values of column `name`, one per row.
    pub fn column(&self, name: &str) -> Option<Vec<Option<f64>>> {
        let index = self.columns.iter().position(|c| c == name)?;
        Some(self.rows.iter().map(|row| row[index]).collect())
    }
}
