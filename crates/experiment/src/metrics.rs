//! The metrics of a run: one CSV row per logging interval, with stable column names.

use std::io::Write;

/// One logging interval of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricsRow {
    pub env_steps: usize,
    pub episodes: usize,
    /// Success rate of the last (up to 100) finished training episodes, ε-greedy.
    pub train_success_rate: f64,
    /// Greedy success rate on the evaluation episodes, where an evaluation ran.
    pub eval_success_rate: Option<f64>,
    pub epsilon: f64,
    /// Each loss by name, averaged over the interval's updates (NaN before learning starts).
    pub losses: Vec<(&'static str, f64)>,
    pub q_mean: f64,
    /// Environment steps per second over the interval, wall clock: updates and evaluation included.
    pub sps: f64,
}

/// Writes rows to `metrics.csv`, the header from the first row's loss names.
pub struct MetricsWriter<W: Write> {
    out: W,
    loss_names: Vec<&'static str>,
}

impl<W: Write> MetricsWriter<W> {
    pub fn new(mut out: W, loss_names: &[&'static str]) -> std::io::Result<Self> {
        let losses: Vec<String> = loss_names.iter().map(|n| format!("losses/{n}")).collect();
        writeln!(
            out,
            "env_steps,episodes,train_success_rate,eval_success_rate,epsilon,q_mean,sps,{}",
            losses.join(",")
        )?;
        Ok(Self { out, loss_names: loss_names.to_vec() })
    }

    pub fn write(&mut self, row: &MetricsRow) -> std::io::Result<()> {
        let eval = row.eval_success_rate.map_or(String::new(), |r| format!("{r:.4}"));
        let losses: Vec<String> = self
            .loss_names
            .iter()
            .map(|name| {
                row.losses.iter().find(|(n, _)| n == name).map_or(String::new(), |(_, v)| format!("{v:.6}"))
            })
            .collect();
        writeln!(
            self.out,
            "{},{},{:.4},{eval},{:.4},{:.5},{:.1},{}",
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
