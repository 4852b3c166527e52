//! `pigoal report` on small real sweeps: Table I with the IQM, the learning curves, the
//! ablation bars and success against β, with a run that did not finish marked, not dropped.

use std::path::Path;
use std::process::Command;

fn pigoal(args: &[&str], dir: &Path) -> std::process::Output {
    let output =
        Command::new(env!("CARGO_BIN_EXE_pigoal")).args(args).current_dir(dir).output().expect("pigoal runs");
    assert!(output.status.success(), "{args:?}: {}", String::from_utf8_lossy(&output.stderr));
    output
}

/// Runs pigoal expecting a user error: exit status 2 and one line, which it returns.
fn pigoal_fails(args: &[&str], dir: &Path) -> String {
    let output =
        Command::new(env!("CARGO_BIN_EXE_pigoal")).args(args).current_dir(dir).output().expect("pigoal runs");
    let stderr = String::from_utf8_lossy(&output.stderr).trim_end().to_string();
    assert_eq!(output.status.code(), Some(2), "{args:?}: {stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    stderr
}

const SHORT: [&str; 14] = [
    "--steps",
    "400",
    "--set",
    "learning_starts=100",
    "--set",
    "log_interval=200",
    "--set",
    "eval_episodes=8",
    "--set",
    "max_steps=12",
    "--set",
    "image_height=36",
    "--set",
    "image_width=36",
];

fn png_size(path: &Path) -> (u32, u32) {
    let image = image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    (image.width(), image.height())
}

#[test]
fn a_report_tabulates_and_plots_a_sweep_and_marks_a_missing_seed() {
    let dir = tempfile::tempdir().unwrap();
    let sweep =
        [
            &[
                "sweep",
                "--methods",
                "pi-goal,pi-goal-mean,dqn",
                "--seeds",
                "0..2",
                "--jobs",
                "2",
                "--out",
                "s",
            ][..],
            &SHORT,
        ]
        .concat();
    pigoal(&sweep, dir.path());
    // One run as if killed after its first row: it has no value at step 400.
    let cut = dir.path().join("s/runs/object-manipulation-tiny-dqn-s1");
    let metrics = std::fs::read_to_string(cut.join("metrics.csv")).unwrap();
    std::fs::write(cut.join("metrics.csv"), metrics.lines().take(2).collect::<Vec<_>>().join("\n")).unwrap();
    std::fs::write(cut.join("status.json"), r#"{"state":"running","env_steps":200,"updated":0}"#).unwrap();

    let output = pigoal(&["report", "s", "--steps", "400", "--metric", "train"], dir.path());
    assert!(String::from_utf8_lossy(&output.stdout).contains("wrote s/report/report.md"));
    let report = std::fs::read_to_string(dir.path().join("s/report/report.md")).unwrap();
    for expected in [
        "## Table I: success rate at 400 environment steps",
        "| method | object-manipulation / tiny |",
        "| pi-goal-mean | ",
        "(1/2 seeds)",
        "- `object-manipulation-tiny-dqn-s1`: running (last evaluated at step 200, short of 400)",
        "| method | IQM | 95% CI | runs |",
        "| dqn | ",
        "1/2 |",
        "![object-manipulation / tiny](curves-object-manipulation-tiny.png)",
        "## Ablations (Fig. 6)",
        "5 finished, 1 running.",
        "Every run came from the build of commit `",
        "| method X | P(pi-goal > X) | 95% CI | tasks |",
        "| pi-goal-mean | ",
    ] {
        assert!(report.contains(expected), "report.md lacks '{expected}':\n{report}");
    }
    assert_eq!(report.matches("**").count() % 2, 0);
    // The training success is not kept per goal; the greedy success is.
    assert!(!report.contains("## Success per goal"), "{report}");
    pigoal(&["report", "s"], dir.path());
    let report = std::fs::read_to_string(dir.path().join("s/report/report.md")).unwrap();
    let goals = report.split("## Success per goal").nth(1).unwrap_or_else(|| panic!("{report}"));
    assert!(goals.contains("| goal | pi-goal | pi-goal-mean | dqn |"), "{goals}");
    assert!(goals.lines().any(|l| l.starts_with("| yaw ")), "a row per pose goal:\n{goals}");
    let figures = dir.path().join("s/report");
    assert_eq!(png_size(&figures.join("curves-object-manipulation-tiny.png")), (800, 520));
    assert!(png_size(&figures.join("ablations-object-manipulation-tiny.png")).0 >= 520);
    let svg = std::fs::read_to_string(figures.join("curves-object-manipulation-tiny.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("pi-goal-mean"), "the SVG has the legend");
    // A run the manifest lists whose directory was removed is refused, naming it.
    let gone = dir.path().join("s/runs/object-manipulation-tiny-pi-goal-s0");
    std::fs::rename(&gone, dir.path().join("aside")).unwrap();
    let stderr = pigoal_fails(&["report", "s"], dir.path());
    assert!(stderr.contains("lists run object-manipulation-tiny-pi-goal-s0, but"), "{stderr}");
    std::fs::rename(dir.path().join("aside"), &gone).unwrap();

    let beta = [
        &["sweep", "--methods", "pi-goal", "--seeds", "0", "--grid", "beta=0.001,0.1", "--out", "b"][..],
        &SHORT,
    ]
    .concat();
    pigoal(&beta, dir.path());
    pigoal(&["report", "b"], dir.path());
    let report = std::fs::read_to_string(dir.path().join("b/report/report.md")).unwrap();
    assert!(report.contains("## Success against β (Fig. 5)"), "{report}");
    assert!(report.contains("| pi-goal beta=0.1 | "), "{report}");
    assert!(png_size(&dir.path().join("b/report/beta-object-manipulation-tiny-pi-goal.png")).0 >= 520);
    // The probability of improvement against a β of the grid, in place of pi-goal.
    pigoal(&["report", "b", "--reference", "pi-goal beta=0.1", "--out", "b-ref"], dir.path());
    let report = std::fs::read_to_string(dir.path().join("b-ref/report.md")).unwrap();
    assert!(report.contains("| method X | P(pi-goal beta=0.1 > X) | 95% CI | tasks |"), "{report}");
    assert!(report.contains("| pi-goal beta=0.001 | "), "{report}");
    assert_eq!(
        pigoal_fails(&["report", "b", "--reference", "pi-goal beta=0.5", "--out", "b-bad"], dir.path()),
        "error: --reference 'pi-goal beta=0.5' is none of the runs' methods (accepted: pi-goal beta=0.001, pi-goal beta=0.1)"
    );
    assert!(!dir.path().join("b-bad").exists(), "a refused report writes nothing");
    // A β set without a grid (Table I's tuned β) joins the figure of a sweep over the others,
    // and so does pi-goal-no-infomin, as β = 0.
    let tuned =
        [&["sweep", "--methods", "pi-goal", "--seeds", "0", "--set", "beta=0.5", "--out", "t"][..], &SHORT]
            .concat();
    pigoal(&tuned, dir.path());
    pigoal(
        &[&["sweep", "--methods", "pi-goal-no-infomin", "--seeds", "0", "--out", "n"][..], &SHORT].concat(),
        dir.path(),
    );
    // One panel per table step, as the paper's Fig. 5 has 1M and 5M.
    pigoal(&["report", "b", "t", "n", "--out", "bt", "--steps", "200,400"], dir.path());
    assert!(png_size(&dir.path().join("bt/beta-object-manipulation-tiny-pi-goal-at-200.png")).0 >= 520);
    let svg = std::fs::read_to_string(dir.path().join("bt/beta-object-manipulation-tiny-pi-goal-at-400.svg"))
        .unwrap();
    let labels: Vec<&str> = svg.lines().map(str::trim).filter(|l| l.starts_with("β=")).collect();
    assert_eq!(labels, ["β=0", "β=0.001", "β=0.1", "β=0.5"], "the bars' labels");
    // On its own, one β, it makes no β figure.
    pigoal(&["report", "n"], dir.path());
    assert!(!dir.path().join("n/report/beta-object-manipulation-tiny-pi-goal-no-infomin.png").exists());

    // The tidy CSV and the LaTeX table, beside report.md.
    let output = pigoal(&["report", "s", "--steps", "400", "--format", "md,csv,latex"], dir.path());
    let printed = String::from_utf8_lossy(&output.stdout);
    assert!(printed.contains("wrote s/report/results.csv") && printed.contains("wrote s/report/table1.tex"));
    let csv = std::fs::read_to_string(dir.path().join("s/report/results.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("run,benchmark,method,seed,step,metric,value"));
    assert!(
        csv.contains(
            "\nobject-manipulation-tiny-dqn-s0,object-manipulation/tiny,dqn,0,400,eval_success_rate,"
        ),
        "{csv}"
    );
    assert!(csv.contains(",train_success_rate,"), "every metric is in the tidy file");
    assert!(lines.all(|line| line.split(',').count() == 7), "{csv}");
    let latex = std::fs::read_to_string(dir.path().join("s/report/table1.tex")).unwrap();
    assert!(latex.contains("\\begin{tabular}{lc}") && latex.contains("\\textbf{"), "{latex}");
    assert!(latex.contains("dqn & ") && latex.contains("(1/2)"), "{latex}");
    assert_eq!(
        pigoal_fails(&["report", "s", "--format", "md,pdf"], dir.path()),
        "error: unknown format 'pdf' (accepted: md, csv, latex)"
    );

    // At a fraction of each run's planned steps, beside the paper's Table I.
    pigoal(&["report", "s", "--fractions", "1", "--paper", "5M", "--out", "paper"], dir.path());
    let report = std::fs::read_to_string(dir.path().join("paper/report.md")).unwrap();
    assert!(
        report.contains(
            "## Table I: success rate at each run's planned steps (400 on object-manipulation / tiny)"
        ),
        "{report}"
    );
    assert!(report.contains("| method | object-manipulation / tiny | paper, 5M |"), "{report}");
    assert!(report.contains(" | 0.76 |"), "DQN's 0.76 at 5M:\n{report}");
    assert!(
        pigoal_fails(&["report", "s", "--fractions", "3/2"], dir.path())
            .starts_with("error: --fractions 3/2 is not a fraction of a run's steps")
    );
    assert_eq!(
        pigoal_fails(&["report", "s", "--steps", "400", "--paper", "1M,5M"], dir.path()),
        "error: --paper names 2 columns for 1 tables: give one per table, in the order of --steps or --fractions"
    );

    // Two sweeps together, one run of them from another build: the report says so.
    let provenance = dir.path().join("b/runs/object-manipulation-tiny-pi-goal-beta=0.001-s0/provenance.json");
    let text = std::fs::read_to_string(&provenance).unwrap();
    let commit = text.split("\"git_commit\"").nth(1).unwrap().split('"').nth(1).unwrap().to_string();
    std::fs::write(&provenance, text.replace(&commit, "0ther")).unwrap();
    let refused = pigoal_fails(&["report", "s", "b"], dir.path());
    assert_eq!(refused, "error: a report of 2 sweeps needs --out DIR");
    pigoal(&["report", "s", "b", "--out", "both"], dir.path());
    let report = std::fs::read_to_string(dir.path().join("both/report.md")).unwrap();
    for expected in [
        "# pigoal report: 2 sweeps",
        "from the 8 runs of `s`, `b`",
        "**Warning: these runs come from 2 different builds**: ",
        "(7 runs), `0ther` (1 run)",
        "| pi-goal beta=0.1 | ",
    ] {
        assert!(report.contains(expected), "report.md lacks '{expected}':\n{report}");
    }
}

#[test]
fn a_report_of_a_directory_that_is_not_a_sweep_is_refused_in_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let output = Command::new(env!("CARGO_BIN_EXE_pigoal"))
        .args(["report", "nowhere"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("nowhere is not a sweep directory"), "{stderr}");
    let output = Command::new(env!("CARGO_BIN_EXE_pigoal"))
        .args(["report", ".", "--metric", "best"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(
        String::from_utf8_lossy(&output.stderr)
            .contains("unknown metric 'best' (accepted: eval, train, held-out)")
    );
}
