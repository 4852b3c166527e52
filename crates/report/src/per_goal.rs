//! Success per goal: which goals a method misses, not only how many. A mean over goals can
//! hide that a method fails one goal of a pair worded alike, or one pose of many, and the
//! other methods do not; the table sets each goal's success beside every method's.

use pigoal_experiment::RunState;
use pigoal_experiment::statistics::mean_and_std;

use crate::results::RunResult;

/// The per-goal table of `task`: a row per goal, in the evaluations' order, and a column per
/// method, each cell the mean success over the method's finished runs at their last
/// evaluation, the row's best in bold. `None` where no finished run holds goals.
pub fn per_goal_markdown(results: &[RunResult], task: &str, methods: &[String]) -> Option<String> {
    let finished: Vec<&RunResult> =
        results.iter().filter(|r| r.task() == task && r.state == RunState::Finished).collect();
    let mut labels: Vec<&str> = Vec::new();
    for goal in finished.iter().flat_map(|r| &r.per_goal) {
        if !labels.contains(&goal.label.as_str()) {
            labels.push(&goal.label);
        }
    }
    if labels.is_empty() {
        return None;
    }
    let methods: Vec<&String> =
        methods.iter().filter(|m| finished.iter().any(|r| &r.method() == *m)).collect();
    let mut md = format!(
        "| goal | {} |\n|---|{}\n",
        methods.iter().map(|m| m.as_str()).collect::<Vec<_>>().join(" | "),
        "---|".repeat(methods.len())
    );
    for &label in &labels {
        let means: Vec<Option<f64>> = methods
            .iter()
            .map(|method| {
                let rates: Vec<f64> = finished
                    .iter()
                    .filter(|r| &&r.method() == method)
                    .filter_map(|r| r.per_goal.iter().find(|g| g.label == label).map(|g| g.rate))
                    .collect();
                (!rates.is_empty()).then(|| mean_and_std(&rates).0)
            })
            .collect();
        let best = means.iter().flatten().copied().fold(f64::NEG_INFINITY, f64::max);
        let cells: Vec<String> = means
            .iter()
            .map(|mean| match mean {
                Some(m) if format!("{m:.2}") == format!("{best:.2}") => format!("**{m:.2}**"),
                Some(m) => format!("{m:.2}"),
                None => "—".to_string(),
            })
            .collect();
        md.push_str(&format!("| {} | {} |\n", label.replace('|', "\\|"), cells.join(" | ")));
    }
    Some(md)
}

#[cfg(test)]
mod tests {
    use pigoal_experiment::sweep::PlannedRun;

    use super::*;
    use crate::results::GoalSuccess;

    fn run(method: &str, seed: u64, state: RunState, rates: &[(&str, f64)]) -> RunResult {
        RunResult {
            run: PlannedRun {
                name: format!("os-{method}-s{seed}"),
                env: "object-search".into(),
                preset: "small".into(),
                method: pigoal_experiment::Method::parse(method).unwrap(),
                seed,
                grid: Vec::new(),
            },
            state,
            curve: vec![(200, 0.5)],
            commit: None,
            planned_steps: Some(200),
            beta: None,
            pretrain_steps: None,
            settings: None,
            apart: Vec::new(),
            per_goal: rates.iter().map(|&(label, rate)| GoalSuccess { label: label.into(), rate }).collect(),
        }
    }

    #[test]
    fn each_goal_gets_every_methods_mean_over_its_finished_seeds() {
        let results = [
            run("pi-goal", 0, RunState::Finished, &[("red cup", 1.0), ("blue cup", 0.0)]),
            run("pi-goal", 1, RunState::Finished, &[("red cup", 0.5), ("blue cup", 0.5)]),
            run("pi-goal", 2, RunState::Running, &[("red cup", 0.0), ("blue cup", 0.0)]),
            run("dqn", 0, RunState::Finished, &[("blue cup", 0.75), ("a | b", 0.25)]),
        ];
        let methods = ["pi-goal".to_string(), "dqn".to_string(), "vae".to_string()];
        let table = per_goal_markdown(&results, "object-search / small", &methods).unwrap();
        assert_eq!(
            table,
            "| goal | pi-goal | dqn |\n|---|---|---|\n\
             | red cup | **0.75** | — |\n\
             | blue cup | 0.25 | **0.75** |\n\
             | a \\| b | — | **0.25** |\n"
        );
        assert_eq!(per_goal_markdown(&results, "object-manipulation / small", &methods), None);
    }
}
