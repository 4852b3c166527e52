//! Observations and goal inputs stored as rows: every state's observation and every goal of a
//! world, every environment of a batch, every frame and episode of a replay memory. One type,
//! so that each holder reads and writes a row the same way whatever the input's form.

use serde::{Deserialize, Serialize};

use crate::env::InputRow;
use crate::spec::InputForm;

/// Observations or goal inputs, one row per entry: pixels for images, floats for vectors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum InputRows {
    Images(#[serde(with = "serde_bytes")] Vec<u8>),
    Vectors(Vec<f32>),
}

impl InputRows {
    /// `rows` rows of zeros in `form`.
    pub fn zeros(form: InputForm, rows: usize) -> Self {
        match form {
            InputForm::Image(shape) => InputRows::Images(vec![0; rows * shape.len()]),
            InputForm::Vector { dim } => InputRows::Vectors(vec![0.0; rows * dim]),
        }
    }

    /// No rows yet, room for `rows` of `form`.
    pub fn with_capacity(form: InputForm, rows: usize) -> Self {
        match form {
            InputForm::Image(_) => InputRows::Images(Vec::with_capacity(rows * form.len())),
            InputForm::Vector { .. } => InputRows::Vectors(Vec::with_capacity(rows * form.len())),
        }
    }

    /// The number of values (pixels or floats) over all rows.
    pub fn values(&self) -> usize {
        match self {
            InputRows::Images(pixels) => pixels.len(),
            InputRows::Vectors(values) => values.len(),
        }
    }

    /// Whether the rows are of `form`'s kind (images or vectors).
    pub fn matches(&self, form: &InputForm) -> bool {
        matches!(
            (self, form),
            (InputRows::Images(_), InputForm::Image(_)) | (InputRows::Vectors(_), InputForm::Vector { .. })
        )
    }

    /// Whether both hold the same kind of rows.
    pub fn same_kind(&self, other: &InputRows) -> bool {
        matches!(
            (self, other),
            (InputRows::Images(_), InputRows::Images(_)) | (InputRows::Vectors(_), InputRows::Vectors(_))
        )
    }

    /// Row `row`, of `len` values.
    pub fn row(&self, row: usize, len: usize) -> InputRow<'_> {
        match self {
            InputRows::Images(pixels) => InputRow::Image(&pixels[row * len..][..len]),
            InputRows::Vectors(values) => InputRow::Vector(&values[row * len..][..len]),
        }
    }

    /// Writes `input` at `row`, growing the rows by one when `row` is the next new one.
    ///
    /// # Panics
    /// If `input` is of the other kind, or `row` is past the next new row.
    pub fn put(&mut self, row: usize, input: InputRow<'_>) {
        match (self, input) {
            (InputRows::Images(rows), InputRow::Image(input)) => put_row(rows, row, input),
            (InputRows::Vectors(rows), InputRow::Vector(input)) => put_row(rows, row, input),
            _ => panic!("an input of another form than the rows'"),
        }
    }

    /// Appends the rows of `other`.
    ///
    /// # Panics
    /// If `other` holds the other kind of rows.
    pub fn extend(&mut self, other: &InputRows) {
        match (self, other) {
            (InputRows::Images(rows), InputRows::Images(more)) => rows.extend_from_slice(more),
            (InputRows::Vectors(rows), InputRows::Vectors(more)) => rows.extend_from_slice(more),
            _ => panic!("rows of another form than the rows'"),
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
