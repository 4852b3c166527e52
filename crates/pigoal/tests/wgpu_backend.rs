//! burn's wgpu backend (`--device wgpu`, issue 47) against burn-flex: one round of DQN and of
//! PI-Goal on the numerics cases' inputs (36×36 image observations and goals, as Object
//! Manipulation `small` has them), from the same weights, minibatch and draws, gives the
//! same losses and the same gradient for every trained parameter within [`TOLERANCE`]; and
//! `pigoal train --device wgpu` trains both with finite losses, the same metrics for the same
//! seed.
//!
//! Runs where wgpu finds an adapter: a GPU, or Mesa's software Vulkan (`lavapipe`, Debian's
//! `mesa-vulkan-drivers`, which `.ci/run` installs). Built only with `--features wgpu`:
//! `cargo test --release -p pigoal --features wgpu --test wgpu_backend`.

mod common;

use burn::tensor::{Device, DeviceKind};
use common::short_run_on;
use pigoal_agents::Method;
use pigoal_numerics::{Case, CaseGoal, StepOutcome};

/// Relative agreement of every loss and gradient element, against the larger of 1 and the
/// loss, or of the gradient tensor's largest element: the two backends sum in other orders
/// (wgpu's matmul tiles against gemm's), in f32. Measured on Mesa's lavapipe: at most 1.1e-6
/// for both methods (docs/performance.md, "Backends"); the bound is the PyTorch fixtures'.
const TOLERANCE: f64 = 1e-5;

fn worst_difference(case: &Case, flex: &[StepOutcome], wgpu: &[StepOutcome]) -> f64 {
    let name = case.name();
    assert_eq!(
        flex.iter().map(|s| s.step).collect::<Vec<_>>(),
        wgpu.iter().map(|s| s.step).collect::<Vec<_>>(),
        "{name}: the steps differ"
    );
    let mut worst = 0.0f64;
    for (ours, theirs) in wgpu.iter().zip(flex) {
        assert_eq!(ours.losses.len(), theirs.losses.len(), "{name} {}", ours.step);
        for ((loss, value), (_, reference)) in ours.losses.iter().zip(&theirs.losses) {
            let (value, reference) = (*value as f64, *reference as f64);
            assert!(value.is_finite(), "{name} {} {loss}: {value}", ours.step);
            worst = worst.max((value - reference).abs() / reference.abs().max(1.0));
        }
        assert_eq!(ours.gradients.len(), theirs.gradients.len(), "{name} {}", ours.step);
        for (gradient, reference) in ours.gradients.iter().zip(&theirs.gradients) {
            assert_eq!(gradient.name, reference.name, "{name} {}", ours.step);
            assert_eq!(gradient.shape, reference.shape, "{name} {}", gradient.name);
            let scale = reference.values.iter().fold(0.0f64, |m, v| m.max(v.abs() as f64)).max(1e-12);
            for (value, expected) in gradient.values.iter().zip(&reference.values) {
                assert!(value.is_finite(), "{name} {}: {value}", gradient.name);
                worst = worst.max((*value as f64 - *expected as f64).abs() / scale);
            }
        }
    }
    worst
}

#[test]
fn a_round_on_wgpu_agrees_with_flex_for_dqn_and_pi_goal() {
    for method in [Method::Dqn, Method::PiGoal] {
        let case = Case::new(method, CaseGoal::Image);
        let (_, _, flex) = case.run();
        let (_, _, wgpu) = case.run_on(Device::wgpu(DeviceKind::DefaultDevice));
        let worst = worst_difference(&case, &flex, &wgpu);
        eprintln!("{}: worst relative difference wgpu against flex {worst:.1e}", case.name());
        assert!(worst <= TOLERANCE, "{}: {worst:e} > {TOLERANCE:e}", case.name());
    }
}

/// With `--features wgpu`: DQN and PI-Goal train on burn's wgpu backend (in CI on Mesa's
/// software Vulkan) with finite losses, and a run is still a function of its seed.
#[test]
fn dqn_and_pi_goal_train_on_wgpu_with_finite_losses_and_reproducibly() {
    let dir = tempfile::tempdir().unwrap();
    let run = |method: &str, out: &str| short_run_on("wgpu", method, dir.path(), out);
    for method in ["dqn", "pi-goal"] {
        let metrics = run(method, method);
        assert_eq!(metrics.len(), 3, "{metrics:?}");
        let losses: Vec<f64> = metrics[2].split(',').skip(7).map(|v| v.parse().unwrap()).collect();
        assert!(!losses.is_empty() && losses.iter().all(|l| l.is_finite()), "{method}: {metrics:?}");
        if method == "pi-goal" {
            assert_eq!(metrics, run(method, "again"), "two wgpu runs with the same seed differ");
        }
    }
}

/// Where wgpu finds no adapter (here: Vulkan's and EGL's loaders pointed at nothing), `--device
/// wgpu` is a one-line error with exit status 2 that says what to install, and no run
/// directory is made.
#[test]
fn a_machine_without_an_adapter_gets_a_one_line_error() {
    let dir = tempfile::tempdir().unwrap();
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_pigoal"))
        .args(["train", "--device", "wgpu", "--steps", "104", "--out", "run"])
        .current_dir(dir.path())
        .env("VK_DRIVER_FILES", "/nonexistent.json")
        .env("VK_ICD_FILENAMES", "/nonexistent.json")
        .env("__EGL_VENDOR_LIBRARY_DIRS", "/nonexistent")
        .env("__EGL_VENDOR_LIBRARY_FILENAMES", "/nonexistent.json")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    let errors: Vec<&str> = stderr.lines().filter(|line| line.starts_with("error: --device")).collect();
    assert_eq!(errors.len(), 1, "{stderr}");
    assert!(errors[0].contains("no adapter") && errors[0].contains("mesa-vulkan-drivers"), "{stderr}");
    assert!(!dir.path().join("run").exists());
}
