//! The SBERT sentence encoder: tokenise, run BERT, pool (section V-A's goal encoder).
//!
//! Texts are tokenised once, sorted by length and run in batches of similar length, each
//! padded only to its own longest text, so a file of mixed lengths wastes little compute on
//! padding; vectors come back in input order. Padding never changes a vector beyond float
//! rounding, since the attention mask removes padded tokens from attention and pooling.

use std::cmp::Reverse;

use candle_core::{DType, Device, Tensor};
use candle_nn::VarBuilder;
use candle_transformers::models::bert::{BertModel, Config};
use rayon::prelude::*;
use tokenizers::{Encoding, Tokenizer, TruncationParams};

use crate::embeddings::{Embeddings, EncoderIdentity};
use crate::error::TextError;
use crate::model_files::ModelFiles;
use crate::pooling::PoolingSettings;

/// all-MiniLM-L6-v2 (or another BERT of the same layout) with sentence-transformers' pooling.
pub struct SentenceEncoder {
    bert: BertModel,
    tokenizer: Tokenizer,
    identity: EncoderIdentity,
    dim: usize,
    device: Device,
}

impl SentenceEncoder {
    /// Loads the model of `files` onto the CPU.
    pub fn load(files: &ModelFiles, pooling: PoolingSettings) -> Result<Self, TextError> {
        let bad_model =
            |reason: String| TextError::BadModel { path: files.dir().to_path_buf(), reason, cause: None };
        let unreadable = |file: &str, cause: Box<dyn std::error::Error + Send + Sync>| TextError::BadModel {
            path: files.dir().to_path_buf(),
            reason: format!("{file} does not read"),
            cause: Some(cause),
        };
        let config: Config = serde_json::from_str(&read_text(&files.config_path())?)
            .map_err(|error| unreadable("config.json", error.into()))?;
        if pooling.max_seq_length > config.max_position_embeddings {
            return Err(bad_model(format!(
                "max_seq_length {} exceeds its {} position embeddings",
                pooling.max_seq_length, config.max_position_embeddings
            )));
        }
        let mut tokenizer = Tokenizer::from_file(files.tokenizer_path())
            .map_err(|error| unreadable("tokenizer.json", error))?;
        // tokenizer.json pads every text to 128 and cuts at 128; sentence-transformers pads a
        // batch to its longest text (done here per batch) and cuts at max_seq_length.
        tokenizer.with_padding(None);
        tokenizer
            .with_truncation(Some(TruncationParams {
                max_length: pooling.max_seq_length,
                ..Default::default()
            }))
            .map_err(|error| unreadable("tokenizer.json", error))?;
        let device = Device::Cpu;
        let weights = std::fs::read(files.weights_path())
            .map_err(|source| TextError::Unreadable { path: files.weights_path(), source })?;
        let variables = VarBuilder::from_buffered_safetensors(weights, DType::F32, &device)
            .map_err(|error| unreadable("model.safetensors", error.into()))?;
        let bert = BertModel::load(variables, &config)
            .map_err(|error| unreadable("model.safetensors", error.into()))?;
        Ok(Self {
            bert,
            tokenizer,
            identity: EncoderIdentity::of(files, pooling),
            dim: config.hidden_size,
            device,
        })
    }

    /// Length of each vector (384 for all-MiniLM-L6-v2).
    pub fn dim(&self) -> usize {
        self.dim
    }

    pub fn identity(&self) -> &EncoderIdentity {
        &self.identity
    }

    /// Tokens of `text` as the encoder sees it: `[CLS]` and `[SEP]` included, after truncation.
    pub fn token_count(&self, text: &str) -> Result<usize, TextError> {
        let encoding = self.tokenizer.encode_fast(text, true).map_err(TextError::Tokenizer)?;
        Ok(encoding.len())
    }

    /// The vectors of `texts`, in their order, computed `batch_size` texts at a time;
    /// `progress` hears how many texts each finished batch held.
    pub fn embed<S: AsRef<str>>(
        &self,
        texts: &[S],
        batch_size: usize,
        mut progress: impl FnMut(usize) + Send,
    ) -> Result<Embeddings, TextError> {
        assert!(batch_size > 0, "batch_size must be at least 1");
        let inputs: Vec<&str> = texts.iter().map(AsRef::as_ref).collect();
        let encodings = self.tokenizer.encode_batch_fast(inputs, true).map_err(TextError::Tokenizer)?;
        let mut by_length: Vec<usize> = (0..encodings.len()).collect();
        by_length.sort_by_key(|&index| Reverse(encodings[index].len()));
        let mut values = vec![0.0f32; encodings.len() * self.dim];
        let batches: Vec<&[usize]> = by_length.chunks(batch_size).collect();
        let progress = std::sync::Mutex::new(&mut progress);
        let pooled: Vec<Vec<f32>> = batches
            .par_iter()
            .map(|batch| {
                let pooled = self.embed_batch(batch.iter().map(|&index| &encodings[index]));
                (progress.lock().expect("progress callback"))(batch.len());
                pooled
            })
            .collect::<Result<_, _>>()?;
        for (batch, pooled) in batches.iter().zip(pooled) {
            for (row, &index) in pooled.chunks_exact(self.dim).zip(*batch) {
                values[index * self.dim..(index + 1) * self.dim].copy_from_slice(row);
            }
        }
        Ok(Embeddings::from_rows(self.dim, values))
    }

    /// One forward pass over `encodings`, padded to the longest: row-major [batch, dim].
    fn embed_batch<'e>(
        &self,
        encodings: impl ExactSizeIterator<Item = &'e Encoding>,
    ) -> Result<Vec<f32>, TextError> {
        let batch = encodings.len();
        let encodings: Vec<&Encoding> = encodings.collect();
        let longest = encodings.iter().map(|encoding| encoding.len()).max().unwrap_or(0);
        let mut ids = vec![0u32; batch * longest];
        let mut type_ids = vec![0u32; batch * longest];
        let mut mask = vec![0u32; batch * longest];
        for (row, encoding) in encodings.iter().enumerate() {
            let start = row * longest;
            ids[start..start + encoding.len()].copy_from_slice(encoding.get_ids());
            type_ids[start..start + encoding.len()].copy_from_slice(encoding.get_type_ids());
            mask[start..start + encoding.len()].copy_from_slice(encoding.get_attention_mask());
        }
        let shape = (batch, longest);
        let ids = Tensor::from_vec(ids, shape, &self.device)?;
        let type_ids = Tensor::from_vec(type_ids, shape, &self.device)?;
        let mask = Tensor::from_vec(mask, shape, &self.device)?;
        let hidden = self.bert.forward(&ids, &type_ids, Some(&mask))?;
        Ok(pool(&self.identity.pooling, &hidden, &mask)?.flatten_all()?.to_vec1::<f32>()?)
    }
}

/// Mean of `hidden` [batch, tokens, dim] over the tokens where `mask` [batch, tokens] is
/// 1, then (if `settings.normalize`) divided by its L2 norm: [batch, dim].
fn pool(settings: &PoolingSettings, hidden: &Tensor, mask: &Tensor) -> candle_core::Result<Tensor> {
    let mask = mask.to_dtype(DType::F32)?.unsqueeze(2)?;
    let summed = hidden.broadcast_mul(&mask)?.sum(1)?;
    let counts = mask.sum(1)?.clamp(1e-9f32, f32::MAX)?;
    let mean = summed.broadcast_div(&counts)?;
    if !settings.normalize {
        return Ok(mean);
    }
    let norm = mean.sqr()?.sum_keepdim(1)?.sqrt()?.clamp(1e-12f32, f32::MAX)?;
    mean.broadcast_div(&norm)
}

fn read_text(path: &std::path::Path) -> Result<String, TextError> {
    std::fs::read_to_string(path).map_err(|source| TextError::Unreadable { path: path.to_path_buf(), source })
}
