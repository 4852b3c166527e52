//! Sentence vectors and what made them: the part of pigoal-text that needs no model, so that
//! environments can load shipped embedding caches without building candle.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::model_files::{ALL_MINILM_L6_V2_SHA256, ModelFiles};
use crate::pooling::PoolingSettings;

/// What determines a text's vector besides the text: the weights and the pooling.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct EncoderIdentity {
    pub model_sha256: String,
    pub pooling: PoolingSettings,
}

impl EncoderIdentity {
    /// all-MiniLM-L6-v2 run as sentence-transformers runs it: the paper's goal encoder.
    pub fn all_minilm() -> Self {
        Self {
            model_sha256: ALL_MINILM_L6_V2_SHA256.to_string(),
            pooling: PoolingSettings::SENTENCE_TRANSFORMERS,
        }
    }

    /// The identity of an encoder of `files` and `pooling`, known without loading the model.
    pub fn of(files: &ModelFiles, pooling: PoolingSettings) -> Self {
        Self { model_sha256: files.weights_sha256().to_string(), pooling }
    }
}

impl fmt::Display for EncoderIdentity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "weights SHA-256 {}…, {}",
            &self.model_sha256[..12.min(self.model_sha256.len())],
            self.pooling
        )
    }
}

/// Sentence vectors, one row of `dim` floats per text, in the order of the texts.
#[derive(Clone, Debug, PartialEq)]
pub struct Embeddings {
    dim: usize,
    values: Vec<f32>,
}

impl Embeddings {
    /// Rows of `dim` floats laid end to end; `values.len()` must be a multiple of `dim`.
    pub fn from_rows(dim: usize, values: Vec<f32>) -> Self {
        assert!(dim > 0 && values.len().is_multiple_of(dim), "{} floats are not rows of {dim}", values.len());
        Self { dim, values }
    }

    pub fn dim(&self) -> usize {
        self.dim
    }

    pub fn len(&self) -> usize {
        self.values.len() / self.dim
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    pub fn row(&self, index: usize) -> &[f32] {
        &self.values[index * self.dim..(index + 1) * self.dim]
    }

    pub fn rows(&self) -> impl ExactSizeIterator<Item = &[f32]> {
        self.values.chunks_exact(self.dim)
    }

    /// All rows, row-major.
    pub fn as_slice(&self) -> &[f32] {
        &self.values
    }
}
