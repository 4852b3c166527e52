//! A sweep: the cross product of benchmarks, presets, methods, seeds and any grid of config
//! values, as a manifest of runs, each with its own run directory.
//!
//! The manifest (`manifest.tsv`, one line per run) and the run directories' `status.json` are
//! all a launcher needs: the local launcher (`pigoal sweep --jobs J`) and a cluster's job array
//! read the same files, and every run is `pigoal train --config RUN/config.toml --out RUN
//! --resume`, so running a sweep again skips finished runs and resumes interrupted ones.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use pigoal_agents::Method;
use pigoal_envs::EnvConfig;

use crate::FileError;
use crate::run_config::{Choices, RunConfig, RunConfigError};
use crate::run_dir::{RunDir, RunState, Status, write_atomically};
use crate::slurm::TaskState;

/// What to sweep over.
#[derive(Clone, Debug, Default)]
pub struct SweepSpec {
    pub envs: Vec<String>,
    pub presets: Vec<String>,
    pub methods: Vec<Method>,
    pub seeds: Vec<u64>,
    /// Each (KEY, values): one more dimension of the cross product.
    pub grid: Vec<(String, Vec<String>)>,
    pub steps: Option<usize>,
    /// `KEY=VALUE` set on every run.
    pub sets: Vec<String>,
    /// A base config file for every run.
    pub config: Option<PathBuf>,
}

/// One run of a sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannedRun {
    /// The run directory's name under `runs/`.
    pub name: String,
    pub env: String,
    pub preset: String,
    pub method: Method,
    pub seed: u64,
    /// The grid's `KEY=VALUE`s of this run.
    pub grid: Vec<String>,
}

/// Where a run stands for `pigoal sweep status`: its state, from its status file and Slurm's
/// word where the sweep went to Slurm, and why, for a run that failed or was interrupted.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Standing {
    pub state: RunState,
    pub why: Option<String>,
}

impl Standing {
    fn is(state: RunState) -> Self {
        Standing { state, why: None }
    }

    fn because(state: RunState, why: String) -> Self {
        Standing { state, why: Some(why) }
    }
}

/// What Slurm can say of a run's task.
#[derive(Clone, Copy, Debug)]
pub enum SlurmView<'a> {
    /// A local sweep, or Slurm cannot be asked: the status files alone.
    Unknown,
    /// Slurm's state of the run's task; `None` when no job of the sweep holds it (never
    /// submitted, or ended long enough ago that Slurm forgot it).
    Known(Option<&'a TaskState>),
}

/// Combines a run's status file with Slurm's view. A queued or running task wins over an old
/// failure (it is the retry); a status left `running` by a task that Slurm no longer runs is a
/// run that was interrupted.
pub fn standing(status: Option<&Status>, slurm: SlurmView) -> Standing {
    if status.is_some_and(|s| s.state == RunState::Finished) {
        return Standing::is(RunState::Finished);
    }
    let task = match slurm {
        SlurmView::Known(task) => task,
        SlurmView::Unknown => None,
    };
    if let Some(task) = task.filter(|task| task.is_active()) {
        return Standing::is(task.state);
    }
    let slurm_said = task.map_or(String::new(), |task| format!("; Slurm: {}", task.word));
    match status {
        Some(Status { state: RunState::Failed, error, exit_code, env_steps, .. }) => {
            let code = exit_code.map_or(String::new(), |c| format!("exit {c}, "));
            let why = error.as_deref().unwrap_or("no reason recorded");
            Standing::because(RunState::Failed, format!("{code}at step {env_steps}: {why}{slurm_said}"))
        }
        Some(Status { state: RunState::Interrupted, error, .. }) => {
            // "interrupted at step N by SIGTERM", without the status's advice to resume.
            let why = error.as_deref().and_then(|e| e.split(';').next()).unwrap_or("interrupted");
            Standing::because(
                RunState::Interrupted,
                format!("{why}; it resumes from its checkpoint{slurm_said}"),
            )
        }
        Some(Status { env_steps, .. }) => match slurm {
            SlurmView::Unknown => Standing::is(RunState::Running),
            SlurmView::Known(_) => Standing::because(
                RunState::Interrupted,
                format!(
                    "stopped at step {env_steps} while running{slurm_said}; it resumes from its checkpoint"
                ),
            ),
        },
        None if !slurm_said.is_empty() => {
            Standing::because(RunState::Failed, format!("ended before it started{slurm_said}"))
        }
        None => Standing::is(RunState::Pending),
    }
}

const MANIFEST_HEADER: &str = "index\trun\tenv\tpreset\tmethod\tseed\tgrid";

/// A manifest's run name: one plain folder name under the sweep's `runs/`, so that a sweep and
/// its report read only inside the sweep directory.
fn is_run_name(name: &str) -> bool {
    !name.is_empty() && name != "." && name != ".." && !name.contains(['/', '\\']) && !name.starts_with('.')
}

/// Why a sweep cannot be planned, prepared or read.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A `--seeds`, `--grid` or speeds-table value that does not parse, or a sweep that names a
    /// run twice: the message names the value and what is accepted.
    #[error("{0}")]
    Invalid(String),
    /// The directory is not this sweep's: another sweep, this one with other settings, or no
    /// manifest that reads.
    #[error("{0}")]
    Directory(String),
    #[error(transparent)]
    Config(#[from] RunConfigError),
    #[error(transparent)]
    File(#[from] FileError),
}

/// The most seeds one `--seeds` may name: each is a run.
pub const MAX_SEEDS: u64 = 10_000;

/// Parses seeds: `0..10` (10 excluded), `0..=9`, `3`, or a list `1,4,9`; at least one, at most
/// [`MAX_SEEDS`], none twice.
pub fn parse_seeds(text: &str) -> Result<Vec<u64>, SweepError> {
    let bad = || {
        SweepError::Invalid(format!("--seeds '{text}' cannot be read (accepted: 0..10, 0..=9, 3, or 1,4,9)"))
    };
    let number = |s: &str| s.trim().parse::<u64>().map_err(|_| bad());
    let range = |a: u64, end: u64| {
        if end.saturating_sub(a) > MAX_SEEDS {
            Err(SweepError::Invalid(format!(
                "--seeds '{text}' names {} seeds (accepted: at most {MAX_SEEDS})",
                end - a
            )))
        } else {
            Ok((a..end).collect::<Vec<u64>>())
        }
    };
    let seeds: Vec<u64> = if let Some((a, b)) = text.split_once("..=") {
        range(number(a)?, number(b)?.checked_add(1).ok_or_else(bad)?)?
    } else if let Some((a, b)) = text.split_once("..") {
        range(number(a)?, number(b)?)?
    } else {
        text.split(',').map(number).collect::<Result<_, _>>()?
    };
    if seeds.is_empty() {
        return Err(bad());
    }
    if seeds.len() as u64 > MAX_SEEDS {
        return Err(SweepError::Invalid(format!(
            "--seeds '{text}' names {} seeds (accepted: at most {MAX_SEEDS})",
            seeds.len()
        )));
    }
    let mut sorted = seeds.clone();
    sorted.sort_unstable();
    if let Some(twice) = sorted.windows(2).find(|w| w[0] == w[1]) {
        return Err(SweepError::Invalid(format!(
            "--seeds '{text}' names seed {} twice (accepted: distinct seeds)",
            twice[0]
        )));
    }
    Ok(seeds)
}

/// Parses `KEY=V1,V2,…`.
pub fn parse_grid(text: &str) -> Result<(String, Vec<String>), SweepError> {
    match text.split_once('=') {
        Some((key, values)) if !key.trim().is_empty() && !values.trim().is_empty() => {
            Ok((key.trim().to_string(), values.split(',').map(|v| v.trim().to_string()).collect()))
        }
        _ => Err(SweepError::Invalid(format!("--grid '{text}' is not KEY=V1,V2,… (e.g. beta=0,0.001,0.01)"))),
    }
}

impl SweepSpec {
    /// The runs of the cross product, in a fixed order (env, preset, grid, method, seed).
    pub fn runs(&self) -> Vec<PlannedRun> {
        let mut grid_points: Vec<Vec<String>> = vec![Vec::new()];
        for (key, values) in &self.grid {
            grid_points = grid_points
                .into_iter()
                .flat_map(|point| {
                    values.iter().map(move |v| [point.clone(), vec![format!("{key}={v}")]].concat())
                })
                .collect();
        }
        let mut runs = Vec::new();
        for env in &self.envs {
            // A benchmark of one preset (a world file) takes it, whatever the sweep's presets.
            let label = EnvConfig::label_of(env);
            let presets = match EnvConfig::only_preset(env) {
                Some(only) => vec![only.to_string()],
                None => self.presets.clone(),
            };
            for preset in &presets {
                for point in &grid_points {
                    for method in &self.methods {
                        for &seed in &self.seeds {
                            // A value may be a path: keep the run directory one level deep.
                            let suffix: String =
                                point.iter().map(|kv| format!("-{}", kv.replace(['/', '\\'], "_"))).collect();
                            runs.push(PlannedRun {
                                name: format!("{label}-{preset}-{method}{suffix}-s{seed}"),
                                env: env.clone(),
                                preset: preset.clone(),
                                method: *method,
                                seed,
                                grid: point.clone(),
                            });
                        }
                    }
                }
            }
        }
        runs
    }

    /// The resolved configuration of `run`: checked before anything runs.
    pub fn config_of(&self, run: &PlannedRun) -> Result<RunConfig, RunConfigError> {
        let choices = Choices {
            env: Some(run.env.clone()),
            preset: Some(run.preset.clone()),
            method: Some(run.method),
            seed: Some(run.seed),
            steps: self.steps,
            layout_seed: None,
            sets: [self.sets.clone(), run.grid.clone()].concat(),
            pretrain: None,
        };
        match &self.config {
            Some(path) => RunConfig::from_file(path, &choices),
            None => RunConfig::from_choices(&choices),
        }
    }
}

/// A sweep directory: `manifest.tsv` and `runs/NAME/` per run.
#[derive(Clone, Debug)]
pub struct SweepDir {
    path: PathBuf,
}

impl SweepDir {
    pub fn new(path: impl Into<PathBuf>) -> Self {
        Self { path: path.into() }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn manifest_path(&self) -> PathBuf {
        self.path.join("manifest.tsv")
    }

    pub fn run_dir(&self, run: &PlannedRun) -> RunDir {
        RunDir::new(self.path.join("runs").join(&run.name))
    }

    /// Writes the manifest and each run's config.toml, or checks that they are the ones there
    /// (a sweep run again): a sweep directory of another sweep, or of this one with another
    /// setting (`--steps`, `--set`, a config file), is refused untouched, naming the first
    /// difference. A run given twice is refused before anything is written.
    pub fn prepare(&self, runs: &[PlannedRun], configs: &[RunConfig]) -> Result<(), SweepError> {
        let mut names: Vec<&str> = runs.iter().map(|r| r.name.as_str()).collect();
        names.sort_unstable();
        if let Some(twice) = names.windows(2).find(|w| w[0] == w[1]) {
            return Err(SweepError::Invalid(format!(
                "run {} is in this sweep twice (a seed, benchmark, preset, method or grid value given twice)",
                twice[0]
            )));
        }
        let manifest = manifest_text(runs);
        match fs::read_to_string(self.manifest_path()) {
            Ok(existing) if existing != manifest => {
                let first = existing.lines().zip(manifest.lines()).find(|(a, b)| a != b);
                let detail = match first {
                    Some((a, b)) => format!("its line '{a}' would be '{b}'"),
                    None => {
                        format!("it has {} runs, this sweep {}", existing.lines().count() - 1, runs.len())
                    }
                };
                return Err(SweepError::Directory(format!(
                    "{} holds another sweep: {detail} (accepted: the same sweep, or another --out)",
                    self.path.display()
                )));
            }
            Ok(_) => {}
            Err(_) => {
                fs::create_dir_all(&self.path).map_err(FileError::of("create", &self.path))?;
                write_atomically(&self.manifest_path(), manifest.as_bytes())
                    .map_err(FileError::of("write", &self.manifest_path()))?;
            }
        }
        for (run, config) in runs.iter().zip(configs) {
            let run_dir = self.run_dir(run);
            if run_dir.config_path().exists() {
                let saved = run_dir.read_config()?;
                if let Some(difference) = saved.first_difference(config) {
                    return Err(SweepError::Directory(format!(
                        "{} holds this sweep with other settings: run {}'s {difference} here (accepted: the sweep's own flags, or another --out)",
                        self.path.display(),
                        run.name
                    )));
                }
                continue;
            }
            fs::create_dir_all(run_dir.path()).map_err(FileError::of("create", run_dir.path()))?;
            write_atomically(&run_dir.config_path(), config.to_toml().as_bytes())
                .map_err(FileError::of("write", &run_dir.config_path()))?;
        }
        Ok(())
    }

    /// The runs listed in the manifest.
    pub fn read_manifest(&self) -> Result<Vec<PlannedRun>, SweepError> {
        let path = self.manifest_path();
        let text = fs::read_to_string(&path).map_err(|e| {
            SweepError::Directory(format!(
                "{} is not a sweep directory: cannot read {}: {e}",
                self.path.display(),
                path.display()
            ))
        })?;
        let mut lines = text.lines();
        if lines.next() != Some(MANIFEST_HEADER) {
            return Err(SweepError::Directory(format!(
                "{}: not a pigoal manifest (its first line is not '{MANIFEST_HEADER}')",
                path.display()
            )));
        }
        let mut first_line_of = std::collections::HashMap::new();
        lines
            .enumerate()
            .map(|(number, line)| {
                let cells: Vec<&str> = line.split('\t').collect();
                let refuse = |why: String| {
                    SweepError::Directory(format!("{} line {}: {why}", path.display(), number + 2))
                };
                let bad = || refuse(format!("'{line}' is not a manifest row"));
                if cells.len() != 7 {
                    return Err(bad());
                }
                if !is_run_name(cells[1]) {
                    return Err(refuse(format!(
                        "run '{}' is not a folder of the sweep's runs/ (accepted: a run name, one folder without '/' or '..')",
                        cells[1]
                    )));
                }
                if let Some(first) = first_line_of.insert(cells[1].to_string(), number + 2) {
                    return Err(refuse(format!("run '{}' is listed twice (first on line {first})", cells[1])));
                }
                Ok(PlannedRun {
                    name: cells[1].to_string(),
                    env: cells[2].to_string(),
                    preset: cells[3].to_string(),
                    method: Method::parse(cells[4]).map_err(|_| bad())?,
                    seed: cells[5].parse().map_err(|_| bad())?,
                    grid: cells[6].split(' ').filter(|s| !s.is_empty()).map(str::to_string).collect(),
                })
            })
            .collect()
    }

    /// Whether `run`'s directory is there (a sweep writes every run's config.toml before
    /// running any, so a missing one was removed since).
    pub fn has_run_dir(&self, run: &PlannedRun) -> bool {
        self.run_dir(run).path().is_dir()
    }

    /// Where `run` stands, from its status file: `Pending` where it has none.
    pub fn state(&self, run: &PlannedRun) -> RunState {
        self.run_dir(run).read_status().map_or(RunState::Pending, |s| s.state)
    }
}

/// Environment steps per second that runs have measured, by benchmark, preset and method:
/// what `pigoal sweep --dry-run` estimates a sweep's time from.
#[derive(Clone, Debug, Default)]
pub struct MeasuredSpeeds {
    /// (env, preset, method) → (environment steps, seconds) summed over the runs measured.
    measured: BTreeMap<(String, String, String), (f64, f64)>,
    /// The machine a table was measured on, as its `# machine: ` line names it (in
    /// [`this_machine`](crate::run_dir::this_machine)'s words), where it has one.
    machine: Option<String>,
}

impl MeasuredSpeeds {
    /// Reads a table of `env<TAB>preset<TAB>method<TAB>env_steps_per_second` lines (`#` starts
    /// a comment; `# machine: ` names the machine), as `bench/measure-speeds.sh` writes it.
    pub fn parse_table(text: &str) -> Result<Self, SweepError> {
        let mut speeds = Self::default();
        for (number, line) in text.lines().enumerate() {
            let line = line.trim();
            if let Some(machine) = line.strip_prefix("# machine:") {
                speeds.machine = Some(machine.trim().to_string());
            }
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let bad = || {
                SweepError::Invalid(format!(
                    "line {}: '{line}' is not env, preset, method, steps per second",
                    number + 1
                ))
            };
            let cells: Vec<&str> = line.split('\t').collect();
            let [env, preset, method, sps] = cells[..] else { return Err(bad()) };
            let sps: f64 = sps.parse().map_err(|_| bad())?;
            if !(sps.is_finite() && sps > 0.0) {
                return Err(bad());
            }
            speeds.add(env, preset, method, sps, 1.0);
        }
        Ok(speeds)
    }

    /// Adds `steps` trained in `seconds` by a run of `env`, `preset` and `method`.
    pub fn add(&mut self, env: &str, preset: &str, method: &str, steps: f64, seconds: f64) {
        let entry = self.measured.entry((env.into(), preset.into(), method.into())).or_default();
        entry.0 += steps;
        entry.1 += seconds;
    }

    /// Adds what every run directory under `dir` (itself included, three levels down at most:
    /// a run, a sweep's `runs/`, a sweep or a folder of sweeps); returns how many runs added
    /// speeds.
    pub fn add_runs_under(&mut self, dir: &Path) -> usize {
        self.add_runs_within(dir, 3)
    }

    fn add_runs_within(&mut self, dir: &Path, depth: usize) -> usize {
        if self.add_run(&RunDir::new(dir)) {
            return 1;
        }
        let Some(depth) = depth.checked_sub(1) else { return 0 };
        let Ok(entries) = fs::read_dir(dir) else { return 0 };
        let mut children: Vec<PathBuf> = entries.flatten().map(|entry| entry.path()).collect();
        children.sort(); // the same sums, so the same estimate, on every file system
        children.iter().map(|child| self.add_runs_within(child, depth)).sum()
    }

    /// Adds what `run_dir` has measured, if it is a run that has written metrics.
    fn add_run(&mut self, run_dir: &RunDir) -> bool {
        let (Ok(config), Some((steps, seconds))) = (run_dir.read_config(), run_dir.measured_speed()) else {
            return false;
        };
        self.add(config.env.name(), &config.preset, config.method.name(), steps, seconds);
        true
    }

    /// Environment steps per second of `run`'s benchmark, preset and method, where measured.
    /// A variant that has none of its own takes its base method's (Figs. 3b and 6 vary PI-Goal
    /// and cost about what it does); the second field names that method then.
    pub fn of(&self, run: &PlannedRun) -> Option<(f64, Option<Method>)> {
        let measured = |method: &str| {
            let key = (run.env.clone(), run.preset.clone(), method.to_string());
            self.measured.get(&key).map(|(steps, seconds)| steps / seconds)
        };
        let base = run.method.variant_of();
        measured(run.method.name())
            .map(|speed| (speed, None))
            .or_else(|| base.and_then(|base| Some((measured(base.name())?, Some(base)))))
    }

    /// The machine the table was measured on, where its `# machine: ` line names one.
    pub fn machine(&self) -> Option<&str> {
        self.machine.as_deref()
    }

    /// Adds the speeds of `other` that this one has no measurement of.
    pub fn or(mut self, other: &MeasuredSpeeds) -> Self {
        for (key, value) in &other.measured {
            self.measured.entry(key.clone()).or_insert(*value);
        }
        self
    }
}

fn manifest_text(runs: &[PlannedRun]) -> String {
    let mut text = format!("{MANIFEST_HEADER}\n");
    for (index, run) in runs.iter().enumerate() {
        text.push_str(&format!(
            "{index}\t{}\t{}\t{}\t{}\t{}\t{}\n",
            run.name,
            run.env,
            run.preset,
            run.method,
            run.seed,
            run.grid.join(" ")
        ));
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_stands_by_its_status_file_and_slurms_word() {
        let status = |state, exit_code| Status {
            state,
            env_steps: 400,
            error: (state == RunState::Failed).then(|| "loss td became NaN".to_string()),
            updated: 0,
            exit_code,
            slurm_job: None,
        };
        let finished = status(RunState::Finished, None);
        let running = status(RunState::Running, None);
        let failed = status(RunState::Failed, Some(1));
        let queued = TaskState { state: RunState::Queued, word: "PENDING".into() };
        let cancelled = TaskState { state: RunState::Failed, word: "CANCELLED".into() };
        let state = |status, slurm| standing(status, slurm).state;
        assert_eq!(state(Some(&finished), SlurmView::Known(Some(&cancelled))), RunState::Finished);
        assert_eq!(state(None, SlurmView::Unknown), RunState::Pending);
        assert_eq!(state(None, SlurmView::Known(None)), RunState::Pending);
        assert_eq!(state(None, SlurmView::Known(Some(&queued))), RunState::Queued);
        // A retry queued after a failure is queued; a run's own status wins where Slurm is silent.
        assert_eq!(state(Some(&failed), SlurmView::Known(Some(&queued))), RunState::Queued);
        assert_eq!(state(Some(&running), SlurmView::Unknown), RunState::Running);
        assert_eq!(
            standing(Some(&failed), SlurmView::Unknown),
            Standing::because(RunState::Failed, "exit 1, at step 400: loss td became NaN".into())
        );
        // Left running by a task that Slurm no longer runs: interrupted, and it resumes.
        let stopped = standing(Some(&running), SlurmView::Known(Some(&cancelled)));
        assert_eq!(stopped.state, RunState::Interrupted);
        let why = stopped.why.unwrap();
        assert!(why.starts_with("stopped at step 400") && why.contains("Slurm: CANCELLED"), "{why}");
        assert_eq!(state(None, SlurmView::Known(Some(&cancelled))), RunState::Failed);
    }

    #[test]
    fn seeds_and_grids_parse_as_documented() {
        assert_eq!(parse_seeds("0..3").unwrap(), [0, 1, 2]);
        assert_eq!(parse_seeds("2..=4").unwrap(), [2, 3, 4]);
        assert_eq!(parse_seeds("1,4,9").unwrap(), [1, 4, 9]);
        assert!(parse_seeds("a..b").unwrap_err().to_string().starts_with("--seeds 'a..b' cannot be read"));
        assert!(parse_seeds("3..3").is_err());
        assert!(parse_seeds("1,1").unwrap_err().to_string().contains("names seed 1 twice"));
        assert!(
            parse_seeds("0..100000000")
                .unwrap_err()
                .to_string()
                .contains("names 100000000 seeds (accepted: at most 10000)")
        );
        assert_eq!(parse_grid("beta=0,0.01").unwrap(), ("beta".to_string(), vec!["0".into(), "0.01".into()]));
        assert!(parse_grid("beta").is_err());
    }

    #[test]
    fn a_variant_without_a_speed_of_its_own_takes_its_base_methods() {
        let run = |method: &str| PlannedRun {
            name: format!("object-search-small-{method}-s0"),
            env: "object-search".into(),
            preset: "small".into(),
            method: Method::parse(method).unwrap(),
            seed: 0,
            grid: vec![],
        };
        let mut speeds = MeasuredSpeeds::default();
        speeds.add("object-search", "small", "pi-goal", 600.0, 20.0);
        speeds.add("object-search", "small", "pi-goal-mean", 600.0, 30.0);
        assert_eq!(speeds.of(&run("pi-goal")), Some((30.0, None)));
        assert_eq!(speeds.of(&run("pi-goal-mean")), Some((20.0, None)), "its own speed first");
        assert_eq!(speeds.of(&run("pi-goal-shared")), Some((30.0, Some(Method::PiGoal))));
        assert_eq!(speeds.of(&run("ib")), None, "a method that is no variant borrows nothing");
    }

    #[test]
    fn a_speed_table_names_its_machine_and_refuses_a_bad_line() {
        let table = "# measured by bench/measure-speeds.sh\n# machine: AMD EPYC, 2 cores\n\
                     object-search\tsmall\tdqn\t124.8\n";
        let speeds = MeasuredSpeeds::parse_table(table).unwrap();
        assert_eq!(speeds.machine(), Some("AMD EPYC, 2 cores"));
        assert_eq!(speeds.measured.len(), 1);
        assert_eq!(MeasuredSpeeds::parse_table("object-search\tsmall\tdqn\t1\n").unwrap().machine(), None);
        let error = MeasuredSpeeds::parse_table("# machine: x\nobject-search\tsmall\tdqn\t-1\n").unwrap_err();
        assert!(error.to_string().contains("line 2: 'object-search\tsmall\tdqn\t-1' is not"), "{error}");
    }

    #[test]
    fn a_manifest_row_outside_the_sweep_or_listed_twice_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let sweep = SweepDir::new(dir.path());
        let row = |name: &str| format!("0\t{name}\tobject-manipulation\ttiny\tdqn\t0\t\n");
        for (rows, expected) in [
            (row("../../../etc"), "line 2: run '../../../etc' is not a folder of the sweep's runs/"),
            (row(".."), "run '..' is not a folder"),
            (row("/etc"), "run '/etc' is not a folder"),
            (row("a") + &row("b") + &row("a"), "line 4: run 'a' is listed twice (first on line 2)"),
        ] {
            fs::write(sweep.manifest_path(), format!("{MANIFEST_HEADER}\n{rows}")).unwrap();
            let error = sweep.read_manifest().unwrap_err().to_string();
            assert!(error.contains(expected), "{error}");
        }
        fs::write(sweep.manifest_path(), format!("{MANIFEST_HEADER}\n{}", row("a") + &row("b"))).unwrap();
        assert_eq!(sweep.read_manifest().unwrap().len(), 2);
    }

    #[test]
    fn the_cross_product_names_every_run_and_the_manifest_reads_back() {
        let spec = SweepSpec {
            envs: vec!["object-manipulation".into()],
            presets: vec!["tiny".into()],
            methods: vec![Method::Dqn, Method::PiGoal],
            seeds: vec![0, 1],
            grid: vec![("beta".into(), vec!["0".into(), "0.1".into()])],
            ..SweepSpec::default()
        };
        let runs = spec.runs();
        assert_eq!(runs.len(), 8);
        assert_eq!(runs[0].name, "object-manipulation-tiny-dqn-beta=0-s0");
        assert_eq!(runs[7].name, "object-manipulation-tiny-pi-goal-beta=0.1-s1");
        assert_eq!(spec.config_of(&runs[7]).unwrap().agent.beta, 0.1);
        let dir = tempfile::tempdir().unwrap();
        let sweep = SweepDir::new(dir.path().join("sweep"));
        let configs: Vec<RunConfig> = runs.iter().map(|r| spec.config_of(r).unwrap()).collect();
        sweep.prepare(&runs, &configs).unwrap();
        assert_eq!(sweep.read_manifest().unwrap(), runs);
        sweep.prepare(&runs, &configs).unwrap();
        assert_eq!(sweep.state(&runs[0]), RunState::Pending);
        let error = sweep.prepare(&runs[..4], &configs[..4]).unwrap_err().to_string();
        let paths =
            SweepSpec { grid: vec![("goal_texts".into(), vec!["texts/a.txt".into()])], ..spec.clone() };
        assert_eq!(paths.runs()[0].name, "object-manipulation-tiny-dqn-goal_texts=texts_a.txt-s0");
        assert!(error.contains("holds another sweep: it has 8 runs, this sweep 4"), "{error}");
    }
}
