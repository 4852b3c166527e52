//! Goal inputs stored as rows: every goal of a world, every environment of a batch, every
//! episode of a replay memory. One type, so that each holder reads and writes a row the same
//! way whatever the goal form.

use serde::{Deserialize, Serialize};

use crate::env::GoalInput;
use crate::spec::GoalForm;

/// Goal inputs, one row per entry: pixels for image goals, floats for vector goals.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum GoalRows {
    Images(#[serde(with = "serde_bytes")] Vec<u8>),
    Vectors(Vec<f32>),
}

impl GoalRows {
    /// `rows` rows of zeros in `form`.
    pub fn zeros(form: GoalForm, rows: usize) -> Self {
        match form {
            GoalForm::Image(shape) => GoalRows::Images(vec![0; rows * shape.len()]),
            GoalForm::Vector { dim } => GoalRows::Vectors(vec![0.0; rows * dim]),
        }
    }

    /// No rows yet, room for `rows` of `form`.
    pub fn with_capacity(form: GoalForm, rows: usize) -> Self {
        match form {
            GoalForm::Image(_) => GoalRows::Images(Vec::with_capacity(rows * form.len())),
            GoalForm::Vector { .. } => GoalRows::Vectors(Vec::with_capacity(rows * form.len())),
        }
    }

    /// The number of values (pixels or floats) over all rows.
    pub fn values(&self) -> usize {
        match self {
            GoalRows::Images(pixels) => pixels.len(),
            GoalRows::Vectors(values) => values.len(),
        }
    }

    /// Whether the rows are of `form`'s kind (images or vectors).
    pub fn matches(&self, form: &GoalForm) -> bool {
        matches!(
            (self, form),
            (GoalRows::Images(_), GoalForm::Image(_)) | (GoalRows::Vectors(_), GoalForm::Vector { .. })
        )
    }

    /// Whether both hold the same kind of rows.
    pub fn same_kind(&self, other: &GoalRows) -> bool {
        matches!(
            (self, other),
            (GoalRows::Images(_), GoalRows::Images(_)) | (GoalRows::Vectors(_), GoalRows::Vectors(_))
        )
    }

    /// Row `row`, of `len` values.
    pub fn row(&self, row: usize, len: usize) -> GoalInput<'_> {
        match self {
            GoalRows::Images(pixels) => GoalInput::Image(&pixels[row * len..][..len]),
            GoalRows::Vectors(values) => GoalInput::Vector(&values[row * len..][..len]),
        }
    }

    /// Writes `goal` at `row`, growing the rows by one when `row` is the next new one.
    ///
    /// # Panics
    /// If `goal` is of the other kind, or `row` is past the next new row.
    pub fn put(&mut self, row: usize, goal: GoalInput<'_>) {
        match (self, goal) {
            (GoalRows::Images(rows), GoalInput::Image(goal)) => put_row(rows, row, goal),
            (GoalRows::Vectors(rows), GoalInput::Vector(goal)) => put_row(rows, row, goal),
            _ => panic!("a goal input of another form than the rows'"),
        }
    }
}

/// Writes `value` as row `row` of the flat row-major `rows`, growing them by one row when `row`
/// is the next new one.
pub fn put_row<T: Copy>(rows: &mut Vec<T>, row: usize, value: &[T]) {
    let len = value.len();
    if rows.len() == row * len {
        rows.extend_from_slice(value);
    } else {
        rows[row * len..][..len].copy_from_slice(value);
    }
}
