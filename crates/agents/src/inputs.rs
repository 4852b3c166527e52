//! Minibatches of network inputs, each distinct input stored and encoded once.
//!
//! A minibatch of these benchmarks repeats its inputs: 32 transitions sampled from a replay of
//! a few goals share a handful of goal images, and small state spaces repeat frames. The
//! encoders are most of an update's work, so [`Inputs::encode`] runs an encoder on the
//! distinct rows only and hands each row of the batch its row's output. That is the same
//! function with the same gradients (the outputs' gradients add up over the repeats, as the
//! encoder's own gradient sums would), found from the inputs' contents: the agent learns
//! nothing about the goal space from it.

use std::collections::HashMap;
use std::sync::{Arc, OnceLock};

use burn::tensor::{Device, Int, Tensor, TensorData};
use pigoal_envs::{InputRow, InputRows};

use crate::networks::{FirstPatches, Gaussian, GaussianEncoder};

/// A batch of network inputs for every seed of a group, the same number of rows each, held
/// as each seed's distinct rows and which of them each row of its batch is.
#[derive(Clone, Debug)]
pub struct Inputs {
    /// The distinct rows' values, seed by seed, in the order of their first occurrence.
    distinct_values: Vec<Vec<f32>>,
    /// [S, U, cols]: seeds, the largest count U of distinct rows, values per row.
    shape: [usize; 3],
    device: Device,
    /// `distinct_values` as one tensor [S, U, cols], each seed padded to U rows with copies of
    /// its first row (which no row refers to); made on first use (an image encoder reads
    /// [`Self::first_patches`] instead).
    distinct: Arc<OnceLock<Tensor<3>>>,
    /// For each seed and each row of its batch, its distinct row.
    ids: Vec<Vec<usize>>,
    /// Each row's place in `distinct` flattened to [S·U, ·]. Gathered even where every row
    /// is distinct, so that a seed's graph is the same alone as in any group.
    rows: Tensor<1, Int>,
    /// The distinct rows' first-convolution patches, cut once for every convolutional encoder
    /// that reads these inputs (online, target, key); shared by clones.
    first_patches: Arc<OnceLock<(FirstPatches, Tensor<3>)>>,
}

impl Inputs {
    /// The batch of `values`: `seeds` equal blocks of rows of `cols` values, seed by seed,
    /// with rows of equal bits stored once per seed.
    pub fn new(values: &[f32], cols: usize, seeds: usize, device: &Device) -> Self {
        assert!(
            cols > 0 && seeds > 0 && values.len().is_multiple_of(cols * seeds),
            "{} values are not {seeds} blocks of rows of {cols}",
            values.len()
        );
        let per_seed = values.len() / seeds;
        let batch = per_seed / cols;
        let (distinct_values, ids): (Vec<Vec<f32>>, Vec<Vec<usize>>) = values
            .chunks_exact(per_seed)
            .map(|seed_values| {
                let (first_rows, ids) = distinct_rows(seed_values, cols);
                let mut distinct = Vec::with_capacity(first_rows.len() * cols);
                for &row in &first_rows {
                    distinct.extend_from_slice(&seed_values[row * cols..][..cols]);
                }
                (distinct, ids)
            })
            .unzip();
        let most = distinct_values.iter().map(|v| v.len() / cols).max().unwrap_or(0);
        let flat: Vec<i64> = ids
            .iter()
            .enumerate()
            .flat_map(|(seed, ids)| ids.iter().map(move |&id| (seed * most + id) as i64))
            .collect();
        let rows = Tensor::from_data(TensorData::new(flat, [seeds * batch]), device);
        Self {
            distinct_values,
            shape: [seeds, most, cols],
            device: device.clone(),
            distinct: Arc::default(),
            ids,
            rows,
            first_patches: Arc::default(),
        }
    }

    /// `blocks` of rows (`cols` values a row), one block per seed, as network input: pixels
    /// scaled to [0, 1], vectors as they are.
    pub fn from_rows<'a>(
        blocks: impl IntoIterator<Item = &'a InputRows>,
        cols: usize,
        device: &Device,
    ) -> Self {
        let mut values = Vec::new();
        let mut seeds = 0;
        for rows in blocks {
            extend_with_rows(&mut values, rows);
            seeds += 1;
        }
        Self::new(&values, cols, seeds, device)
    }

    /// Each seed's rows of `first`, then its rows of `second`, each distinct row stored once.
    pub fn concat(first: &Inputs, second: &Inputs) -> Self {
        let mut values =
            Vec::with_capacity(first.seeds() * (first.batch_len() + second.batch_len()) * first.cols());
        for seed in 0..first.seeds() {
            first.extend_with_batch(seed, &mut values);
            second.extend_with_batch(seed, &mut values);
        }
        Self::new(&values, first.cols(), first.seeds(), &first.device)
    }

    pub fn seeds(&self) -> usize {
        self.ids.len()
    }

    /// How many rows each seed's batch has.
    pub fn batch_len(&self) -> usize {
        self.ids[0].len()
    }

    /// How many distinct rows the seed with the most has.
    pub fn distinct_len(&self) -> usize {
        self.shape[1]
    }

    /// For each seed and each row of its batch, the index of its distinct row: rows of a seed
    /// with equal ids are equal.
    pub fn row_ids(&self) -> &[Vec<usize>] {
        &self.ids
    }

    /// The whole batch, [S, rows, cols].
    pub fn batch(&self) -> Tensor<3> {
        self.expand(self.distinct())
    }

    /// `encoder` on every row of the batch, computed once per distinct row.
    pub fn encode(&self, encoder: &GaussianEncoder) -> Gaussian {
        let Gaussian { mean, std } = encoder.head_of(self.features(encoder));
        Gaussian { mean: self.expand(mean), std: self.expand(std) }
    }

    /// The mean of `encoder` on every row of the batch (what [`Self::encode`] gives as the mean,
    /// without the standard deviations), computed once per distinct row.
    pub fn encode_mean(&self, encoder: &GaussianEncoder) -> Tensor<3> {
        self.expand(encoder.mean_of(self.features(encoder)))
    }

    /// The torso features of `encoder` on the distinct rows.
    fn features(&self, encoder: &GaussianEncoder) -> Tensor<3> {
        let [seeds, most, _] = self.shape;
        match encoder.first_patches() {
            Some(first) => encoder.features_from_first_patches(self.first_patches(first), seeds, most),
            None => encoder.features(self.distinct()),
        }
    }

    /// The distinct rows as one tensor, made on the first call.
    fn distinct(&self) -> Tensor<3> {
        let make = || Tensor::from_data(TensorData::new(self.padded(), self.shape), &self.device);
        self.distinct.get_or_init(make).clone()
    }

    /// The distinct rows' patches as `first` cuts them, cut on the first call.
    fn first_patches(&self, first: FirstPatches) -> Tensor<3> {
        let [seeds, most, _] = self.shape;
        let (cut_by, patches) =
            self.first_patches.get_or_init(|| (first, first.of(&self.padded(), seeds, most, &self.device)));
        assert_eq!(*cut_by, first, "the image encoders of one input share their first layer's shape");
        patches.clone()
    }

    /// Values per row.
    pub fn cols(&self) -> usize {
        self.shape[2]
    }

    pub fn device(&self) -> Device {
        self.device.clone()
    }

    /// Seed `seed`'s distinct rows, in the order of [`Self::row_ids`]' indices.
    pub fn distinct_rows(&self, seed: usize) -> impl Iterator<Item = &[f32]> {
        self.distinct_values[seed].chunks_exact(self.cols())
    }

    /// Appends seed `seed`'s batch, row by row.
    fn extend_with_batch(&self, seed: usize, out: &mut Vec<f32>) {
        let cols = self.cols();
        for &id in &self.ids[seed] {
            out.extend_from_slice(&self.distinct_values[seed][id * cols..][..cols]);
        }
    }

    /// Each seed's distinct rows, padded to U rows with copies of its first.
    fn padded(&self) -> Vec<f32> {
        let [seeds, most, cols] = self.shape;
        let mut out = Vec::with_capacity(seeds * most * cols);
        for seed in &self.distinct_values {
            out.extend_from_slice(seed);
            for _ in seed.len() / cols..most {
                out.extend_from_slice(&seed[..cols]);
            }
        }
        out
    }

    /// One row of the batch per row of `per_distinct`, which has one per distinct row.
    fn expand(&self, per_distinct: Tensor<3>) -> Tensor<3> {
        let [seeds, most, cols] = per_distinct.dims();
        let flat = per_distinct.reshape([seeds * most, cols]).select(0, self.rows.clone());
        flat.reshape([seeds, self.batch_len(), cols])
    }
}

/// Appends an observation or a goal input to `out` as network input: pixels scaled to [0, 1]
/// (the one place a pixel becomes a float), vectors as they are.
pub fn extend_with_input(out: &mut Vec<f32>, input: InputRow<'_>) {
    match input {
        InputRow::Image(pixels) => out.extend(pixels.iter().map(|&p| p as f32 / 255.0)),
        InputRow::Vector(values) => out.extend_from_slice(values),
    }
}

/// [`extend_with_input`] of every row of `rows`.
pub fn extend_with_rows(out: &mut Vec<f32>, rows: &InputRows) {
    match rows {
        InputRows::Images(pixels) => extend_with_input(out, InputRow::Image(pixels)),
        InputRows::Vectors(values) => extend_with_input(out, InputRow::Vector(values)),
    }
}

/// The first row of each distinct row of `values` (equal bits), and each row's distinct index.
fn distinct_rows(values: &[f32], cols: usize) -> (Vec<usize>, Vec<usize>) {
    let mut first_rows: Vec<usize> = Vec::new();
    let mut by_hash: HashMap<u64, Vec<usize>> = HashMap::new();
    let mut rows = Vec::with_capacity(values.len() / cols);
    let row_at = |row: usize| &values[row * cols..][..cols];
    for (row, row_values) in values.chunks_exact(cols).enumerate() {
        let candidates = by_hash.entry(bits_hash(row_values)).or_default();
        let same = candidates.iter().copied().find(|&d| same_bits(row_at(first_rows[d]), row_values));
        let index = same.unwrap_or_else(|| {
            first_rows.push(row);
            candidates.push(first_rows.len() - 1);
            first_rows.len() - 1
        });
        rows.push(index);
    }
    (first_rows, rows)
}

/// A fast multiplicative hash of every fourth value's bits; equal rows give equal hashes, and
/// rows that collide are told apart by their whole contents. Four lanes, each every sixteenth
/// value, so that the multiplications of one lane do not wait on another's (an image row is
/// thousands of values, hashed for every row of every minibatch).
pub(crate) fn bits_hash(values: &[f32]) -> u64 {
    const LANES: usize = 4;
    let mut lanes = [0xcbf2_9ce4_8422_2325_u64; LANES];
    for chunk in values.chunks(4 * LANES) {
        for (lane, value) in lanes.iter_mut().zip(chunk.iter().step_by(4)) {
            *lane = (lane.rotate_left(5) ^ u64::from(value.to_bits())).wrapping_mul(0x0100_0000_01b3);
        }
    }
    lanes.iter().fold(0, |hash: u64, lane| (hash.rotate_left(17) ^ lane).wrapping_mul(0x0100_0000_01b3))
}

/// Whether `a` and `b` hold the same bits (a fold without an early exit, which vectorises).
pub(crate) fn same_bits(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0, |differ, (x, y)| differ | (x.to_bits() ^ y.to_bits())) == 0
}

#[cfg(test)]
mod tests {
    use burn::module::Module;
    use pigoal_envs::{ImageShape, InputForm};

    use super::*;
    use crate::networks::Init;

    fn max_difference(a: Tensor<3>, b: Tensor<3>) -> f32 {
        (a - b).abs().max().into_scalar::<f32>()
    }

    #[test]
    fn rows_with_equal_bits_are_stored_once_per_seed_in_order_of_first_occurrence() {
        // Row 5 hashes as row 0 does (the hash reads every fourth value) but differs.
        let values = [1.0, 2.0, 3.0, 4.0, 1.0, 2.0, 0.0, -0.0, 3.0, 4.0, 1.0, 5.0];
        let (first_rows, rows) = distinct_rows(&values, 2);
        assert_eq!(first_rows, vec![0, 1, 3, 5]); // 0.0 and -0.0 differ in their bits
        assert_eq!(rows, vec![0, 1, 0, 2, 1, 3]);
        let device = Device::flex();
        let inputs = Inputs::new(&values, 2, 1, &device);
        assert_eq!((inputs.distinct_len(), inputs.batch_len()), (4, 6));
        assert_eq!(inputs.batch().into_data().try_to_vec::<f32>().unwrap(), values.to_vec());
        // Two seeds of three rows: the first has two distinct rows, the second three, so that
        // the first is padded and the second is its batch as it stands.
        let values = [1.0, 2.0, 1.0, 2.0, 3.0, 4.0, 0.0, -0.0, 3.0, 4.0, 1.0, 5.0];
        let two = Inputs::new(&values, 2, 2, &device);
        assert_eq!(two.row_ids(), [vec![0, 0, 1], vec![0, 1, 2]]);
        assert_eq!((two.distinct_len(), two.batch_len()), (3, 3));
        assert_eq!(two.batch().into_data().try_to_vec::<f32>().unwrap(), values.to_vec());
        let concat = Inputs::concat(&two, &two);
        assert_eq!(concat.row_ids(), [vec![0, 0, 1, 0, 0, 1], vec![0, 1, 2, 0, 1, 2]]);
    }

    /// Concatenating two batches gives what the batches' values one after the other give:
    /// the same distinct rows in the same order, the same ids, every row's values.
    #[test]
    fn concat_is_the_batch_of_both_parts_values() {
        let device = Device::flex();
        // Two seeds of three rows of two values; the second part repeats some of the first's
        // rows (0.0 and -0.0 differ) and its own, and row [1, 5] hashes as [1, 2] does.
        let first = [1.0, 2.0, 3.0, 4.0, 1.0, 2.0, 0.0, -0.0, 3.0, 4.0, 1.0, 5.0];
        let second = [3.0, 4.0, 7.0, 8.0, 7.0, 8.0, -0.0, 0.0, 0.0, -0.0, 1.0, 2.0];
        let (a, b) = (Inputs::new(&first, 2, 2, &device), Inputs::new(&second, 2, 2, &device));
        let mut both = Vec::new();
        for seed in 0..2 {
            both.extend_from_slice(&first[seed * 6..][..6]);
            both.extend_from_slice(&second[seed * 6..][..6]);
        }
        let (concat, expected) = (Inputs::concat(&a, &b), Inputs::new(&both, 2, 2, &device));
        assert_eq!(concat.row_ids(), expected.row_ids());
        assert_eq!(concat.distinct_values, expected.distinct_values);
        assert_eq!((concat.distinct_len(), concat.batch_len()), (expected.distinct_len(), 6));
        assert_eq!(concat.batch().into_data().try_to_vec::<f32>().unwrap(), both);
    }

    /// Encoding the distinct rows gives the batch's outputs and the encoder's gradients of
    /// encoding every row, for every seed of a group.
    #[test]
    fn encoding_distinct_rows_gives_the_outputs_and_gradients_of_the_whole_batch() {
        let device = Device::flex().autodiff();
        let shape = ImageShape::new(40, 36);
        let encoder = GaussianEncoder::new(InputForm::Image(shape), 8, &mut Init::new(&[0, 1], &device));
        let image = |k: usize| (0..shape.len()).map(move |i| ((i * 7919 + k * 104_729) % 256) as f32 / 255.0);
        let values: Vec<f32> = [0, 1, 0, 0, 2, 1, 3, 3, 3, 4, 3, 3].iter().flat_map(|&k| image(k)).collect();
        let inputs = Inputs::new(&values, shape.len(), 2, &device);
        assert_eq!(inputs.distinct_len(), 3);
        let ours = inputs.encode(&encoder);
        let whole = encoder.forward(inputs.batch());
        assert!(max_difference(ours.mean.clone(), whole.mean.clone()) < 1e-6);
        assert!(max_difference(ours.std.clone(), whole.std.clone()) < 1e-6);
        // A loss that weighs the rows differently, so that each repeat's gradient counts.
        let weights =
            Tensor::<3>::from_data(TensorData::new((1..=12).map(|w| w as f32).collect(), [2, 6, 1]), &device);
        let loss = |g: Gaussian| (g.mean * weights.clone()).sum() + g.std.sum();
        let (mut ours, mut whole) = (loss(ours).backward(), loss(whole).backward());
        let grads = |grads: &mut _| burn::optim::GradientsParams::from_module(grads, &encoder);
        let (ours, whole) = (grads(&mut ours), grads(&mut whole));
        let mut compared = 0;
        encoder.visit(&mut CompareGrads { ours: &ours, whole: &whole, compared: &mut compared });
        assert!(compared >= 10, "every parameter's gradient is compared, {compared} were");
    }

    struct CompareGrads<'a> {
        ours: &'a burn::optim::GradientsParams,
        whole: &'a burn::optim::GradientsParams,
        compared: &'a mut usize,
    }

    impl burn::module::ModuleVisitor for CompareGrads<'_> {
        fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
            let (a, b) = (self.ours.get::<D>(param.id).unwrap(), self.whole.get::<D>(param.id).unwrap());
            let scale = b.clone().abs().max().into_scalar::<f32>().max(1.0);
            let difference = (a - b).abs().max().into_scalar::<f32>();
            assert!(difference <= 1e-4 * scale, "a gradient differs by {difference} (scale {scale})");
            *self.compared += 1;
        }
    }
}
