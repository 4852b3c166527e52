//! The target Q-learner, with its encoders' means kept per distinct input until it is replaced.
//!
//! The TD target reads κ̄(s') and φ̄(g) of the target networks, which change only every
//! `target_update_interval` steps, while the minibatches of these benchmarks draw their next
//! states and goals from a few dozen to a few hundred distinct frames and goal inputs. So the
//! means of every input seen since the last replacement are kept, by content, and only the
//! inputs not seen yet are encoded.
//!
//! A kept mean must be what encoding the input would give whenever it is asked for, or a run
//! resumed from a checkpoint (which starts with nothing kept) would part from the run it
//! continues. A matmul's rounding depends on its shape (the `gemm` crate picks its blocking
//! and kernels by the row count), so the missing inputs are encoded in blocks of a fixed
//! number of rows, padded with zeros: each input's mean is then a function of the target's
//! parameters and the input alone, whichever minibatch first asked for it, and the cache
//! decides only how often it is computed. That is why what is kept may be capped (in bytes,
//! against inputs that never repeat) without changing a result.

use std::collections::HashMap;
use std::sync::Mutex;

use burn::tensor::{Device, Tensor, TensorData};

use crate::inputs::{Inputs, bits_hash, same_bits};
use crate::networks::GaussianEncoder;
use crate::q_learner::QNets;

/// The most bytes of inputs and means one seed keeps for one encoder.
const KEPT_BYTES: usize = 16 << 20;

/// Rows per block of missing inputs in a training run. Once the first rounds after a
/// replacement have passed, most minibatches miss no input or a few (PI-Goal on Embodied QA
/// `small`: 1.35 of 28 distinct next states a round on average, none in 59% of the rounds), so
/// a block the size of the minibatch (32) encoded about ten padding rows for each missing one.
pub const BLOCK_ROWS: usize = 4;

/// The target networks of every seed and the means of their encoders kept so far.
pub struct Target {
    nets: QNets,
    /// Rows per block of missing inputs: the same for every block of a run.
    block_rows: usize,
    /// The most bytes of inputs and means kept per seed and encoder.
    kept_bytes: usize,
    kept: Mutex<Kept>,
}

/// Per seed: the state encoder's and the goal encoder's kept means.
#[derive(Default)]
struct Kept {
    states: Vec<Means>,
    goals: Vec<Means>,
}

impl Target {
    /// The target `nets`, encoding missing inputs `block_rows` at a time.
    pub fn new(nets: QNets, block_rows: usize) -> Self {
        Self::with_cap(nets, block_rows, KEPT_BYTES)
    }

    fn with_cap(nets: QNets, block_rows: usize, kept_bytes: usize) -> Self {
        assert!(block_rows > 0, "blocks of at least one row");
        Self { nets, block_rows, kept_bytes, kept: Mutex::default() }
    }

    pub fn nets(&self) -> &QNets {
        &self.nets
    }

    /// The target becomes `nets`; nothing kept of the old one is used again.
    pub fn replace(&mut self, nets: QNets) {
        self.nets = nets;
        *self.kept.get_mut().expect("not poisoned") = Kept::default();
    }

    /// κ̄'s means of every row of `states`, [S, rows, d_z].
    pub fn state_means(&self, states: &Inputs) -> Tensor<3> {
        let mut kept = self.kept.lock().expect("not poisoned");
        means(&self.nets.state_encoder, states, self.block_rows, self.kept_bytes, &mut kept.states)
    }

    /// φ̄'s means of every row of `goals`, [S, rows, d_z].
    pub fn goal_means(&self, goals: &Inputs) -> Tensor<3> {
        let mut kept = self.kept.lock().expect("not poisoned");
        means(&self.nets.goal_encoder_phi, goals, self.block_rows, self.kept_bytes, &mut kept.goals)
    }
}

/// One seed's kept means of one encoder, by the input's bits.
#[derive(Default)]
struct Means {
    by_hash: HashMap<u64, Vec<usize>>,
    inputs: Vec<f32>,
    means: Vec<f32>,
}

impl Means {
    /// The entry of `input`, if it is kept.
    fn find(&self, input: &[f32]) -> Option<usize> {
        let cols = input.len();
        let candidates = self.by_hash.get(&bits_hash(input))?;
        candidates.iter().copied().find(|&entry| same_bits(&self.inputs[entry * cols..][..cols], input))
    }

    fn mean(&self, entry: usize, latent: usize) -> &[f32] {
        &self.means[entry * latent..][..latent]
    }

    /// Keeps `mean` of `input` and returns its entry, unless that would pass `cap` bytes.
    fn keep(&mut self, input: &[f32], mean: &[f32], cap: usize) -> Option<usize> {
        if (self.inputs.len() + self.means.len() + input.len() + mean.len()) * 4 > cap {
            return None;
        }
        let entry = self.means.len() / mean.len();
        self.by_hash.entry(bits_hash(input)).or_default().push(entry);
        self.inputs.extend_from_slice(input);
        self.means.extend_from_slice(mean);
        Some(entry)
    }
}

/// `encoder`'s means of every row of `inputs`: the kept ones, and the missing distinct rows
/// encoded in blocks of `block_rows` (and kept, up to the cap).
fn means(
    encoder: &GaussianEncoder,
    inputs: &Inputs,
    block_rows: usize,
    cap: usize,
    kept: &mut Vec<Means>,
) -> Tensor<3> {
    let (seeds, cols, latent) = (inputs.seeds(), inputs.cols(), encoder.latent_dim());
    kept.resize_with(seeds, Means::default);
    let distinct: Vec<Vec<&[f32]>> = (0..seeds).map(|seed| inputs.distinct_rows(seed).collect()).collect();
    // Per seed, per distinct row: its mean's place, in `kept` or (past the cap) in `unkept`.
    let mut places: Vec<Vec<Option<Place>>> = distinct
        .iter()
        .zip(kept.iter())
        .map(|(rows, kept)| rows.iter().map(|row| kept.find(row).map(Place::Kept)).collect())
        .collect();
    let missing: Vec<Vec<usize>> =
        places.iter().map(|rows| (0..rows.len()).filter(|&d| rows[d].is_none()).collect()).collect();
    let blocks = missing.iter().map(|rows| rows.len().div_ceil(block_rows)).max().unwrap_or(0);
    let device = inputs.device();
    let mut unkept = Vec::new();
    for block in 0..blocks {
        let in_block = |seed: usize| missing[seed].iter().skip(block * block_rows).take(block_rows);
        let mut values = vec![0.0; seeds * block_rows * cols];
        for seed in 0..seeds {
            for (slot, &d) in in_block(seed).enumerate() {
                values[(seed * block_rows + slot) * cols..][..cols].copy_from_slice(distinct[seed][d]);
            }
        }
        let block_means = encode_block(encoder, values, [seeds, block_rows, cols], &device);
        for seed in 0..seeds {
            for (slot, &d) in in_block(seed).enumerate() {
                let mean = &block_means[(seed * block_rows + slot) * latent..][..latent];
                places[seed][d] = Some(kept[seed].keep(distinct[seed][d], mean, cap).map_or_else(
                    || {
                        unkept.extend_from_slice(mean);
                        Place::Unkept(unkept.len() / latent - 1)
                    },
                    Place::Kept,
                ));
            }
        }
    }
    let mut out = Vec::with_capacity(seeds * inputs.batch_len() * latent);
    for (seed, ids) in inputs.row_ids().iter().enumerate() {
        for &id in ids {
            out.extend_from_slice(match places[seed][id].expect("every distinct row is encoded") {
                Place::Kept(entry) => kept[seed].mean(entry, latent),
                Place::Unkept(index) => &unkept[index * latent..][..latent],
            });
        }
    }
    Tensor::from_data(TensorData::new(out, [seeds, inputs.batch_len(), latent]), &device)
}

/// Where a distinct row's mean is for one call.
#[derive(Clone, Copy)]
enum Place {
    Kept(usize),
    /// Encoded past the cap: held for this call alone.
    Unkept(usize),
}

/// `encoder`'s means of one block of inputs, [S, rows, cols] → S·rows·d_z values.
fn encode_block(
    encoder: &GaussianEncoder,
    values: Vec<f32>,
    [seeds, rows, cols]: [usize; 3],
    device: &Device,
) -> Vec<f32> {
    let features = match encoder.first_patches() {
        Some(first) => {
            encoder.features_from_first_patches(first.of(&values, seeds, rows, device), seeds, rows)
        }
        None => encoder.features(Tensor::from_data(TensorData::new(values, [seeds, rows, cols]), device)),
    };
    encoder.mean_of(features).into_data().try_to_vec::<f32>().expect("f32 means")
}

#[cfg(test)]
mod tests {
    use burn::tensor::Device;
    use pigoal_envs::{EnvSpec, ImageShape, InputForm};

    use super::*;
    use crate::networks::Init;

    fn spec() -> EnvSpec {
        let shape = ImageShape::new(36, 36);
        EnvSpec {
            observation: InputForm::Image(shape),
            goal: InputForm::Vector { dim: 6 },
            num_actions: 4,
            max_steps: 10,
        }
    }

    fn image(seed: u32, cols: usize) -> Vec<f32> {
        (0..cols).map(|i| (((i as u32 * 2_654_435_761) ^ seed) % 255) as f32 / 255.0).collect()
    }

    #[test]
    fn kept_means_are_the_encoders_means_of_each_row() {
        let device = Device::flex();
        let nets = QNets::new(&spec(), 8, &mut Init::new(&[3, 4], &device));
        let cols = 36 * 36;
        // Two seeds, five rows each: three distinct images, one repeated.
        let rows = [0u32, 1, 0, 2, 1, 5, 5, 6, 7, 6];
        let values: Vec<f32> = rows.iter().flat_map(|&r| image(r, cols)).collect();
        let states = Inputs::new(&values, cols, 2, &device);
        let expected = states.encode_mean(&nets.state_encoder).into_data().try_to_vec::<f32>().unwrap();

        // Kept, and (with room for one input alone) encoded again past the cap.
        for target in [Target::new(nets.clone(), 4), Target::with_cap(nets, 4, (cols + 8) * 4)] {
            for _ in 0..2 {
                let ours = target.state_means(&states).into_data().try_to_vec::<f32>().unwrap();
                for (a, b) in ours.iter().zip(&expected) {
                    assert!((a - b).abs() < 1e-6, "{a} against {b}");
                }
            }
        }
    }

    #[test]
    fn a_kept_mean_does_not_depend_on_the_minibatch_that_first_asked() {
        let device = Device::flex();
        let cols = 36 * 36;
        let nets = || QNets::new(&spec(), 8, &mut Init::new(&[3], &device));
        let asked = |first: &[u32], then: &[u32]| {
            let target = Target::new(nets(), 4);
            let batch = |rows: &[u32]| {
                let values: Vec<f32> = rows.iter().flat_map(|&r| image(r, cols)).collect();
                Inputs::new(&values, cols, 1, &device)
            };
            target.state_means(&batch(first));
            target.state_means(&batch(then)).into_data().try_to_vec::<f32>().unwrap()
        };
        let bits = |v: Vec<f32>| v.into_iter().map(f32::to_bits).collect::<Vec<_>>();
        // Image 9 first encoded among five others, or alone, or not before it is asked.
        let among_others = asked(&[1, 2, 3, 4, 9, 5], &[9]);
        assert_eq!(bits(among_others.clone()), bits(asked(&[9], &[9])));
        assert_eq!(bits(among_others), bits(asked(&[1], &[9])));
    }

    #[test]
    fn a_replaced_target_encodes_again() {
        let device = Device::flex();
        let cols = 36 * 36;
        let values = image(1, cols);
        let states = Inputs::new(&values, cols, 1, &device);
        let mut target = Target::new(QNets::new(&spec(), 8, &mut Init::new(&[3], &device)), 4);
        let before = target.state_means(&states).into_data().try_to_vec::<f32>().unwrap();
        let other = QNets::new(&spec(), 8, &mut Init::new(&[4], &device));
        let expected = states.encode_mean(&other.state_encoder).into_data().try_to_vec::<f32>().unwrap();
        target.replace(other);
        let after = target.state_means(&states).into_data().try_to_vec::<f32>().unwrap();
        assert_ne!(before, after);
        for (a, b) in after.iter().zip(&expected) {
            assert!((a - b).abs() < 1e-6, "{a} against {b}");
        }
    }
}
