//! pigoal-text's vectors against sentence-transformers' own, on the golden sentences
//! (`scripts/golden_sentences.py`): the tiny random BERT always, the real model when installed.

use std::path::{Path, PathBuf};

use pigoal_text::{ALL_MINILM_L6_V2_SHA256, Embeddings, ModelFiles, PoolingSettings, SentenceEncoder};
use serde::Deserialize;

/// Tolerances of the issue: max abs difference and cosine, per sentence.
const MAX_ABS: f32 = 1e-5;
const MIN_COSINE: f64 = 0.99999;

#[derive(Deserialize)]
struct Golden {
    sentences: Vec<String>,
    untruncated_tokens: Vec<usize>,
    embeddings: Vec<Vec<f32>>,
}

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

fn golden(path: &Path) -> Golden {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn assert_matches(golden: &Golden, ours: &Embeddings, what: &str) {
    assert_eq!(ours.len(), golden.sentences.len());
    for ((sentence, expected), actual) in golden.sentences.iter().zip(&golden.embeddings).zip(ours.rows()) {
        assert_eq!(actual.len(), expected.len());
        let max_abs = actual.iter().zip(expected).map(|(a, e)| (a - e).abs()).fold(0.0, f32::max);
        let dot: f64 = actual.iter().zip(expected).map(|(&a, &e)| f64::from(a) * f64::from(e)).sum();
        let norm = |v: &[f32]| v.iter().map(|&x| f64::from(x) * f64::from(x)).sum::<f64>().sqrt();
        let cosine = dot / (norm(actual) * norm(expected));
        let head: String = sentence.chars().take(40).collect();
        assert!(max_abs < MAX_ABS, "{what}, {head:?}: max abs difference {max_abs:e}");
        assert!(cosine > MIN_COSINE, "{what}, {head:?}: cosine {cosine}");
    }
}

fn tiny_encoder(pooling: PoolingSettings) -> SentenceEncoder {
    let files = ModelFiles::locate(Some(&fixtures().join("tiny-bert"))).unwrap();
    SentenceEncoder::load(&files, pooling).unwrap()
}

#[test]
fn tiny_model_matches_sentence_transformers_at_any_batch_size() {
    let golden = golden(&fixtures().join("tiny-bert/golden.json"));
    let encoder = tiny_encoder(PoolingSettings::SENTENCE_TRANSFORMERS);
    assert_eq!(encoder.dim(), 32);
    for batch_size in [1, 3, 64] {
        let ours = encoder.embed(&golden.sentences, batch_size, |_| {}).unwrap();
        assert_matches(&golden, &ours, &format!("tiny model, batches of {batch_size}"));
    }
}

#[test]
fn texts_are_cut_at_256_tokens_not_at_tokenizer_json_s_128() {
    let golden = golden(&fixtures().join("tiny-bert/golden.json"));
    let encoder = tiny_encoder(PoolingSettings::SENTENCE_TRANSFORMERS);
    let counts: Vec<usize> = golden.sentences.iter().map(|s| encoder.token_count(s).unwrap()).collect();
    let expected: Vec<usize> = golden.untruncated_tokens.iter().map(|&n| n.min(256)).collect();
    assert_eq!(counts, expected);
    assert!(golden.untruncated_tokens.iter().any(|&n| n > 128 && n <= 256), "a text between 128 and 256");
    assert!(golden.untruncated_tokens.iter().any(|&n| n > 256), "a text over 256");

    // At 128 tokens the long texts' vectors differ visibly: the override matters.
    let at_128 = tiny_encoder(PoolingSettings { max_seq_length: 128, normalize: true });
    let ours = at_128.embed(&golden.sentences, 64, |_| {}).unwrap();
    for ((row, expected), tokens) in ours.rows().zip(&golden.embeddings).zip(&golden.untruncated_tokens) {
        let max_abs = row.iter().zip(expected).map(|(a, e)| (a - e).abs()).fold(0.0, f32::max);
        assert_eq!(max_abs > MAX_ABS, *tokens > 128, "{tokens} tokens: max abs difference {max_abs:e}");
    }
}

#[test]
fn vectors_are_unit_length_and_reproducible_bit_for_bit() {
    let golden = golden(&fixtures().join("tiny-bert/golden.json"));
    let encoder = tiny_encoder(PoolingSettings::SENTENCE_TRANSFORMERS);
    let first = encoder.embed(&golden.sentences, 4, |_| {}).unwrap();
    let second = encoder.embed(&golden.sentences, 4, |_| {}).unwrap();
    assert_eq!(first.as_slice(), second.as_slice());
    for row in first.rows() {
        let norm: f32 = row.iter().map(|x| x * x).sum::<f32>().sqrt();
        assert!((norm - 1.0).abs() < 1e-5, "norm {norm}");
    }
    let unnormalised = tiny_encoder(PoolingSettings { max_seq_length: 256, normalize: false });
    let raw = unnormalised.embed(&golden.sentences, 4, |_| {}).unwrap();
    assert!(raw.rows().any(|row| (row.iter().map(|x| x * x).sum::<f32>().sqrt() - 1.0).abs() > 1e-3));
}

#[test]
fn progress_hears_every_text_once() {
    let golden = golden(&fixtures().join("tiny-bert/golden.json"));
    let encoder = tiny_encoder(PoolingSettings::SENTENCE_TRANSFORMERS);
    let mut batches = Vec::new();
    encoder.embed(&golden.sentences, 4, |done| batches.push(done)).unwrap();
    batches.sort_unstable(); // batches run in parallel and finish in any order
    assert_eq!(batches, [3, 4, 4]);
}

/// The real all-MiniLM-L6-v2, found as `pigoal embed` finds it. Skipped, saying so, when it is
/// not installed; `PIGOAL_REQUIRE_MODEL=1` (set by .ci/run) makes a missing model a failure.
#[test]
fn real_model_matches_sentence_transformers() {
    let files = match ModelFiles::locate_all_minilm(None) {
        Ok(files) => files,
        Err(error) if std::env::var_os("PIGOAL_REQUIRE_MODEL").is_none() => {
            eprintln!("SKIPPED real_model_matches_sentence_transformers: {error}");
            return;
        }
        Err(error) => panic!("PIGOAL_REQUIRE_MODEL is set but the model is missing: {error}"),
    };
    assert_eq!(files.weights_sha256(), ALL_MINILM_L6_V2_SHA256);
    let golden = golden(&fixtures().join("all-minilm-l6-v2-golden.json"));
    let encoder = SentenceEncoder::load(&files, PoolingSettings::SENTENCE_TRANSFORMERS).unwrap();
    assert_eq!(encoder.dim(), 384);
    for batch_size in [1, 64] {
        let ours = encoder.embed(&golden.sentences, batch_size, |_| {}).unwrap();
        assert_matches(&golden, &ours, &format!("all-MiniLM-L6-v2, batches of {batch_size}"));
    }
}
