//! Finding the model, refusing the wrong one, and the embedding cache's round trip and
//! staleness checks; all on the tiny fixture, no real model needed.

use std::path::{Path, PathBuf};

use pigoal_text::{
    CACHE_FORMAT, EmbeddingCache, EncoderIdentity, INSTALL_COMMAND, ModelFiles, ModelSource, PoolingSettings,
    SentenceEncoder, TextError,
};

fn tiny_model() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/tiny-bert")
}

fn tiny_cache() -> EmbeddingCache {
    let files = ModelFiles::locate(Some(&tiny_model())).unwrap();
    let encoder = SentenceEncoder::load(&files, PoolingSettings::SENTENCE_TRANSFORMERS).unwrap();
    let texts = vec!["coca cola glass bottle".to_string(), "tapatio hot sauce".to_string(), String::new()];
    let embeddings = encoder.embed(&texts, 64, |_| {}).unwrap();
    EmbeddingCache::new(texts, embeddings, encoder.identity().clone())
}

#[test]
fn other_weights_are_refused_with_the_install_command() {
    let error = ModelFiles::locate_all_minilm(Some(&tiny_model())).unwrap_err();
    assert!(matches!(error, TextError::WrongWeights { .. }), "{error}");
    let message = error.to_string();
    assert!(message.contains("model.safetensors has SHA-256"), "{message}");
    assert!(message.contains(INSTALL_COMMAND), "{message}");
    let files = ModelFiles::locate(Some(&tiny_model())).unwrap();
    assert_eq!(files.source(), &ModelSource::Explicit);
    assert_eq!(files.weights_sha256().len(), 64);
}

#[test]
fn a_folder_without_the_model_files_names_the_missing_one() {
    let empty = tempfile::tempdir().unwrap();
    let error = ModelFiles::locate_all_minilm(Some(empty.path())).unwrap_err();
    let message = error.to_string();
    assert!(message.contains("has no config.json"), "{message}");
    assert!(message.contains(INSTALL_COMMAND), "{message}");
}

#[test]
fn a_cache_round_trips_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("goals.safetensors");
    let cache = tiny_cache();
    cache.save(&path).unwrap();
    let loaded = EmbeddingCache::load_made_by(&path, cache.identity()).unwrap();
    assert_eq!(loaded, cache);
    assert_eq!(loaded.vector("tapatio hot sauce"), Some(cache.embeddings().row(1)));
    let picked = loaded.vectors_of(&["", "coca cola glass bottle"]).unwrap();
    assert_eq!(picked.row(0), cache.embeddings().row(2));
    assert_eq!(picked.row(1), cache.embeddings().row(0));
    assert!(!dir.path().join("goals.safetensors.partial").exists());
}

#[test]
fn a_cache_of_other_weights_or_pooling_is_stale() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("goals.safetensors");
    let cache = tiny_cache();
    cache.save(&path).unwrap();
    let other_weights = EncoderIdentity { model_sha256: "0".repeat(64), ..cache.identity().clone() };
    let other_pooling = EncoderIdentity {
        pooling: PoolingSettings { max_seq_length: 128, normalize: true },
        ..cache.identity().clone()
    };
    for current in [other_weights, other_pooling] {
        let error = EmbeddingCache::load_made_by(&path, &current).unwrap_err();
        assert!(matches!(error, TextError::StaleCache { .. }), "{error}");
        assert!(error.to_string().contains("is stale"), "{error}");
    }
}

#[test]
fn a_missing_text_names_the_text() {
    let cache = tiny_cache();
    let error = cache.vectors_of(&["honey bunches of oats"]).unwrap_err();
    assert_eq!(
        error.to_string(),
        "the embedding cache holds no vector for \"honey bunches of oats\" (it holds 3 texts)"
    );
}

#[test]
fn files_that_are_not_caches_are_refused_and_left_alone() {
    let dir = tempfile::tempdir().unwrap();
    let garbage = dir.path().join("garbage.safetensors");
    std::fs::write(&garbage, b"not a safetensors file").unwrap();
    let error = EmbeddingCache::load(&garbage).unwrap_err();
    assert!(matches!(error, TextError::BadCache { .. }), "{error}");
    assert_eq!(std::fs::read(&garbage).unwrap(), b"not a safetensors file");

    // A safetensors file of another kind: the model's own weights (metadata format "pt").
    let error = EmbeddingCache::load(&tiny_model().join("model.safetensors")).unwrap_err();
    assert!(error.to_string().contains("format \"pt\", expected \"pigoal-embeddings/1\""), "{error}");
    assert!(CACHE_FORMAT.starts_with("pigoal-embeddings/"));
}
