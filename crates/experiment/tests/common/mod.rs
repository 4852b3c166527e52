//! What the training tests share: an observer that reports nothing, for tests that evaluate
//! once, at the end.

use pigoal_envs::{GoalPool, World};
use pigoal_experiment::{Evaluation, MetricsRow, Observer, Training};

pub struct Quiet;

impl Observer for Quiet {
    fn row(&mut self, _: usize, _: &MetricsRow, _: &[(GoalPool, Evaluation)]) -> std::io::Result<()> {
        Ok(())
    }
    fn checkpoint<W: World>(&mut self, _: usize, _: &Training<W>) -> std::io::Result<()> {
        Ok(())
    }
}
