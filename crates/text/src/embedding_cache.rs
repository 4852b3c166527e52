//! Texts with their sentence vectors in one safetensors file, the form in which the text-goal
//! environments load goal inputs and `pigoal embed` writes its output.
//!
//! Besides the `embeddings` tensor (f32, [texts, dim]) the file's metadata holds the texts
//! (a JSON list, in row order), the weights' SHA-256 and the pooling settings, so that a cache
//! made by other weights or other pooling is detected ([`EmbeddingCache::load_made_by`])
//! rather than silently giving other goal vectors.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use safetensors::{Dtype, SafeTensors, tensor::TensorView};

use crate::embeddings::{Embeddings, EncoderIdentity};
use crate::error::TextError;
use crate::pooling::PoolingSettings;

/// The value of the `format` metadata key.
pub const CACHE_FORMAT: &str = "pigoal-embeddings/1";
const TENSOR: &str = "embeddings";

/// Texts, their vectors, and what made the vectors.
#[derive(Clone, Debug, PartialEq)]
pub struct EmbeddingCache {
    texts: Vec<String>,
    embeddings: Embeddings,
    identity: EncoderIdentity,
}

impl EmbeddingCache {
    /// A cache of `texts` whose vectors are the rows of `embeddings`, in order.
    pub fn new(texts: Vec<String>, embeddings: Embeddings, identity: EncoderIdentity) -> Self {
        assert_eq!(texts.len(), embeddings.len(), "one vector per text");
        Self { texts, embeddings, identity }
    }

    pub fn texts(&self) -> &[String] {
        &self.texts
    }

    pub fn embeddings(&self) -> &Embeddings {
        &self.embeddings
    }

    pub fn identity(&self) -> &EncoderIdentity {
        &self.identity
    }

    /// The vector of `text`, if the cache holds it.
    pub fn vector(&self, text: &str) -> Option<&[f32]> {
        self.texts.iter().position(|cached| cached == text).map(|row| self.embeddings.row(row))
    }

    /// Writes the cache to `path` through a temporary file beside it, so an existing file is
    /// replaced whole or not at all.
    pub fn save(&self, path: &Path) -> Result<(), TextError> {
        let unwritable = |source: Box<dyn std::error::Error + Send + Sync>| TextError::Unwritable {
            path: path.to_path_buf(),
            source,
        };
        let bytes: Vec<u8> =
            self.embeddings.as_slice().iter().flat_map(|value| value.to_le_bytes()).collect();
        let shape = vec![self.embeddings.len(), self.embeddings.dim()];
        let view = TensorView::new(Dtype::F32, shape, &bytes).map_err(|error| unwritable(error.into()))?;
        let metadata = HashMap::from([
            ("format".to_string(), CACHE_FORMAT.to_string()),
            ("texts".to_string(), json(&self.texts)),
            ("model_sha256".to_string(), self.identity.model_sha256.clone()),
            ("pooling".to_string(), json(&self.identity.pooling)),
        ]);
        let serialized = safetensors::serialize([(TENSOR, view)], Some(metadata))
            .map_err(|error| unwritable(error.into()))?;
        let partial = partial_path(path);
        std::fs::write(&partial, serialized).map_err(|error| unwritable(error.into()))?;
        std::fs::rename(&partial, path).map_err(|error| {
            let _ = std::fs::remove_file(&partial);
            unwritable(error.into())
        })
    }

    /// Reads a cache written by [`Self::save`] (or `pigoal embed --out FILE.safetensors`).
    pub fn load(path: &Path) -> Result<Self, TextError> {
        let bytes = std::fs::read(path)
            .map_err(|source| TextError::Unreadable { path: path.to_path_buf(), source })?;
        Self::from_bytes(&bytes, path)
    }

    /// Reads a cache from the bytes of a file; `path` names it in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, TextError> {
        let bad = |reason: String| TextError::BadCache { path: path.to_path_buf(), reason, cause: None };
        let failed = |reason: &str, cause: Box<dyn std::error::Error + Send + Sync>| TextError::BadCache {
            path: path.to_path_buf(),
            reason: reason.into(),
            cause: Some(cause),
        };
        let (_, header) = SafeTensors::read_metadata(bytes)
            .map_err(|error| failed("not a safetensors file", error.into()))?;
        let metadata = header.metadata().clone().unwrap_or_default();
        let field = |key: &str| metadata.get(key).ok_or_else(|| bad(format!("no `{key}` in its metadata")));
        if field("format")? != CACHE_FORMAT {
            return Err(bad(format!("format {:?}, expected {CACHE_FORMAT:?}", field("format")?)));
        }
        let texts: Vec<String> = serde_json::from_str(field("texts")?)
            .map_err(|error| failed("its `texts` do not read", error.into()))?;
        let pooling: PoolingSettings = serde_json::from_str(field("pooling")?)
            .map_err(|error| failed("its `pooling` does not read", error.into()))?;
        let identity = EncoderIdentity { model_sha256: field("model_sha256")?.clone(), pooling };
        let tensors = SafeTensors::deserialize(bytes)
            .map_err(|error| failed("not a safetensors file", error.into()))?;
        let tensor = tensors.tensor(TENSOR).map_err(|_| bad(format!("no tensor `{TENSOR}`")))?;
        let (rows, dim) = match (tensor.dtype(), tensor.shape()) {
            (Dtype::F32, &[rows, dim]) if rows == texts.len() && dim > 0 => (rows, dim),
            (dtype, shape) => {
                return Err(bad(format!(
                    "`{TENSOR}` is {dtype:?} {shape:?}, expected F32 [{}, dim]",
                    texts.len()
                )));
            }
        };
        let values: Vec<f32> =
            tensor.data().chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
        debug_assert_eq!(values.len(), rows * dim);
        Ok(Self { texts, embeddings: Embeddings::from_rows(dim, values), identity })
    }

    /// Loads the cache at `path` and checks that `current` made it.
    pub fn load_made_by(path: &Path, current: &EncoderIdentity) -> Result<Self, TextError> {
        let cache = Self::load(path)?;
        cache.check_identity(path, current)?;
        Ok(cache)
    }

    /// Fails with [`TextError::StaleCache`] unless the cache's vectors came from `current`.
    fn check_identity(&self, path: &Path, current: &EncoderIdentity) -> Result<(), TextError> {
        if &self.identity == current {
            return Ok(());
        }
        Err(TextError::StaleCache {
            path: path.to_path_buf(),
            cached: self.identity.to_string(),
            current: current.to_string(),
        })
    }

    /// The vectors of `texts`, in their order; every text must be in the cache.
    pub fn vectors_of<S: AsRef<str>>(&self, texts: &[S]) -> Result<Embeddings, TextError> {
        let mut values = Vec::with_capacity(texts.len() * self.embeddings.dim());
        for text in texts {
            let text = text.as_ref();
            let vector = self.vector(text).ok_or_else(|| TextError::TextNotCached {
                text: text.to_string(),
                count: self.texts.len(),
            })?;
            values.extend_from_slice(vector);
        }
        Ok(Embeddings::from_rows(self.embeddings.dim(), values))
    }
}

fn json<T: serde::Serialize>(value: &T) -> String {
    serde_json::to_string(value).expect("texts and settings serialise to JSON")
}

fn partial_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".partial");
    path.with_file_name(name)
}
