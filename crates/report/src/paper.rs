//! The paper's own Table I (`../shared/paper/pi-goal.txt`, "TABLE I: Success rate at 1M and 5M
//! environment steps"), so that a report can set its figures beside a reproduction's. Which of
//! a sweep's steps stands for the paper's 1M or 5M is the study's choice (study/PLAN.md: B1
//! and B2), given to `pigoal report --paper`.

use crate::ReportError;

/// A column of the paper's Table I.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PaperColumn {
    OneMillion,
    FiveMillion,
}

/// The paper's methods, in its column order.
const METHODS: [&str; 6] = ["pi-goal", "ib", "vae", "rad", "curl", "dqn"];

/// Per benchmark (pigoal's name for it): the paper's success rates at 1M and at 5M steps, in
/// the order of [`METHODS`].
const TABLE_I: [(&str, [[f64; 6]; 2]); 3] = [
    ("object-manipulation", [[0.65, 0.53, 0.43, 0.52, 0.33, 0.46], [0.87, 0.78, 0.78, 0.80, 0.58, 0.76]]),
    ("object-search", [[0.98, 0.82, 0.87, 0.82, 0.69, 0.80], [1.0, 0.99, 1.0, 0.99, 0.98, 0.99]]),
    ("embodied-qa", [[0.49, 0.16, 0.14, 0.17, 0.13, 0.13], [0.94, 0.37, 0.31, 0.53, 0.32, 0.44]]),
];

impl PaperColumn {
    /// "1M" or "5M".
    pub fn parse(text: &str) -> Result<Self, ReportError> {
        match text {
            "1M" => Ok(Self::OneMillion),
            "5M" => Ok(Self::FiveMillion),
            other => Err(ReportError::Invalid(format!(
                "--paper {other} is not a column of the paper's Table I (accepted: 1M, 5M)"
            ))),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::OneMillion => "1M",
            Self::FiveMillion => "5M",
        }
    }

    /// Whether the paper reports benchmark `env`.
    pub fn has_benchmark(env: &str) -> bool {
        TABLE_I.iter().any(|(name, _)| *name == env)
    }

    /// The paper's success rate of `method` on benchmark `env`, and its rank there among the
    /// paper's six methods (0 the best; ties share the better rank, as the paper marks them);
    /// `None` where the paper has no such cell.
    pub fn value(self, env: &str, method: &str) -> Option<(f64, usize)> {
        let (_, columns) = TABLE_I.iter().find(|(name, _)| *name == env)?;
        let row = &columns[self as usize];
        let value = row[METHODS.iter().position(|m| *m == method)?];
        let mut better: Vec<f64> = row.iter().copied().filter(|&v| v > value).collect();
        better.sort_by(f64::total_cmp);
        better.dedup();
        Some((value, better.len()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_papers_cells_and_its_marks() {
        // 1M, Object Manipulation: PI-Goal 0.65 bold, IB 0.53 underlined, DQN 0.46.
        assert_eq!(PaperColumn::OneMillion.value("object-manipulation", "pi-goal"), Some((0.65, 0)));
        assert_eq!(PaperColumn::OneMillion.value("object-manipulation", "ib"), Some((0.53, 1)));
        assert_eq!(PaperColumn::OneMillion.value("object-manipulation", "dqn"), Some((0.46, 3)));
        // 5M, Object Search: PI-Goal and VAE tie at 1.0; the three at 0.99 are all second.
        assert_eq!(PaperColumn::FiveMillion.value("object-search", "vae"), Some((1.0, 0)));
        assert_eq!(PaperColumn::FiveMillion.value("object-search", "dqn"), Some((0.99, 1)));
        assert_eq!(PaperColumn::FiveMillion.value("embodied-qa", "rad"), Some((0.53, 1)));
        assert_eq!(PaperColumn::FiveMillion.value("embodied-qa", "pi-goal-shared"), None);
        assert_eq!(PaperColumn::FiveMillion.value("grid", "dqn"), None);
        assert!(PaperColumn::has_benchmark("embodied-qa") && !PaperColumn::has_benchmark("grid"));
        assert!(PaperColumn::parse("2M").unwrap_err().to_string().contains("accepted: 1M, 5M"));
    }
}
