//! How a local sweep is going: runs done, running and failed, and an ETA from the runs that
//! have finished. On a terminal it is a progress bar; elsewhere (a log, a batch job) one plain
//! line each time a run starts or ends, so `tail -f` shows the same.

use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};
use pigoal_experiment::launcher::{LaunchObserver, RunFailure};
use pigoal_experiment::sweep::PlannedRun;

use crate::stop_signals::StopSignals;

/// The sweep's counts, shared by its launcher threads.
pub struct SweepProgress {
    runs: usize,
    jobs: usize,
    counts: Mutex<Counts>,
    bar: Option<ProgressBar>,
    /// SIGINT or SIGTERM, forwarded to the running runs once caught.
    signals: StopSignals,
}

#[derive(Default)]
struct Counts {
    done: usize,
    failed: usize,
    running: usize,
    /// Seconds each finished run took.
    durations: Vec<f64>,
}

impl Counts {
    /// Seconds left: the mean of the finished runs over the runs not yet ended, `jobs` at a time.
    fn eta(&self, runs: usize, jobs: usize) -> Option<f64> {
        if self.durations.is_empty() {
            return None;
        }
        let mean = self.durations.iter().sum::<f64>() / self.durations.len() as f64;
        let left = runs - self.done - self.failed;
        Some(mean * left as f64 / jobs.min(left).max(1) as f64)
    }

    fn line(&self, runs: usize, jobs: usize) -> String {
        let eta = self
            .eta(runs, jobs)
            .map_or("ETA after the first run".to_string(), |s| format!("ETA {}", duration(s)));
        format!("{} done, {} running, {} failed of {runs}; {eta}", self.done, self.running, self.failed)
    }
}

impl SweepProgress {
    /// Progress over `runs` runs, `jobs` at a time: a bar when stderr is a terminal; the sweep
    /// stops on `signals`.
    pub fn new(runs: usize, jobs: usize, signals: StopSignals) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = ProgressBar::new(runs as u64);
            bar.set_style(
                ProgressStyle::with_template("{bar:30} {pos}/{len} runs  {msg}").expect("a valid template"),
            );
            bar.enable_steady_tick(Duration::from_secs(1));
            bar
        });
        Self { runs, jobs, counts: Mutex::new(Counts::default()), bar, signals }
    }

    fn counts(&self) -> std::sync::MutexGuard<'_, Counts> {
        self.counts.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn say(&self, what: &str, counts: &Counts) {
        let line = counts.line(self.runs, self.jobs);
        match &self.bar {
            Some(bar) => {
                bar.println(what);
                bar.set_message(line);
            }
            None => println!("{what} · {line}"),
        }
    }

    /// Takes the bar off the terminal.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

impl LaunchObserver for SweepProgress {
    fn started(&self, run: &PlannedRun) {
        let mut counts = self.counts();
        counts.running += 1;
        self.say(&format!("started {}", run.name), &counts);
    }

    fn ended(&self, run: &PlannedRun, seconds: f64, outcome: Result<(), &RunFailure>) {
        let mut counts = self.counts();
        counts.running -= 1;
        let what = match outcome {
            Ok(()) => {
                counts.done += 1;
                counts.durations.push(seconds);
                format!("finished {}", run.name)
            }
            Err(failure) if failure.interrupted => format!("interrupted {}: {}", run.name, failure.message()),
            Err(failure) => {
                counts.failed += 1;
                format!("FAILED {}: {}", run.name, failure.message())
            }
        };
        if let Some(bar) = &self.bar {
            bar.inc(1);
        }
        self.say(&what, &counts);
    }

    fn stop(&self) -> Option<i32> {
        self.signals.caught()
    }
}

/// Seconds as `42s`, `13m`, or `2.5h`.
pub(crate) fn duration(seconds: f64) -> String {
    match seconds {
        s if s < 90.0 => format!("{s:.0}s"),
        s if s < 5400.0 => format!("{:.0}m", s / 60.0),
        s => format!("{:.1}h", s / 3600.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_eta_is_the_mean_finished_run_over_the_runs_left_jobs_at_a_time() {
        let counts = Counts { done: 2, failed: 1, running: 2, durations: vec![100.0, 200.0] };
        // 7 runs left of 10, 2 at a time, 150 s each.
        assert_eq!(counts.eta(10, 2), Some(525.0));
        assert_eq!(counts.line(10, 2), "2 done, 2 running, 1 failed of 10; ETA 9m");
        assert_eq!(Counts::default().eta(10, 2), None);
        // One run left: it takes one run's time, whatever --jobs is.
        let last = Counts { done: 9, durations: vec![60.0], ..Counts::default() };
        assert_eq!(last.eta(10, 4), Some(60.0));
    }
}
