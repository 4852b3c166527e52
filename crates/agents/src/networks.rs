//! The networks of section III-B: stochastic encoders (a diagonal Gaussian per input, sampled
//! with the reparameterisation trick), the Q-network, the VAE decoders and the bilinear critic
//! of the InfoNCE bounds.
//!
//! # A leading seed axis
//!
//! Every network holds the networks of S independent agents (seeds) at once: every parameter
//! has a leading axis of S, and every input and output a leading axis of S, [S, rows, …]. Seed
//! s's rows meet only seed s's parameters: each layer is one batched matmul over the seed
//! axis, so a group of seeds costs the tensor operations of one agent, each S times larger.
//! The update of these small networks at batch 32 is bound by the number of operations, not
//! by their size (docs/performance.md), so S seeds in one computation run much faster than
//! S agents one after another. One agent is S = 1.
//!
//! Initialisation is PyTorch's and burn's default — weights and biases uniform in
//! ±1/√fan_in — drawn for each seed from that seed's own generator ([`Init`]), layer by
//! layer, so that a seed's initial weights are the same whichever group it is trained in.

use burn::module::{Module, Param};
use burn::tensor::activation::{relu, softplus};
use burn::tensor::{Device, Int, Tensor, TensorData};
use pigoal_envs::{ImageShape, InputForm};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::torso_op;
use crate::work::matmul;

/// Hidden width of every MLP layer and of the image features.
pub const HIDDEN: usize = 256;
/// The smallest image side the convolutional torso accepts.
pub const MIN_IMAGE_SIDE: usize = 36;
/// Floor of σ, so the KL term and the log-density stay finite.
const MIN_STD: f64 = 1e-4;
/// The side of the torso's first convolution kernel (the Nature CNN's 8×8).
const FIRST_KERNEL: usize = 8;
/// The stream of the initialisation generators, apart from every other use of a seed.
const INIT_STREAM: u64 = 0x1A17_5EED;

/// The generators of a group's initial weights, one per seed.
pub struct Init {
    generators: Vec<ChaCha8Rng>,
    device: Device,
}

impl Init {
    /// One generator per seed of `seeds`, for parameters on `device`.
    pub fn new(seeds: &[u64], device: &Device) -> Self {
        assert!(!seeds.is_empty(), "a group has at least one seed");
        let generators = seeds
            .iter()
            .map(|&seed| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(INIT_STREAM);
                rng
            })
            .collect();
        Self { generators, device: device.clone() }
    }

    pub fn seeds(&self) -> usize {
        self.generators.len()
    }

    pub fn device(&self) -> &Device {
        &self.device
    }

    /// [S, shape…] uniform in ±`bound`, each seed's slice from its own generator.
    fn uniform<const D: usize>(&mut self, shape: [usize; D], bound: f32) -> Param<Tensor<D>> {
        let per_seed: usize = shape[1..].iter().product();
        let values: Vec<f32> = self
            .generators
            .iter_mut()
            .flat_map(|rng| (0..per_seed).map(|_| rng.random_range(-bound..bound)).collect::<Vec<_>>())
            .collect();
        Param::from_tensor(Tensor::from_data(TensorData::new(values, shape), &self.device))
    }

    /// The same `matrix` for every seed, [S, rows, cols].
    fn repeated(&self, matrix: Tensor<2>) -> Param<Tensor<3>> {
        Param::from_tensor(matrix.unsqueeze_dim::<3>(0).repeat_dim(0, self.seeds()))
    }
}

/// A batch of diagonal Gaussians N(μ, σ) over R^{d_z}, [S, rows, d_z] each.
#[derive(Clone, Debug)]
pub struct Gaussian {
    pub mean: Tensor<3>,
    pub std: Tensor<3>,
}

impl Gaussian {
    /// z = μ + σ ⊙ ε with ε ~ N(0, I) given: the reparameterisation trick.
    pub fn sample(&self, noise: Tensor<3>) -> Tensor<3> {
        self.mean.clone() + self.std.clone() * noise
    }

    /// Every seed's `len` Gaussians from row `start` on.
    pub fn rows(&self, start: usize, len: usize) -> Gaussian {
        Gaussian {
            mean: self.mean.clone().narrow(1, start, len),
            std: self.std.clone().narrow(1, start, len),
        }
    }
}

/// One linear layer per seed: y = x W_s + b_s on seed s's rows. W_s is [in, out] as in burn's
/// `Linear` (and so in checkpoints).
#[derive(Module, Debug)]
pub struct Linear {
    weight: Param<Tensor<3>>,
    bias: Param<Tensor<2>>,
}

impl Linear {
    pub fn new(inputs: usize, outputs: usize, init: &mut Init) -> Self {
        let bound = 1.0 / (inputs as f32).sqrt();
        let seeds = init.seeds();
        Self {
            weight: init.uniform([seeds, inputs, outputs], bound),
            bias: init.uniform([seeds, outputs], bound),
        }
    }

    /// `x`: [S, rows, in] → [S, rows, out].
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        matmul(x, self.weight.val()) + self.bias.val().unsqueeze_dim(1)
    }
}

/// The DQN ("Nature") convolutional torso: 32 8×8/4, 64 4×4/2, 64 3×3/1, then a linear layer.
#[derive(Module, Debug)]
pub struct ConvTorso {
    conv1: Conv,
    conv2: Conv,
    conv3: Conv,
    linear: Linear,
    height: usize,
    width: usize,
    channels: usize,
}

impl ConvTorso {
    pub fn new(shape: ImageShape, init: &mut Init) -> Self {
        let out = |side: usize| ((side - FIRST_KERNEL) / 4 + 1 - 4) / 2 + 1 - 2;
        Self {
            conv1: Conv::new([shape.channels, 32], FIRST_KERNEL, 4, init),
            conv2: Conv::new([32, 64], 4, 2, init),
            conv3: Conv::new([64, 64], 3, 1, init),
            linear: Linear::new(64 * out(shape.height) * out(shape.width), HIDDEN, init),
            height: shape.height,
            width: shape.width,
            channels: shape.channels,
        }
    }

    /// `pixels`: [S, rows, H·W·C] in [0, 1], channels last.
    pub fn forward(&self, pixels: Tensor<3>) -> Tensor<3> {
        let [seeds, rows, _] = pixels.dims();
        let patches = self.conv1.patches(pixels, self.input());
        self.forward_from_first_patches(patches, seeds, rows)
    }

    /// The torso on the first convolution's patches of `rows` inputs per seed, as
    /// [`FirstPatches::of`] cuts them from input values. The feature maps stay channels last
    /// (NHWC) from layer to layer, which each layer's patch gather reads as it is; only the
    /// last is put in NCHW order, the order of the linear layer's inputs (PyTorch's flatten).
    pub fn forward_from_first_patches(&self, patches: Tensor<3>, seeds: usize, rows: usize) -> Tensor<3> {
        let (x, plane) = match self.fused(patches.clone(), seeds, rows) {
            Some(fused) => fused,
            None => self.composed(patches, seeds, rows),
        };
        let positions = plane.height * plane.width;
        let nchw = if positions == 1 {
            x
        } else {
            let [_, _, len] = x.dims();
            x.reshape([seeds * rows, positions, len / positions]).swap_dims(1, 2).reshape([seeds, rows, len])
        };
        relu(self.linear.forward(nchw))
    }

    /// The three convolutions and their ReLUs as one operation of burn-flex
    /// ([`crate::torso_op`]); `None` on other backends, and for colour images (the operation
    /// orders a patch's values kernel row, kernel column, channel, the first layer's patches
    /// channel first: equal orders for one channel only).
    fn fused(&self, patches: Tensor<3>, seeds: usize, rows: usize) -> Option<(Tensor<3>, Plane)> {
        if self.channels > 1 {
            return None;
        }
        let first = self.first_patches();
        let planes = [self.input(), first.output()];
        let layer = |conv: &Conv, input: Plane| {
            let [_, out_channels, channels, kernel, _] = conv.weight.dims();
            torso_op::Layer {
                channels,
                out_channels,
                kernel,
                stride: conv.stride,
                input: [input.height, input.width],
            }
        };
        let layer1 = layer(&self.conv1, planes[0]);
        let layer2 = layer(&self.conv2, planes[1]);
        let [height, width] = layer2.output();
        let layer3 = layer(&self.conv3, Plane { height, width });
        let [height, width] = layer3.output();
        let shape = torso_op::TorsoShape { layers: [layer1, layer2, layer3], seeds, rows };
        let convs = [&self.conv1, &self.conv2, &self.conv3];
        let output =
            torso_op::conv_torso(shape, patches, convs.map(|c| c.weight.val()), convs.map(|c| c.bias.val()))?;
        Some((output, Plane { height, width }))
    }

    /// The three convolutions and their ReLUs composed of burn's operations, channels last.
    fn composed(&self, patches: Tensor<3>, seeds: usize, rows: usize) -> (Tensor<3>, Plane) {
        let first = self.first_patches();
        let x = self.conv1.apply(patches, seeds, rows);
        let (x, plane) = self.conv2.forward(relu(x), first.output());
        let (x, plane) = self.conv3.forward(relu(x), plane);
        (relu(x), plane)
    }

    /// How the first convolution cuts its input into patches.
    pub fn first_patches(&self) -> FirstPatches {
        FirstPatches { input: self.input(), channels: self.channels, stride: self.conv1.stride }
    }

    fn input(&self) -> Plane {
        Plane { height: self.height, width: self.width }
    }
}

/// The patches of a torso's first convolution, whose input is data (pixels, never a gradient's
/// way): cut from the input values on the host, once per batch of inputs however many encoders
/// read them ([`crate::inputs::Inputs::encode`]), by copying runs of [`FIRST_KERNEL`] values (a length known when
/// compiled, so each run copies without a call), where the
/// gather of [`Conv::patches`] reads an index per value (the gather and its index arithmetic
/// took about a tenth of a DQN round). The same values in the same order as that gather.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FirstPatches {
    input: Plane,
    channels: usize,
    stride: usize,
}

impl FirstPatches {
    /// The patches of `values` (`seeds` blocks of `rows` images, row-major, channels last) as
    /// [S, rows·positions, C·k·k], each patch channel by channel.
    pub fn of(&self, values: &[f32], seeds: usize, rows: usize, device: &Device) -> Tensor<3> {
        let image = self.input.height * self.input.width * self.channels;
        assert_eq!(values.len(), seeds * rows * image, "{seeds}×{rows} images of {image} values");
        let runs = patch_runs(self.input, FIRST_KERNEL, self.stride);
        let patch = self.channels * FIRST_KERNEL * FIRST_KERNEL;
        let positions = runs.len() / FIRST_KERNEL;
        let mut patches = Vec::with_capacity(seeds * rows * positions * patch);
        for image_values in values.chunks_exact(image) {
            if self.channels == 1 {
                for &start in &runs {
                    let run: &[f32; FIRST_KERNEL] =
                        image_values[start..][..FIRST_KERNEL].try_into().expect("a run");
                    patches.extend_from_slice(run);
                }
            } else {
                for position in runs.chunks_exact(FIRST_KERNEL) {
                    for c in 0..self.channels {
                        for &start in position {
                            let pixels = start..start + FIRST_KERNEL;
                            patches.extend(pixels.map(|pixel| image_values[pixel * self.channels + c]));
                        }
                    }
                }
            }
        }
        Tensor::from_data(TensorData::new(patches, [seeds, rows * positions, patch]), device)
    }

    fn output(&self) -> Plane {
        self.input.convolved(FIRST_KERNEL, self.stride)
    }
}

/// Where each run of `kernel` contiguous values of a single-channel image's im2col patches
/// starts: position by position (row-major), kernel row by kernel row.
fn patch_runs(input: Plane, kernel: usize, stride: usize) -> Vec<usize> {
    let output = input.convolved(kernel, stride);
    let mut starts = Vec::with_capacity(output.height * output.width * kernel);
    for oy in 0..output.height {
        for ox in 0..output.width {
            for ky in 0..kernel {
                starts.push((oy * stride + ky) * input.width + ox * stride);
            }
        }
    }
    starts
}

/// The side lengths of one sample's feature maps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Plane {
    height: usize,
    width: usize,
}

impl Plane {
    /// The plane a valid convolution of `kernel` and `stride` makes of this one.
    fn convolved(self, kernel: usize, stride: usize) -> Plane {
        Plane { height: (self.height - kernel) / stride + 1, width: (self.width - kernel) / stride + 1 }
    }
}

/// A valid (unpadded) square convolution per seed, weight [S, out, in, k, k] (burn's and
/// PyTorch's [out, in, k, k] per seed), computed as im2col and one batched matmul: the
/// patches are gathered by a precomputed index, so that the backward pass is one matmul for
/// the weights and a scatter-add for the input. burn-flex's direct convolutions took 40% of
/// a DQN run's time on these small images (perf), more than all its matmuls; this is
/// matmul-bound.
#[derive(Module, Debug)]
pub struct Conv {
    weight: Param<Tensor<5>>,
    bias: Param<Tensor<2>>,
    stride: usize,
}

impl Conv {
    fn new([channels, out_channels]: [usize; 2], kernel: usize, stride: usize, init: &mut Init) -> Self {
        let bound = 1.0 / ((channels * kernel * kernel) as f32).sqrt();
        let seeds = init.seeds();
        Self {
            weight: init.uniform([seeds, out_channels, channels, kernel, kernel], bound),
            bias: init.uniform([seeds, out_channels], bound),
            stride,
        }
    }

    fn kernel(&self) -> usize {
        self.weight.dims()[3]
    }

    /// `x`: [S, rows, H·W·C] (channels last per row) → [S, rows, H'·W'·out], channels last.
    fn forward(&self, x: Tensor<3>, input: Plane) -> (Tensor<3>, Plane) {
        let [seeds, rows, _] = x.dims();
        let output = input.convolved(self.kernel(), self.stride);
        (self.apply(self.patches(x, input), seeds, rows), output)
    }

    /// im2col of `x` ([S, rows, H·W·C], channels last): [S, rows·positions, C·k·k], each patch
    /// in the weight's order (channel, kernel row, kernel column), by a gather along the rows
    /// of a 2-D view, whose backward pass is a scatter-add.
    fn patches(&self, x: Tensor<3>, input: Plane) -> Tensor<3> {
        let [seeds, rows, input_len] = x.dims();
        let [_, _, channels, kernel, _] = self.weight.dims();
        let (stride, output) = (self.stride, input.convolved(kernel, self.stride));
        let mut index = Vec::with_capacity(output.height * output.width * channels * kernel * kernel);
        for oy in 0..output.height {
            for ox in 0..output.width {
                for c in 0..channels {
                    for ky in 0..kernel {
                        let row = (oy * stride + ky) * input.width + ox * stride;
                        index.extend((row..row + kernel).map(|position| (position * channels + c) as i64));
                    }
                }
            }
        }
        let (len, patch) = (index.len(), channels * kernel * kernel);
        let index = Tensor::<1, Int>::from_data(TensorData::new(index, [len]), &x.device());
        // A 2-D select: burn-flex gathers along the last axis of a 2-D tensor by rows, but of a
        // 3-D one element by element, with index arithmetic per element (4× slower in all).
        x.reshape([seeds * rows, input_len]).select(1, index).reshape([seeds, rows * (len / patch), patch])
    }

    /// The convolution of `patches` ([S, rows·positions, C·k·k]): [S, rows, positions·out],
    /// channels last.
    fn apply(&self, patches: Tensor<3>, seeds: usize, rows: usize) -> Tensor<3> {
        let [_, out_channels, channels, kernel, _] = self.weight.dims();
        let weight =
            self.weight.val().reshape([seeds, out_channels, channels * kernel * kernel]).swap_dims(1, 2);
        let y = matmul(patches, weight) + self.bias.val().unsqueeze_dim(1);
        let [_, len, _] = y.dims();
        y.reshape([seeds, rows, len / rows * out_channels])
    }
}

/// Two hidden layers for vector inputs (sentence embeddings, state vectors).
#[derive(Module, Debug)]
pub struct MlpTorso {
    layer1: Linear,
    layer2: Linear,
}

impl MlpTorso {
    pub fn new(dim: usize, init: &mut Init) -> Self {
        Self { layer1: Linear::new(dim, HIDDEN, init), layer2: Linear::new(HIDDEN, HIDDEN, init) }
    }

    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        relu(self.layer2.forward(relu(self.layer1.forward(x))))
    }
}

/// The trunk for the input's form: convolutional for images, an MLP for vectors.
#[derive(Module, Debug)]
#[allow(clippy::large_enum_variant)] // one per encoder, built once: boxing would buy nothing
pub enum Torso {
    Conv(ConvTorso),
    Mlp(MlpTorso),
}

impl Torso {
    pub fn new(form: InputForm, init: &mut Init) -> Self {
        match form {
            InputForm::Image(shape) => Torso::Conv(ConvTorso::new(shape, init)),
            InputForm::Vector { dim } => Torso::Mlp(MlpTorso::new(dim, init)),
        }
    }

    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        match self {
            Torso::Conv(torso) => torso.forward(x),
            Torso::Mlp(torso) => torso.forward(x),
        }
    }
}

/// A stochastic encoder: input → [μ, σ] with σ = softplus(·) + 1e-4 (section III-B).
#[derive(Module, Debug)]
pub struct GaussianEncoder {
    torso: Torso,
    head: Linear,
    latent_dim: usize,
}

impl GaussianEncoder {
    pub fn new(input: InputForm, latent_dim: usize, init: &mut Init) -> Self {
        Self { torso: Torso::new(input, init), head: Linear::new(HIDDEN, 2 * latent_dim, init), latent_dim }
    }

    /// `x`: [S, rows, input] → N(μ, σ) of [S, rows, d_z].
    pub fn forward(&self, x: Tensor<3>) -> Gaussian {
        self.head_of(self.torso.forward(x))
    }

    /// d_z, the dimension of the representation.
    pub fn latent_dim(&self) -> usize {
        self.latent_dim
    }

    /// How a convolutional torso's first layer cuts its input; `None` for an MLP.
    pub fn first_patches(&self) -> Option<FirstPatches> {
        match &self.torso {
            Torso::Conv(torso) => Some(torso.first_patches()),
            Torso::Mlp(_) => None,
        }
    }

    /// The torso's features of `x` ([S, rows, input] → [S, rows, HIDDEN]), for
    /// [`Self::head_of`] or [`Self::mean_of`].
    pub fn features(&self, x: Tensor<3>) -> Tensor<3> {
        self.torso.forward(x)
    }

    /// The torso's features of `rows` images per seed given as its first convolution's
    /// `patches` ([`FirstPatches::of`]); only for a convolutional torso.
    pub fn features_from_first_patches(&self, patches: Tensor<3>, seeds: usize, rows: usize) -> Tensor<3> {
        let Torso::Conv(torso) = &self.torso else { panic!("an MLP torso has no patches") };
        torso.forward_from_first_patches(patches, seeds, rows)
    }

    /// N(μ, σ) of the torso's `features`.
    pub fn head_of(&self, features: Tensor<3>) -> Gaussian {
        let out = self.head.forward(features);
        let mean = out.clone().narrow(2, 0, self.latent_dim);
        let std = softplus(out.narrow(2, self.latent_dim, self.latent_dim), 1.0).add_scalar(MIN_STD);
        Gaussian { mean, std }
    }

    /// μ alone of the torso's `features`: what [`Self::head_of`] gives as the mean, without
    /// computing σ.
    pub fn mean_of(&self, features: Tensor<3>) -> Tensor<3> {
        self.head.forward(features).narrow(2, 0, self.latent_dim)
    }
}

/// Q(z_s, z) for every action: an MLP on the concatenated state and goal representations.
#[derive(Module, Debug)]
pub struct QNetwork {
    hidden: Linear,
    out: Linear,
}

impl QNetwork {
    pub fn new(latent_dim: usize, num_actions: usize, init: &mut Init) -> Self {
        Self {
            hidden: Linear::new(2 * latent_dim, HIDDEN, init),
            out: Linear::new(HIDDEN, num_actions, init),
        }
    }

    /// [S, rows, d_z] twice → [S, rows, actions].
    pub fn forward(&self, state: Tensor<3>, goal: Tensor<3>) -> Tensor<3> {
        self.out.forward(relu(self.hidden.forward(Tensor::cat(vec![state, goal], 2))))
    }
}

/// Reconstructs a goal input from its representation (VAE baseline): an MLP to the input's
/// size, with a sigmoid for pixels in [0, 1].
#[derive(Module, Debug)]
pub struct Decoder {
    hidden1: Linear,
    hidden2: Linear,
    out: Linear,
    pixels: bool,
}

impl Decoder {
    pub fn new(latent_dim: usize, output: InputForm, init: &mut Init) -> Self {
        Self {
            hidden1: Linear::new(latent_dim, HIDDEN, init),
            hidden2: Linear::new(HIDDEN, 2 * HIDDEN, init),
            out: Linear::new(2 * HIDDEN, output.len(), init),
            pixels: matches!(output, InputForm::Image(_)),
        }
    }

    pub fn forward(&self, z: Tensor<3>) -> Tensor<3> {
        let out = self.out.forward(relu(self.hidden2.forward(relu(self.hidden1.forward(z)))));
        if self.pixels { burn::tensor::activation::sigmoid(out) } else { out }
    }
}

/// The bilinear critic f(a, b) = aᵀ W b of CURL, scoring every anchor against every candidate.
#[derive(Module, Debug)]
pub struct BilinearCritic {
    weight: Param<Tensor<3>>,
}

impl BilinearCritic {
    /// W starts as the identity, so the first scores are plain dot products.
    pub fn new(latent_dim: usize, init: &mut Init) -> Self {
        Self { weight: init.repeated(Tensor::eye(latent_dim, init.device())) }
    }

    /// Scores [S, batch, batch]: entry (s, i, j) = a_iᵀ W_s b_j of seed s's rows.
    pub fn scores(&self, anchors: Tensor<3>, candidates: Tensor<3>) -> Tensor<3> {
        matmul(matmul(anchors, self.weight.val()), candidates.swap_dims(1, 2))
    }
}

#[cfg(test)]
mod tests {
    use burn::nn::conv::Conv2dConfig;

    use super::*;

    fn images(seeds: usize, rows: usize, shape: ImageShape, device: &Device) -> Tensor<3> {
        let len = seeds * rows * shape.len();
        let values: Vec<f32> = (0..len).map(|i| ((i * 7919) % 256) as f32 / 255.0).collect();
        Tensor::from_data(TensorData::new(values, [seeds, rows, shape.len()]), device)
    }

    fn max_difference<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> f32 {
        (a - b).abs().max().into_scalar::<f32>()
    }

    /// Seed 7 trained beside seeds 3 and 9 starts from the weights it has alone, and computes
    /// the same outputs and the same gradients, bit for bit.
    #[test]
    fn a_seed_in_a_group_computes_what_it_computes_alone() {
        let device = Device::flex().autodiff();
        let shape = ImageShape::new(40, 36);
        let group = GaussianEncoder::new(InputForm::Image(shape), 8, &mut Init::new(&[3, 7, 9], &device));
        let alone = GaussianEncoder::new(InputForm::Image(shape), 8, &mut Init::new(&[7], &device));
        let inputs = images(3, 5, shape, &device);
        let (ours, theirs) = (group.forward(inputs.clone()), alone.forward(inputs.narrow(0, 1, 1)));
        let bits = |t: Tensor<3>| t.into_data().iter::<f32>().map(f32::to_bits).collect::<Vec<_>>();
        assert_eq!(bits(ours.mean.clone().narrow(0, 1, 1)), bits(theirs.mean.clone()));
        assert_eq!(bits(ours.std.clone().narrow(0, 1, 1)), bits(theirs.std.clone()));
        let (group_grads, alone_grads) =
            ((ours.mean + ours.std).sum().backward(), (theirs.mean + theirs.std).sum().backward());
        let Torso::Conv(group_torso) = &group.torso else { unreachable!() };
        let Torso::Conv(alone_torso) = &alone.torso else { unreachable!() };
        for (ours, theirs) in [
            (&group_torso.conv1.weight, &alone_torso.conv1.weight),
            (&group_torso.conv3.weight, &alone_torso.conv3.weight),
        ] {
            let ours = ours.grad(&group_grads).unwrap().narrow(0, 1, 1);
            let theirs = theirs.grad(&alone_grads).unwrap();
            let bits = |t: Tensor<5>| t.into_data().iter::<f32>().map(f32::to_bits).collect::<Vec<_>>();
            assert_eq!(bits(ours), bits(theirs));
        }
        let head = |e: &GaussianEncoder, g: &burn::tensor::Gradients| e.head.weight.grad(g).unwrap();
        assert_eq!(bits(head(&group, &group_grads).narrow(0, 1, 1)), bits(head(&alone, &alone_grads)));
    }

    /// The first layer's patches cut on the host are the gather's, bit for bit, and so is the
    /// torso's output from them: for grey images and for colour ones.
    #[test]
    fn first_patches_cut_on_the_host_are_the_gathers() {
        let device = Device::flex();
        for shape in [ImageShape::new(48, 40), ImageShape::with_channels(48, 40, 3)] {
            let torso = ConvTorso::new(shape, &mut Init::new(&[1, 2], &device));
            let pixels = images(2, 3, shape, &device);
            let values = pixels.clone().into_data().try_to_vec::<f32>().unwrap();
            let bits = |t: Tensor<3>| t.into_data().iter::<f32>().map(f32::to_bits).collect::<Vec<_>>();
            let host = torso.first_patches().of(&values, 2, 3, &device);
            assert_eq!(host.dims(), [2, 3 * 11 * 9, 64 * shape.channels]);
            assert_eq!(bits(host.clone()), bits(torso.conv1.patches(pixels.clone(), torso.input())));
            assert_eq!(bits(torso.forward_from_first_patches(host, 2, 3)), bits(torso.forward(pixels)));
        }
    }

    /// burn's own `Conv2d` and ReLU layers and a linear layer with one seed's weights, on NCHW
    /// maps as in PyTorch; and the gradients of a weighted sum of its outputs.
    fn burns_torso(
        torso: &ConvTorso,
        seed: usize,
        pixels: Tensor<3>,
        shape: ImageShape,
    ) -> (Tensor<2>, Vec<Tensor<2>>) {
        let of_seed =
            |p: &Param<Tensor<5>>| p.val().narrow(0, seed, 1).squeeze_dim::<4>(0).detach().require_grad();
        let conv = |layer: &Conv| {
            let [_, out, channels, kernel, _] = layer.weight.dims();
            let mut conv = Conv2dConfig::new([channels, out], [kernel, kernel])
                .with_stride([layer.stride, layer.stride])
                .init(&pixels.device());
            conv.weight = Param::from_tensor(of_seed(&layer.weight));
            let bias = layer.bias.val().narrow(0, seed, 1).squeeze_dim::<1>(0).detach().require_grad();
            conv.bias = Some(Param::from_tensor(bias));
            conv
        };
        let (conv1, conv2, conv3) = (conv(&torso.conv1), conv(&torso.conv2), conv(&torso.conv3));
        let weight = torso.linear.weight.val().narrow(0, seed, 1).squeeze_dim::<2>(0).detach().require_grad();
        let bias = torso.linear.bias.val().narrow(0, seed, 1).detach();
        let [_, rows, _] = pixels.dims();
        let x = pixels
            .narrow(0, seed, 1)
            .reshape([rows, shape.height, shape.width, shape.channels])
            .permute([0, 3, 1, 2]);
        let x = relu(conv3.forward(relu(conv2.forward(relu(conv1.forward(x))))));
        let [_, channels, height, width] = x.dims();
        let out = relu(x.reshape([rows, channels * height * width]).matmul(weight.clone()) + bias);
        let grads = (loss_weights(rows, &out.device()) * out.clone()).sum().backward();
        let flat = |t: Tensor<4>| {
            let [out, ..] = t.dims();
            t.reshape([out as i32, -1])
        };
        let gradients = vec![
            flat(conv1.weight.grad(&grads).unwrap()),
            flat(conv2.weight.grad(&grads).unwrap()),
            flat(conv3.weight.grad(&grads).unwrap()),
            weight.grad(&grads).unwrap(),
        ];
        (out.inner(), gradients)
    }

    /// Weights of the rows and features of a test loss, so that every output's gradient differs.
    fn loss_weights(rows: usize, device: &Device) -> Tensor<2> {
        let values = (0..rows * HIDDEN).map(|i| ((i * 37) % 11) as f32 / 5.0 - 1.0).collect();
        Tensor::from_data(TensorData::new(values, [rows, HIDDEN]), device)
    }

    /// The torso (host patches, channels-last maps, gathers in the weights' order) computes
    /// what burn's `Conv2d` layers compute on NCHW maps, forward and backward, for a seed of a
    /// group: on 48×40 images, where every layer's output has several positions, on 36×36
    /// ones (the `small` presets), where the last convolution's has one, and on 36×36 colour
    /// images (three channels, stored channels last).
    #[test]
    fn the_torso_computes_burns_conv2d_layers_forward_and_backward() {
        let device = Device::flex().autodiff();
        for shape in [ImageShape::new(48, 40), ImageShape::new(36, 36), ImageShape::with_channels(36, 36, 3)]
        {
            let torso = ConvTorso::new(shape, &mut Init::new(&[1, 2], &device));
            let pixels = images(2, 3, shape, &device);
            let ours = torso.forward(pixels.clone());
            let weights = loss_weights(3, &device).unsqueeze_dim::<3>(0).repeat_dim(0, 2);
            let grads = (weights * ours.clone()).sum().backward();
            let (theirs, their_gradients) = burns_torso(&torso, 1, pixels, shape);
            let ours = ours.narrow(0, 1, 1).squeeze_dim::<2>(0).inner();
            assert!(max_difference(ours, theirs) < 1e-5, "{shape:?}: outputs differ");
            let conv_gradient = |conv: &Conv| {
                let gradient = conv.weight.grad(&grads).unwrap().narrow(0, 1, 1);
                let [_, out, ..] = gradient.dims();
                gradient.reshape([out as i32, -1])
            };
            let linear = torso.linear.weight.grad(&grads).unwrap().narrow(0, 1, 1).squeeze_dim::<2>(0);
            let ours = [
                conv_gradient(&torso.conv1),
                conv_gradient(&torso.conv2),
                conv_gradient(&torso.conv3),
                linear,
            ];
            for (layer, (ours, theirs)) in ours.into_iter().zip(their_gradients).enumerate() {
                let scale = theirs.clone().abs().max().into_scalar::<f32>().max(1.0);
                let difference = max_difference(ours, theirs);
                assert!(
                    difference <= 1e-5 * scale,
                    "{shape:?}, layer {layer}: gradients differ by {difference}"
                );
            }
        }
    }

    /// The torso's one operation on burn-flex ([`crate::torso_op`]) computes what burn's
    /// composed operations compute: the features, and every convolution's weight and bias
    /// gradients, for each seed of a group; and the same features outside the autodiff graph.
    #[test]
    fn the_fused_torso_computes_the_composed_operations_forward_and_backward() {
        let device = Device::flex().autodiff();
        for shape in [ImageShape::new(48, 40), ImageShape::new(36, 36)] {
            let torso = ConvTorso::new(shape, &mut Init::new(&[1, 2], &device));
            let pixels = images(2, 3, shape, &device);
            let patches = torso.conv1.patches(pixels, torso.input());
            let (fused, _) = torso.fused(patches.clone(), 2, 3).expect("flex runs the fused operation");
            let (composed, _) = torso.composed(patches.clone(), 2, 3);
            assert!(max_difference(fused.clone(), composed.clone()) < 1e-5, "{shape:?}: features differ");
            let [_, _, len] = fused.dims();
            let weights = Tensor::<3>::from_data(
                TensorData::new(
                    (0..2 * 3 * len).map(|i| ((i * 37) % 11) as f32 / 5.0 - 1.0).collect(),
                    [2, 3, len],
                ),
                &device,
            );
            let fused_grads = (fused * weights.clone()).sum().backward();
            let composed_grads = (composed * weights).sum().backward();
            for (layer, conv) in [&torso.conv1, &torso.conv2, &torso.conv3].into_iter().enumerate() {
                let ours = conv.weight.grad(&fused_grads).unwrap();
                let theirs = conv.weight.grad(&composed_grads).unwrap();
                let scale = theirs.clone().abs().max().into_scalar::<f32>().max(1.0);
                assert!(
                    max_difference(ours, theirs) <= 1e-5 * scale,
                    "{shape:?}, layer {layer}: weight gradients differ"
                );
                let ours = conv.bias.grad(&fused_grads).unwrap();
                let theirs = conv.bias.grad(&composed_grads).unwrap();
                let scale = theirs.clone().abs().max().into_scalar::<f32>().max(1.0);
                assert!(
                    max_difference(ours, theirs) <= 1e-5 * scale,
                    "{shape:?}, layer {layer}: bias gradients differ"
                );
            }
            let inference = torso.valid();
            let (untracked, _) = inference.fused(patches.clone().inner(), 2, 3).expect("flex");
            let (composed, _) = inference.composed(patches.inner(), 2, 3);
            assert!(max_difference(untracked, composed) < 1e-5, "{shape:?}: untracked features differ");
        }
    }

    #[test]
    fn the_convolution_by_matmul_equals_burns_conv2d() {
        let device = Device::flex();
        // Not square, so that a height mixed up with a width shows; two seeds.
        let shape = ImageShape::new(48, 40);
        let torso = ConvTorso::new(shape, &mut Init::new(&[1, 2], &device));
        let pixels = images(2, 3, shape, &device);
        let (ours, _) = torso.conv1.forward(pixels.clone(), Plane { height: 48, width: 40 });
        let mut conv = Conv2dConfig::new([1, 32], [8, 8]).with_stride([4, 4]).init(&device);
        conv.weight = Param::from_tensor(torso.conv1.weight.val().narrow(0, 1, 1).squeeze_dim::<4>(0));
        conv.bias = Some(Param::from_tensor(torso.conv1.bias.val().narrow(0, 1, 1).squeeze_dim::<1>(0)));
        let burns = conv.forward(pixels.narrow(0, 1, 1).reshape([3, 1, 48, 40]));
        let [_, _, height, width] = burns.dims();
        let ours = ours.narrow(0, 1, 1).reshape([3, height, width, 32]).permute([0, 3, 1, 2]);
        assert!(max_difference(ours, burns) < 1e-5, "channels last: position by position");
        assert_eq!(torso.conv1.weight.val().dims(), [2, 32, 1, 8, 8], "a seed's weight keeps Conv2d's shape");
    }
}
