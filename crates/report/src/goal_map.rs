//! The learned goal representations in two dimensions (the paper's Fig. 4): each goal's mean
//! μ_φ(g) as a filled circle and a few samples of its Gaussian as faded circles, projected on
//! the two principal axes of the means, coloured by groups of goals whose goal states are
//! close in the environment.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::plots::{DrawResult, colour, register_font};

/// One goal's representation.
#[derive(Clone, Debug)]
pub struct GoalPoint {
    pub label: String,
    /// Goals of one group have goal states close to each other.
    pub group: usize,
    pub mean: Vec<f32>,
    pub samples: Vec<Vec<f32>>,
}

/// The mean of the rows and the `k` leading principal axes (unit vectors, by power iteration
/// with deflation on the covariance; each axis's largest component is positive, so the
/// projection is a function of the data alone).
pub fn principal_axes(rows: &[Vec<f64>], k: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
    let (n, d) = (rows.len(), rows.first().map_or(0, Vec::len));
    let mean: Vec<f64> = (0..d).map(|j| rows.iter().map(|r| r[j]).sum::<f64>() / n.max(1) as f64).collect();
    let mut covariance = vec![vec![0.0; d]; d];
    for row in rows {
        for i in 0..d {
            for j in 0..d {
                covariance[i][j] += (row[i] - mean[i]) * (row[j] - mean[j]) / (n.max(2) - 1) as f64;
            }
        }
    }
    let mut axes = Vec::new();
    for _ in 0..k.min(d) {
        let mut v: Vec<f64> = (0..d).map(|i| 1.0 + i as f64 / d as f64).collect();
        let mut eigenvalue = 0.0;
        for _ in 0..1_000 {
            let w: Vec<f64> =
                covariance.iter().map(|row| row.iter().zip(&v).map(|(a, b)| a * b).sum()).collect();
            let norm = w.iter().map(|x| x * x).sum::<f64>().sqrt();
            if norm < 1e-300 {
                break;
            }
            let next: Vec<f64> = w.iter().map(|x| x / norm).collect();
            let change: f64 = next.iter().zip(&v).map(|(a, b)| (a - b).abs()).sum();
            v = next;
            eigenvalue = norm;
            if change < 1e-12 {
                break;
            }
        }
        let largest = v.iter().copied().fold(0.0f64, |m, x| if x.abs() > m.abs() { x } else { m });
        if largest < 0.0 {
            v.iter_mut().for_each(|x| *x = -*x);
        }
        for i in 0..d {
            for j in 0..d {
                covariance[i][j] -= eigenvalue * v[i] * v[j];
            }
        }
        axes.push(v);
    }
    (mean, axes)
}

/// Groups goals into at most `k` groups of close goal states: `k` centres picked by farthest
/// point traversal of `distances` (goal 0 first), each goal joining its nearest centre.
pub fn group_by_distance(distances: &[Vec<u32>], k: usize) -> Vec<usize> {
    let n = distances.len();
    if n == 0 {
        return Vec::new();
    }
    let mut centres = vec![0];
    while centres.len() < k.min(n) {
        let farthest = (0..n).filter(|g| !centres.contains(g)).max_by_key(|&g| {
            (centres.iter().map(|&c| distances[g][c]).min().unwrap_or(0), std::cmp::Reverse(g))
        });
        match farthest {
            Some(g) => centres.push(g),
            None => break,
        }
    }
    (0..n)
        .map(|g| (0..centres.len()).min_by_key(|&i| (distances[g][centres[i]], i)).expect("a centre"))
        .collect()
}

/// How well the goals' means fall into their groups: the mean silhouette over the goals, in
/// the full representation space (Euclidean). A goal's silhouette is (b − a) / max(a, b), with a
/// its mean distance to the others of its group and b the least mean distance to another group;
/// 0 for a goal alone in its group. Near 1: tight groups far apart, as Fig. 4 claims for
/// PI-Goal; near 0: the groups overlap. Scale-free, so methods whose codes differ in scale
/// compare. `None` with fewer than two groups.
pub fn silhouette(goals: &[GoalPoint]) -> Option<f64> {
    let present: std::collections::BTreeSet<usize> = goals.iter().map(|g| g.group).collect();
    if present.len() < 2 {
        return None;
    }
    let groups = present.last()? + 1;
    let distance = |a: &GoalPoint, b: &GoalPoint| {
        a.mean.iter().zip(&b.mean).map(|(x, y)| (*x as f64 - *y as f64).powi(2)).sum::<f64>().sqrt()
    };
    let scores = goals.iter().enumerate().map(|(i, goal)| {
        let mut sums = vec![(0.0, 0usize); groups];
        for other in goals.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, g)| g) {
            sums[other.group].0 += distance(goal, other);
            sums[other.group].1 += 1;
        }
        let (own_sum, own_count) = sums[goal.group];
        if own_count == 0 {
            return 0.0;
        }
        let a = own_sum / own_count as f64;
        let b = (0..groups)
            .filter(|&k| k != goal.group && sums[k].1 > 0)
            .map(|k| sums[k].0 / sums[k].1 as f64)
            .fold(f64::INFINITY, f64::min);
        if a.max(b) == 0.0 { 0.0 } else { (b - a) / a.max(b) }
    });
    Some(scores.sum::<f64>() / goals.len() as f64)
}

/// Draws the goal map into `STEM.png` and `STEM.svg`.
pub fn goal_map(stem: &Path, title: &str, goals: &[GoalPoint]) -> std::io::Result<(PathBuf, PathBuf)> {
    let rows: Vec<Vec<f64>> = goals.iter().map(|g| g.mean.iter().map(|&x| x as f64).collect()).collect();
    let (mean, axes) = principal_axes(&rows, 2);
    let project = |z: &[f32]| -> (f64, f64) {
        let along = |axis: Option<&Vec<f64>>| {
            axis.map_or(0.0, |a| z.iter().zip(&mean).zip(a).map(|((&x, m), a)| (x as f64 - m) * a).sum())
        };
        (along(axes.first()), along(axes.get(1)))
    };
    let projected: Vec<Projected> =
        goals.iter().map(|g| (project(&g.mean), g.samples.iter().map(|s| project(s)).collect())).collect();
    crate::plots::png_and_svg!(stem, (760, 640), |root: &DrawingArea<_, Shift>| draw(
        root, title, goals, &projected
    ))
}

/// A goal's mean and samples on the two principal axes.
type Projected = ((f64, f64), Vec<(f64, f64)>);

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    goals: &[GoalPoint],
    projected: &[Projected],
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let all = projected.iter().flat_map(|(m, s)| std::iter::once(*m).chain(s.iter().copied()));
    let (mut lo, mut hi) = ((f64::MAX, f64::MAX), (f64::MIN, f64::MIN));
    for (x, y) in all {
        lo = (lo.0.min(x), lo.1.min(y));
        hi = (hi.0.max(x), hi.1.max(y));
    }
    let pad = |a: f64, b: f64| ((b - a).abs() * 0.08).max(1e-3);
    let (px, py) = (pad(lo.0, hi.0), pad(lo.1, hi.1));
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(lo.0 - px..hi.0 + px, lo.1 - py..hi.1 + py)?;
    chart
        .configure_mesh()
        .x_desc("principal component 1")
        .y_desc("principal component 2")
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 15))
        .light_line_style(RGBColor(238, 238, 238))
        .draw()?;
    for (goal, (_, samples)) in goals.iter().zip(projected) {
        let c = colour(goal.group);
        chart.draw_series(samples.iter().map(|&p| Circle::new(p, 4, c.mix(0.25).filled())))?;
    }
    for (goal, (mean, _)) in goals.iter().zip(projected) {
        let c = colour(goal.group);
        chart
            .draw_series([Circle::new(*mean, 7, c.filled()), Circle::new(*mean, 7, BLACK.stroke_width(1))])?;
        if goals.len() <= 24 {
            let label = EmptyElement::at(*mean) + Text::new(goal.label.clone(), (9, -14), ("sans-serif", 12));
            chart.draw_series(std::iter::once(label))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_axis_is_the_direction_of_largest_spread() {
        let rows: Vec<Vec<f64>> = (0..20).map(|i| vec![i as f64, 0.1 * ((i * 7) % 5) as f64, 3.0]).collect();
        let (mean, axes) = principal_axes(&rows, 2);
        assert!((mean[0] - 9.5).abs() < 1e-12 && (mean[2] - 3.0).abs() < 1e-12);
        assert!((axes[0][0] - 1.0).abs() < 1e-3, "{:?}", axes[0]);
        assert!(axes[1][1].abs() > 0.99, "{:?}", axes[1]);
    }

    #[test]
    fn goals_with_close_goal_states_share_a_group() {
        // Goals 0, 1 close; 2, 3 close; the pairs far apart.
        let d = vec![vec![0, 1, 9, 9], vec![1, 0, 9, 8], vec![9, 9, 0, 1], vec![9, 8, 1, 0]];
        assert_eq!(group_by_distance(&d, 2), [0, 0, 1, 1]);
        assert_eq!(group_by_distance(&d, 8), [0, 2, 1, 3]);
    }

    fn point(group: usize, mean: &[f32]) -> GoalPoint {
        GoalPoint { label: String::new(), group, mean: mean.to_vec(), samples: Vec::new() }
    }

    #[test]
    fn the_silhouette_is_high_for_separate_groups_and_low_for_mixed_ones() {
        let separate =
            [point(0, &[0.0, 0.0]), point(0, &[0.0, 1.0]), point(1, &[10.0, 0.0]), point(1, &[10.0, 1.0])];
        // Goal 0: a = 1, b = (10 + √101) / 2 ≈ 10.02; every goal alike.
        let expected = 1.0 - 1.0 / ((10.0 + 101f64.sqrt()) / 2.0);
        assert!((silhouette(&separate).unwrap() - expected).abs() < 1e-12);
        // The same points with groups across the gap: own group far (a = √101), the other near (b = 5.5).
        let mixed =
            [point(0, &[0.0, 0.0]), point(1, &[0.0, 1.0]), point(1, &[10.0, 0.0]), point(0, &[10.0, 1.0])];
        assert!((silhouette(&mixed).unwrap() - (5.5 / 101f64.sqrt() - 1.0)).abs() < 1e-12);
        // Scaling every code leaves it as it is; one group has none.
        let scaled: Vec<GoalPoint> = separate
            .iter()
            .map(|g| point(g.group, &g.mean.iter().map(|x| 7.0 * x).collect::<Vec<_>>()))
            .collect();
        assert!((silhouette(&scaled).unwrap() - expected).abs() < 1e-9);
        assert_eq!(silhouette(&separate[..2]), None);
    }
}
