//! From token vectors to one sentence vector, as sentence-transformers does for
//! all-MiniLM-L6-v2 (its `modules.json`: `Transformer → Pooling(mean) → Normalize`).

use std::fmt;

use serde::{Deserialize, Serialize};

/// How texts are cut and their token vectors pooled. Part of an embedding's identity: a cache
/// made under other settings is stale.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct PoolingSettings {
    /// Tokens per text, `[CLS]` and `[SEP]` included; longer texts are cut at the right.
    /// sentence-transformers' `max_seq_length` (256), not tokenizer.json's 128.
    pub max_seq_length: usize,
    /// Scale each mean vector to unit L2 norm.
    pub normalize: bool,
}

impl PoolingSettings {
    /// all-MiniLM-L6-v2 as sentence-transformers runs it.
    pub const SENTENCE_TRANSFORMERS: Self = Self { max_seq_length: 256, normalize: true };
}

impl fmt::Display for PoolingSettings {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let norm = if self.normalize { ", L2-normalised" } else { "" };
        write!(f, "mean pooling{norm}, at most {} tokens", self.max_seq_length)
    }
}
