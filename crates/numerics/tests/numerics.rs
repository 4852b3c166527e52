//! Every method's rounds of updates against the PyTorch reference: from the same initial
//! weights, minibatch and draws, each loss and the gradient of their sum for every trained
//! parameter of each update step of the first round (each step's after the Adam steps of
//! the steps before it), and every round's losses and each parameter's change over
//! [`ROUNDS`] rounds with their Adam steps, agree with `bench/reference/fixtures/numerics.json`
//! (written by bench/reference/numerics.py with torch; README there says how to regenerate it).

use std::collections::BTreeMap;

use pigoal_agents::Method;
use pigoal_numerics::{Case, CaseGoal, ROUNDS};
use serde::Deserialize;

/// Relative agreement required of every loss and every gradient of a round's first step (f32
/// on both sides).
const TOLERANCE: f64 = 1e-5;
/// The same for a step after another in the round: its parameters have moved by an Adam step,
/// lr·m/√v, which magnifies f32 rounding where a gradient is near 0 (its sign decides a step
/// of about lr). Measured at most 3.7e-5 (CURL's contrastive step, image goals).
const LATER_STEP_TOLERANCE: f64 = 1e-4;
/// Relative agreement required of the losses of later rounds and of the parameters' changes
/// over all rounds: Adam divides by the root of the second moment, which magnifies a gradient's
/// f32 rounding where the gradient is small (measured: at most 2.5e-4). What it must catch is
/// of order 1: another bias correction, ε or clipping, a skipped or extra step, a momentum
/// update of another rate.
const ROUNDS_TOLERANCE: f64 = 1e-3;

#[derive(Deserialize)]
struct Fixture {
    cases: BTreeMap<String, Expected>,
}

#[derive(Deserialize)]
struct Expected {
    /// The first round's update steps, in order.
    steps: Vec<ExpectedStep>,
    rounds: ExpectedRounds,
}

#[derive(Deserialize)]
struct ExpectedStep {
    step: String,
    losses: BTreeMap<String, f64>,
    gradients: BTreeMap<String, Summary>,
}

#[derive(Deserialize)]
struct ExpectedRounds {
    count: usize,
    losses: Vec<BTreeMap<String, f64>>,
    /// Each trained parameter's value after the last round minus its initial value.
    changes: BTreeMap<String, Summary>,
}

/// A tensor as the fixture summarises it.
#[derive(Deserialize)]
struct Summary {
    shape: Vec<usize>,
    norm: f64,
    sum: f64,
    values: Vec<f64>,
}

fn fixture() -> Fixture {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../bench/reference/fixtures/numerics.json");
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The fixture's sampled indices: all of them up to 256 elements, else k·n/64.
fn sampled_indices(len: usize, stored: usize) -> Vec<usize> {
    if stored == len { (0..len).collect() } else { (0..stored).map(|k| k * len / stored).collect() }
}

/// Relative differences of one case against a tolerance: the worst, and every one beyond it.
struct Comparison<'a> {
    case: String,
    tolerance: f64,
    worst: f64,
    failures: &'a mut Vec<String>,
}

impl Comparison<'_> {
    fn value(&mut self, what: &str, ours: f64, theirs: f64, scale: f64) {
        let relative = (ours - theirs).abs() / scale.max(f64::MIN_POSITIVE);
        self.worst = self.worst.max(relative);
        if relative > self.tolerance {
            self.failures.push(format!(
                "{} {what}: pigoal {ours:e}, torch {theirs:e} (relative {relative:.1e})",
                self.case
            ));
        }
    }

    /// A round's losses, by name.
    fn losses(&mut self, what: &str, ours: &[(&'static str, f32)], theirs: &BTreeMap<String, f64>) {
        let ours: BTreeMap<&str, f32> = ours.iter().copied().collect();
        let names: Vec<&str> = ours.keys().copied().collect();
        let expected: Vec<&str> = theirs.keys().map(String::as_str).collect();
        assert_eq!(names, expected, "{} {what}: the losses differ", self.case);
        for (loss, &value) in &ours {
            let reference = theirs[*loss];
            self.value(&format!("{what} {loss}"), value as f64, reference, reference.abs().max(1.0));
        }
    }

    /// A tensor against the fixture's summary of it: its norm, its sum and its sampled values.
    fn tensor(&mut self, name: &str, values: &[f64], shape: &[usize], reference: &Summary) {
        assert_eq!(shape, reference.shape, "{} {name}", self.case);
        let norm = values.iter().map(|v| v.powi(2)).sum::<f64>().sqrt();
        let sum: f64 = values.iter().sum();
        // Elements against the tensor's own size: the largest stored value, or its norm,
        // whichever is larger.
        let largest = reference.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let scale = largest.max(reference.norm / (values.len() as f64).sqrt()).max(1e-12);
        self.value(&format!("{name} norm"), norm, reference.norm, reference.norm.max(1e-12));
        // A sum against its own size or the norm, whichever is larger: a sum of many entries of
        // one sign (a decoder's weights under one reconstruction error) is far larger than the
        // norm, and its f32 rounding grows with it.
        let sum_scale = reference.norm.max(reference.sum.abs()).max(1e-12);
        self.value(&format!("{name} sum"), sum, reference.sum, sum_scale);
        let indices = sampled_indices(values.len(), reference.values.len());
        for (&index, &value) in indices.iter().zip(&reference.values) {
            self.value(&format!("{name}[{index}]"), values[index], value, scale);
        }
    }
}

/// Checks one case's first round, step by step; returns its worst relative difference.
fn check_first_round(case: &Case, expected: &Expected, failures: &mut Vec<String>) -> f64 {
    let (_, _, steps) = case.run();
    let ours: Vec<&str> = steps.iter().map(|s| s.step).collect();
    let theirs: Vec<&str> = expected.steps.iter().map(|s| s.step.as_str()).collect();
    assert_eq!(ours, theirs, "{}: the first round's steps differ", case.name());
    let mut comparison = Comparison { case: case.name(), tolerance: TOLERANCE, worst: 0.0, failures };
    for (index, (outcome, expected)) in steps.iter().zip(&expected.steps).enumerate() {
        comparison.tolerance = if index == 0 { TOLERANCE } else { LATER_STEP_TOLERANCE };
        comparison.losses(&format!("step {} loss", outcome.step), &outcome.losses, &expected.losses);
        let trained: Vec<_> =
            outcome.gradients.iter().filter(|g| expected.gradients.contains_key(&g.name)).collect();
        assert_eq!(
            trained.len(),
            expected.gradients.len(),
            "{} step {}: the trained parameters differ",
            case.name(),
            outcome.step
        );
        for gradient in trained {
            let values: Vec<f64> = gradient.values.iter().map(|&v| v as f64).collect();
            let name = format!("step {} {}", outcome.step, gradient.name);
            comparison.tensor(&name, &values, &gradient.shape, &expected.gradients[&gradient.name]);
        }
    }
    comparison.worst
}

/// Checks one case's rounds with their Adam steps; returns its worst relative difference.
fn check_rounds(case: &Case, expected: &ExpectedRounds, failures: &mut Vec<String>) -> f64 {
    assert_eq!(expected.count, ROUNDS, "the fixture has {} rounds: regenerate it", expected.count);
    let (initial, _, rounds) = case.run_rounds(ROUNDS);
    let mut comparison = Comparison { case: case.name(), tolerance: ROUNDS_TOLERANCE, worst: 0.0, failures };
    for (round, (ours, theirs)) in rounds.losses.iter().zip(&expected.losses).enumerate() {
        comparison.losses(&format!("round {} loss", round + 1), ours, theirs);
    }
    let names: Vec<&str> = rounds.trained.iter().map(|t| t.name.as_str()).collect();
    let expected_names: Vec<&str> = expected.changes.keys().map(String::as_str).collect();
    let mut sorted = names.clone();
    sorted.sort_unstable();
    assert_eq!(sorted, expected_names, "{}: the trained parameters differ", case.name());
    for trained in &rounds.trained {
        let start =
            initial.iter().find(|w| w.name == trained.name).expect("every trained parameter was saved");
        let change: Vec<f64> = trained
            .values
            .iter()
            .zip(&start.values)
            .map(|(&after, &before)| after as f64 - before as f64)
            .collect();
        comparison.tensor(
            &format!("{} change", trained.name),
            &change,
            &trained.shape,
            &expected.changes[&trained.name],
        );
    }
    comparison.worst
}

/// Every case of every method and goal form, with its expected values.
fn cases(fixture: &Fixture) -> Vec<(Case, &Expected)> {
    let cases: Vec<(Case, &Expected)> = Method::ALL
        .iter()
        .flat_map(|&method| CaseGoal::ALL.map(|goal| Case::new(method, goal)))
        .map(|case| {
            let expected = fixture.cases.get(&case.name()).unwrap_or_else(|| {
                panic!("no case {} in the fixture: regenerate it (bench/reference/README.md)", case.name())
            });
            (case, expected)
        })
        .collect();
    assert_eq!(cases.len(), Method::ALL.len() * CaseGoal::ALL.len());
    cases
}

#[test]
fn every_methods_losses_and_gradients_agree_with_pytorch() {
    let fixture = fixture();
    let mut failures = Vec::new();
    for (case, expected) in cases(&fixture) {
        let worst = check_first_round(&case, expected, &mut failures);
        println!("{}: worst relative difference {worst:.1e}", case.name());
    }
    assert!(failures.is_empty(), "{} disagreements:\n{}", failures.len(), failures.join("\n"));
}

/// The optimiser and the loop of rounds around the losses: Adam's moments, each tensor's
/// clipping, the parameters a method leaves without a gradient (the critics of
/// `pi-goal-no-infomax`), and CURL's momentum update of its key encoder.
#[test]
fn every_methods_rounds_with_their_adam_steps_agree_with_pytorch() {
    let fixture = fixture();
    let mut failures = Vec::new();
    for (case, expected) in cases(&fixture) {
        let worst = check_rounds(&case, &expected.rounds, &mut failures);
        println!("{}: {ROUNDS} rounds, worst relative difference {worst:.1e}", case.name());
    }
    assert!(failures.is_empty(), "{} disagreements:\n{}", failures.len(), failures.join("\n"));
}
