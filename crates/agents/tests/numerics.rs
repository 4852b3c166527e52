//! Every method's round of updates against the PyTorch reference: from the same initial
//! weights, minibatch and draws, each loss and the gradient of their sum for every trained
//! parameter agree with `bench/reference/fixtures/numerics.json` (written by
//! bench/reference/numerics.py with torch; README there says how to regenerate it).

use std::collections::BTreeMap;

use pigoal_agents::Method;
use pigoal_agents::numerics::{Case, CaseGoal};
use serde::Deserialize;

/// Relative agreement required of every loss and every gradient (f32 on both sides).
const TOLERANCE: f64 = 1e-5;

#[derive(Deserialize)]
struct Fixture {
    cases: BTreeMap<String, Expected>,
}

#[derive(Deserialize)]
struct Expected {
    losses: BTreeMap<String, f64>,
    gradients: BTreeMap<String, ExpectedGradient>,
}

#[derive(Deserialize)]
struct ExpectedGradient {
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

/// Checks one case; returns its worst relative difference.
fn check(case: &Case, expected: &Expected, failures: &mut Vec<String>) -> f64 {
    let name = case.name();
    let (_, _, outcome) = case.run();
    let mut worst: f64 = 0.0;
    let mut compare = |what: String, ours: f64, theirs: f64, scale: f64| {
        let relative = (ours - theirs).abs() / scale.max(f64::MIN_POSITIVE);
        worst = worst.max(relative);
        if relative > TOLERANCE {
            failures
                .push(format!("{name} {what}: pigoal {ours:e}, torch {theirs:e} (relative {relative:.1e})"));
        }
    };
    let ours: BTreeMap<&str, f32> = outcome.losses.iter().copied().collect();
    let names: Vec<&str> = ours.keys().copied().collect();
    let theirs: Vec<&str> = expected.losses.keys().map(String::as_str).collect();
    assert_eq!(names, theirs, "{name}: the losses differ");
    for (loss, &value) in &ours {
        let reference = expected.losses[*loss];
        compare(format!("loss {loss}"), value as f64, reference, reference.abs().max(1.0));
    }
    let trained: Vec<_> =
        outcome.gradients.iter().filter(|g| expected.gradients.contains_key(&g.name)).collect();
    assert_eq!(trained.len(), expected.gradients.len(), "{name}: the trained parameters differ");
    for gradient in trained {
        let reference = &expected.gradients[&gradient.name];
        assert_eq!(gradient.shape, reference.shape, "{name} {}", gradient.name);
        let norm = gradient.values.iter().map(|&v| (v as f64).powi(2)).sum::<f64>().sqrt();
        let sum: f64 = gradient.values.iter().map(|&v| v as f64).sum();
        // Elements and the sum against the gradient's own size: the largest stored value, or
        // its norm, whichever is larger.
        let largest = reference.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let scale = largest.max(reference.norm / (gradient.values.len() as f64).sqrt()).max(1e-12);
        compare(format!("{} norm", gradient.name), norm, reference.norm, reference.norm.max(1e-12));
        // A sum against its own size or the norm, whichever is larger: a sum of many entries of
        // one sign (a decoder's weights under one reconstruction error) is far larger than the
        // norm, and its f32 rounding grows with it.
        let sum_scale = reference.norm.max(reference.sum.abs()).max(1e-12);
        compare(format!("{} sum", gradient.name), sum, reference.sum, sum_scale);
        let indices = sampled_indices(gradient.values.len(), reference.values.len());
        for (&index, &value) in indices.iter().zip(&reference.values) {
            compare(format!("{}[{index}]", gradient.name), gradient.values[index] as f64, value, scale);
        }
    }
    worst
}

#[test]
fn every_methods_losses_and_gradients_agree_with_pytorch() {
    let fixture = fixture();
    let mut failures = Vec::new();
    let mut checked = 0;
    for &method in Method::ALL {
        for goal in CaseGoal::ALL {
            let case = Case::new(method, goal);
            let expected = fixture.cases.get(&case.name()).unwrap_or_else(|| {
                panic!("no case {} in the fixture: regenerate it (bench/reference/README.md)", case.name())
            });
            let worst = check(&case, expected, &mut failures);
            println!("{}: worst relative difference {worst:.1e}", case.name());
            checked += 1;
        }
    }
    assert_eq!(checked, Method::ALL.len() * CaseGoal::ALL.len());
    assert!(failures.is_empty(), "{} disagreements:\n{}", failures.len(), failures.join("\n"));
}
