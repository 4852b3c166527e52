//! The statistics of a comparison over seeds, as the paper's Table I and rliable report them:
//! mean ± standard deviation per method and task, and the interquartile mean (IQM) with a
//! stratified-bootstrap confidence interval (Agarwal et al., "Deep RL at the Edge of the
//! Statistical Precipice", 2021).
//!
//! Scores come as one row per task, each holding one score per run (seed). The IQM is the
//! mean of the middle half of all scores pooled (`scipy.stats.trim_mean(x, 0.25)`); the
//! bootstrap resamples runs with replacement within each task, so every task keeps its weight,
//! and the interval is the percentiles of the resampled IQMs (`numpy.percentile`, linear).
//!
//! The probability of improvement P(X > Y) is rliable's too: per task, the Mann–Whitney
//! statistic over every pair of an X run and a Y run (a tie counts one half) divided by the
//! number of pairs, averaged over tasks; its bootstrap resamples X's and Y's runs independently
//! within each task.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Mean and sample standard deviation (n − 1 in the denominator; 0 for a single value).
pub fn mean_and_std(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    if values.len() < 2 {
        return (mean, 0.0);
    }
    let variance = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, variance.sqrt())
}

/// The mean of `values` after cutting ⌊n/4⌋ of the smallest and of the largest.
pub fn interquartile_mean(values: &[f64]) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let cut = sorted.len() / 4;
    let middle = &sorted[cut..sorted.len() - cut];
    middle.iter().sum::<f64>() / middle.len() as f64
}

/// The IQM of every run of every task pooled.
pub fn pooled_iqm(tasks: &[Vec<f64>]) -> f64 {
    interquartile_mean(&tasks.concat())
}

/// A confidence interval from percentiles of bootstrap replicates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    pub low: f64,
    pub high: f64,
}

/// The `confidence` (e.g. 0.95) interval of the pooled IQM by `replicates` stratified
/// bootstrap replicates drawn from `seed`.
pub fn stratified_bootstrap_iqm(
    tasks: &[Vec<f64>],
    replicates: usize,
    confidence: f64,
    seed: u64,
) -> Interval {
    assert!(tasks.iter().all(|runs| !runs.is_empty()), "every task needs at least one run");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut sample = Vec::with_capacity(tasks.iter().map(Vec::len).sum());
    let statistics: Vec<f64> = (0..replicates)
        .map(|_| {
            sample.clear();
            for runs in tasks {
                sample.extend((0..runs.len()).map(|_| runs[rng.random_range(0..runs.len())]));
            }
            interquartile_mean(&sample)
        })
        .collect();
    central_interval(statistics, confidence)
}

/// P(X > Y) on one task: the share of pairs (x, y) with x > y, a tie counting one half.
pub fn probability_of_improvement(x: &[f64], y: &[f64]) -> f64 {
    let wins: f64 = x
        .iter()
        .flat_map(|a| {
            y.iter().map(move |b| match a.total_cmp(b) {
                std::cmp::Ordering::Greater => 1.0,
                std::cmp::Ordering::Equal => 0.5,
                std::cmp::Ordering::Less => 0.0,
            })
        })
        .sum();
    wins / (x.len() * y.len()) as f64
}

/// One task's runs of the two methods compared: (X's scores, Y's scores).
pub type TaskPair = (Vec<f64>, Vec<f64>);

/// P(X > Y) averaged over tasks.
pub fn average_probability_of_improvement(tasks: &[TaskPair]) -> f64 {
    tasks.iter().map(|(x, y)| probability_of_improvement(x, y)).sum::<f64>() / tasks.len() as f64
}

/// The `confidence` interval of [`average_probability_of_improvement`] by `replicates`
/// stratified bootstrap replicates drawn from `seed`: X's and Y's runs are resampled with
/// replacement, independently, within each task.
pub fn stratified_bootstrap_improvement(
    tasks: &[TaskPair],
    replicates: usize,
    confidence: f64,
    seed: u64,
) -> Interval {
    assert!(tasks.iter().all(|(x, y)| !x.is_empty() && !y.is_empty()), "every task needs runs of both");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut resample = |runs: &[f64]| -> Vec<f64> {
        (0..runs.len()).map(|_| runs[rng.random_range(0..runs.len())]).collect()
    };
    let statistics: Vec<f64> = (0..replicates)
        .map(|_| {
            let resampled: Vec<TaskPair> = tasks.iter().map(|(x, y)| (resample(x), resample(y))).collect();
            average_probability_of_improvement(&resampled)
        })
        .collect();
    central_interval(statistics, confidence)
}

/// The central `confidence` interval of bootstrap replicates: their percentiles at each tail.
fn central_interval(mut statistics: Vec<f64>, confidence: f64) -> Interval {
    statistics.sort_by(f64::total_cmp);
    let tail = (1.0 - confidence) / 2.0;
    Interval { low: percentile(&statistics, tail), high: percentile(&statistics, 1.0 - tail) }
}

/// The `q`-quantile (0..=1) of sorted `values`, interpolating linearly between ranks.
fn percentile(sorted: &[f64], q: f64) -> f64 {
    let rank = q * (sorted.len() - 1) as f64;
    let (below, above) = (rank.floor() as usize, rank.ceil() as usize);
    sorted[below] + (sorted[above] - sorted[below]) * (rank - below as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_sample_standard_deviation_by_hand() {
        // Mean 5; squared deviations 9, 1, 1, 9 sum to 20; 20 / 3 under the root.
        let (mean, std) = mean_and_std(&[2.0, 4.0, 6.0, 8.0]);
        assert_eq!(mean, 5.0);
        assert!((std - (20.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(mean_and_std(&[0.7]), (0.7, 0.0));
    }

    #[test]
    fn interquartile_mean_cuts_a_quarter_at_each_end() {
        // n = 8: cut 2 at each end, mean of 3, 4, 5, 6.
        assert_eq!(interquartile_mean(&[8.0, 1.0, 7.0, 2.0, 6.0, 3.0, 5.0, 4.0]), 4.5);
        // n = 10: ⌊2.5⌋ = 2 at each end, as scipy.stats.trim_mean(x, 0.25).
        let ten = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 100.0];
        assert!((interquartile_mean(&ten) - 0.45).abs() < 1e-12);
        // n = 3: nothing is cut.
        assert!((interquartile_mean(&[1.0, 2.0, 6.0]) - 3.0).abs() < 1e-12);
        assert_eq!(pooled_iqm(&[vec![1.0, 2.0], vec![3.0, 4.0]]), 2.5);
    }

    #[test]
    fn probability_of_improvement_counts_pairs_and_ties_by_half() {
        // Pairs of [3, 1] against [2, 1]: 3>2, 3>1, 1<2, 1=1 → (1 + 1 + 0 + 0.5) / 4.
        assert_eq!(probability_of_improvement(&[3.0, 1.0], &[2.0, 1.0]), 0.625);
        assert_eq!(probability_of_improvement(&[0.5], &[0.5]), 0.5);
        let tasks = [(vec![1.0], vec![0.0]), (vec![0.0, 0.0], vec![1.0])];
        assert_eq!(average_probability_of_improvement(&tasks), 0.5);
        // Separated samples: every replicate is 1, so is the interval.
        let separated = [(vec![0.8, 0.9, 0.7], vec![0.1, 0.2, 0.3])];
        let interval = stratified_bootstrap_improvement(&separated, 2_000, 0.95, 7);
        assert_eq!((interval.low, interval.high), (1.0, 1.0));
        // Two identical samples: the interval straddles one half.
        let same = [(vec![0.1, 0.5, 0.9, 0.3], vec![0.1, 0.5, 0.9, 0.3])];
        let interval = stratified_bootstrap_improvement(&same, 2_000, 0.95, 7);
        assert!(interval.low < 0.5 && interval.high > 0.5, "{interval:?}");
    }

    #[test]
    fn percentiles_interpolate_linearly_as_numpy_does() {
        let sorted = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(percentile(&sorted, 0.0), 1.0);
        assert_eq!(percentile(&sorted, 0.5), 3.0);
        assert!((percentile(&sorted, 0.1) - 1.4).abs() < 1e-12); // numpy.percentile(x, 10)
        assert!((percentile(&sorted, 0.975) - 4.9).abs() < 1e-12);
    }

    #[test]
    fn bootstrap_intervals_by_hand() {
        // Constant tasks: every replicate is the same, so the interval is a point.
        let constant = stratified_bootstrap_iqm(&[vec![0.5; 4], vec![0.5; 4]], 1000, 0.95, 0);
        assert_eq!(constant, Interval { low: 0.5, high: 0.5 });
        // Runs {0, 1}: a replicate's IQM (nothing is cut from two) is 0, 1/2 or 1 with
        // probabilities 1/4, 1/2, 1/4, so the 95 % interval spans [0, 1].
        let coin = stratified_bootstrap_iqm(&[vec![0.0, 1.0]], 20_000, 0.95, 0);
        assert_eq!(coin, Interval { low: 0.0, high: 1.0 });
        // At 40 % confidence the interval is the 30th and 70th percentiles: both 1/2.
        let narrow = stratified_bootstrap_iqm(&[vec![0.0, 1.0]], 20_000, 0.4, 0);
        assert_eq!(narrow, Interval { low: 0.5, high: 0.5 });
    }

    #[test]
    fn the_bootstrap_keeps_each_task_s_runs_within_the_task() {
        // Task A always scores 0 and task B always 1, with 2 runs each: a stratified replicate
        // always holds two 0s and two 1s (IQM 1/2); pooled resampling would not.
        let interval = stratified_bootstrap_iqm(&[vec![0.0, 0.0], vec![1.0, 1.0]], 5_000, 0.99, 3);
        assert_eq!(interval, Interval { low: 0.5, high: 0.5 });
        // The same seed gives the same interval.
        let tasks = [vec![0.1, 0.5, 0.9], vec![0.2, 0.4, 0.3]];
        assert_eq!(
            stratified_bootstrap_iqm(&tasks, 2_000, 0.95, 9),
            stratified_bootstrap_iqm(&tasks, 2_000, 0.95, 9)
        );
    }
}
