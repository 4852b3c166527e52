//! The SBERT vectors of goal texts, as the text-goal benchmarks' goal inputs (paper, V-A).
//!
//! The vectors of the built-in benchmarks' texts (every product name and the questions of
//! every preset's default layout) ship inside the crate (`data/goal-texts.safetensors`, made
//! with the real all-MiniLM-L6-v2 by `pigoal env embed-goals`), so the default runs need no
//! model. Other texts (another layout seed, a user's names or templates) are embedded with the
//! model when this crate is built with the feature `encoder` and the model is installed;
//! otherwise building the world stops with an error that says how to install it.

use std::path::Path;

#[cfg(not(feature = "encoder"))]
use pigoal_text::INSTALL_COMMAND;
use pigoal_text::{EmbeddingCache, EncoderIdentity};

use crate::error::ConfigError;

/// all-MiniLM-L6-v2's vector length.
pub const SBERT_DIM: usize = 384;
/// Where the shipped vectors live in the repository (for `pigoal env embed-goals`).
pub const SHIPPED_PATH: &str = "crates/envs/data/goal-texts.safetensors";
static SHIPPED: &[u8] = include_bytes!("../data/goal-texts.safetensors");

/// The shipped embedding cache.
pub fn shipped() -> Result<EmbeddingCache, ConfigError> {
    let cache = EmbeddingCache::from_bytes(SHIPPED, Path::new(SHIPPED_PATH))
        .and_then(|cache| {
            if cache.identity() == &EncoderIdentity::all_minilm() || cache.texts().is_empty() {
                Ok(cache)
            } else {
                Err(pigoal_text::TextError::StaleCache {
                    path: SHIPPED_PATH.into(),
                    cached: cache.identity().to_string(),
                    current: EncoderIdentity::all_minilm().to_string(),
                })
            }
        })
        .map_err(|error| unusable("the shipped goal vectors cannot be used", error))?;
    Ok(cache)
}

/// The vectors of `texts`, row after row: shipped where they are, else computed.
pub fn embed(texts: &[String]) -> Result<Vec<f32>, ConfigError> {
    let cache = shipped()?;
    let missing: Vec<&String> = texts.iter().filter(|t| cache.vector(t).is_none()).collect();
    if missing.is_empty() {
        let vectors = cache
            .vectors_of(texts)
            .map_err(|error| unusable("the shipped goal vectors cannot be used", error))?;
        return Ok(vectors.as_slice().to_vec());
    }
    compute(texts, &missing)
}

#[cfg(feature = "encoder")]
fn compute(texts: &[String], missing: &[&String]) -> Result<Vec<f32>, ConfigError> {
    use pigoal_text::{ModelFiles, PoolingSettings, SentenceEncoder};
    let failed = |error: pigoal_text::TextError| {
        let reason = format!(
            "{} goal texts have no shipped vector (e.g. {:?}), so they need the SBERT model",
            missing.len(),
            missing[0]
        );
        unusable(reason, error)
    };
    let files = ModelFiles::locate_all_minilm(None).map_err(failed)?;
    let encoder = SentenceEncoder::load(&files, PoolingSettings::SENTENCE_TRANSFORMERS).map_err(failed)?;
    Ok(encoder.embed(texts, 64, |_| {}).map_err(failed)?.as_slice().to_vec())
}

#[cfg(not(feature = "encoder"))]
fn compute(_texts: &[String], missing: &[&String]) -> Result<Vec<f32>, ConfigError> {
    let reason = format!(
        "{} goal texts have no shipped vector (e.g. {:?}) and pigoal-envs was built without its feature \
         `encoder`; build with it (the pigoal binary does) and install the model with `{INSTALL_COMMAND}`",
        missing.len(),
        missing[0]
    );
    Err(ConfigError::GoalVectors { reason, cause: None })
}

fn unusable(reason: impl Into<String>, error: pigoal_text::TextError) -> ConfigError {
    ConfigError::GoalVectors { reason: reason.into(), cause: Some(crate::Cause::new(error)) }
}
