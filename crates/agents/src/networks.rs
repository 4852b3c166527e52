//! The networks of section III-B: stochastic encoders (a diagonal Gaussian per input, sampled
//! with the reparameterisation trick), the Q-network, the VAE decoders and the bilinear critic
//! of the InfoNCE bounds.
//!
//! Initialisation is burn's default, which equals PyTorch's: Kaiming-uniform weights and biases
//! in ±1/√fan_in, so results are comparable with a PyTorch implementation of the same agent.

use burn::module::{Module, Param};
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::{relu, softplus};
use burn::tensor::{Device, Int, Tensor, TensorData};
use pigoal_envs::{GoalForm, ImageShape};

/// Hidden width of every MLP layer and of the image features.
pub const HIDDEN: usize = 256;
/// The smallest image side the convolutional torso accepts.
pub const MIN_IMAGE_SIDE: usize = 36;
/// Floor of σ, so the KL term and the log-density stay finite.
const MIN_STD: f64 = 1e-4;

/// A batch of diagonal Gaussians N(μ, σ) over R^{d_z}.
#[derive(Clone, Debug)]
pub struct Gaussian {
    pub mean: Tensor<2>,
    pub std: Tensor<2>,
}

impl Gaussian {
    /// z = μ + σ ⊙ ε with ε ~ N(0, I) given: the reparameterisation trick.
    pub fn sample(&self, noise: Tensor<2>) -> Tensor<2> {
        self.mean.clone() + self.std.clone() * noise
    }

    /// The `len` Gaussians from row `start` on.
    pub fn rows(&self, start: usize, len: usize) -> Gaussian {
        Gaussian {
            mean: self.mean.clone().narrow(0, start, len),
            std: self.std.clone().narrow(0, start, len),
        }
    }
}

/// The DQN ("Nature") convolutional torso: 32 8×8/4, 64 4×4/2, 64 3×3/1, then a linear layer.
#[derive(Module, Debug)]
pub struct ConvTorso {
    conv1: Conv2d,
    conv2: Conv2d,
    conv3: Conv2d,
    linear: Linear,
    height: usize,
    width: usize,
}

impl ConvTorso {
    pub fn new(shape: ImageShape, device: &Device) -> Self {
        let out = |side: usize| ((side - 8) / 4 + 1 - 4) / 2 + 1 - 2;
        Self {
            conv1: Conv2dConfig::new([1, 32], [8, 8]).with_stride([4, 4]).init(device),
            conv2: Conv2dConfig::new([32, 64], [4, 4]).with_stride([2, 2]).init(device),
            conv3: Conv2dConfig::new([64, 64], [3, 3]).init(device),
            linear: LinearConfig::new(64 * out(shape.height) * out(shape.width), HIDDEN).init(device),
            height: shape.height,
            width: shape.width,
        }
    }

    /// `pixels`: [batch, H·W] in [0, 1].
    pub fn forward(&self, pixels: Tensor<2>) -> Tensor<2> {
        let input = Plane { height: self.height, width: self.width };
        let (x, plane) = conv_by_matmul(&self.conv1, pixels, input);
        let (x, plane) = conv_by_matmul(&self.conv2, relu(x), plane);
        let (x, _) = conv_by_matmul(&self.conv3, relu(x), plane);
        relu(self.linear.forward(relu(x)))
    }
}

/// The side lengths of one sample's feature maps, stored flat in NCHW order.
#[derive(Clone, Copy, Debug)]
struct Plane {
    height: usize,
    width: usize,
}

/// `conv`'s valid (unpadded) convolution of the flat NCHW rows `x`, as im2col and one matmul:
/// the patches are gathered by a precomputed index, so that the backward pass is one matmul
/// for the weights and a scatter-add for the input. The same function as `conv.forward`, but
/// matmul-bound: burn-flex's direct convolutions took 40% of a DQN run's time on these small
/// images (perf), more than all its matmuls.
fn conv_by_matmul(conv: &Conv2d, x: Tensor<2>, input: Plane) -> (Tensor<2>, Plane) {
    let [batch, _] = x.dims();
    let [out_channels, channels, kh, kw] = conv.weight.dims();
    let [sy, sx] = conv.stride;
    let output = Plane { height: (input.height - kh) / sy + 1, width: (input.width - kw) / sx + 1 };
    let positions = output.height * output.width;
    let patch = channels * kh * kw;
    let mut index = Vec::with_capacity(positions * patch);
    for oy in 0..output.height {
        for ox in 0..output.width {
            for c in 0..channels {
                for ky in 0..kh {
                    let row = (c * input.height + oy * sy + ky) * input.width + ox * sx;
                    index.extend((row..row + kw).map(|i| i as i64));
                }
            }
        }
    }
    let index = Tensor::<1, Int>::from_data(TensorData::new(index, [positions * patch]), &x.device());
    let patches = x.select(1, index).reshape([batch * positions, patch]);
    let weight = conv.weight.val().reshape([out_channels, patch]).transpose();
    let mut y = patches.matmul(weight);
    if let Some(bias) = &conv.bias {
        y = y + bias.val().unsqueeze_dim(0);
    }
    let nchw = y.reshape([batch, positions, out_channels]).swap_dims(1, 2);
    (nchw.reshape([batch, out_channels * positions]), output)
}

/// Two hidden layers for vector inputs (sentence embeddings).
#[derive(Module, Debug)]
pub struct MlpTorso {
    layer1: Linear,
    layer2: Linear,
}

impl MlpTorso {
    pub fn new(dim: usize, device: &Device) -> Self {
        Self {
            layer1: LinearConfig::new(dim, HIDDEN).init(device),
            layer2: LinearConfig::new(HIDDEN, HIDDEN).init(device),
        }
    }

    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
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
    pub fn new(form: GoalForm, device: &Device) -> Self {
        match form {
            GoalForm::Image(shape) => Torso::Conv(ConvTorso::new(shape, device)),
            GoalForm::Vector { dim } => Torso::Mlp(MlpTorso::new(dim, device)),
        }
    }

    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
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
    pub fn new(input: GoalForm, latent_dim: usize, device: &Device) -> Self {
        Self {
            torso: Torso::new(input, device),
            head: LinearConfig::new(HIDDEN, 2 * latent_dim).init(device),
            latent_dim,
        }
    }

    pub fn forward(&self, x: Tensor<2>) -> Gaussian {
        let out = self.head.forward(self.torso.forward(x));
        let mean = out.clone().narrow(1, 0, self.latent_dim);
        let std = softplus(out.narrow(1, self.latent_dim, self.latent_dim), 1.0).add_scalar(MIN_STD);
        Gaussian { mean, std }
    }
}

/// Q(z_s, z) for every action: an MLP on the concatenated state and goal representations.
#[derive(Module, Debug)]
pub struct QNetwork {
    hidden: Linear,
    out: Linear,
}

impl QNetwork {
    pub fn new(latent_dim: usize, num_actions: usize, device: &Device) -> Self {
        Self {
            hidden: LinearConfig::new(2 * latent_dim, HIDDEN).init(device),
            out: LinearConfig::new(HIDDEN, num_actions).init(device),
        }
    }

    pub fn forward(&self, state: Tensor<2>, goal: Tensor<2>) -> Tensor<2> {
        self.out.forward(relu(self.hidden.forward(Tensor::cat(vec![state, goal], 1))))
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
    pub fn new(latent_dim: usize, output: GoalForm, device: &Device) -> Self {
        Self {
            hidden1: LinearConfig::new(latent_dim, HIDDEN).init(device),
            hidden2: LinearConfig::new(HIDDEN, 2 * HIDDEN).init(device),
            out: LinearConfig::new(2 * HIDDEN, output.len()).init(device),
            pixels: matches!(output, GoalForm::Image(_)),
        }
    }

    pub fn forward(&self, z: Tensor<2>) -> Tensor<2> {
        let out = self.out.forward(relu(self.hidden2.forward(relu(self.hidden1.forward(z)))));
        if self.pixels { burn::tensor::activation::sigmoid(out) } else { out }
    }
}

/// The bilinear critic f(a, b) = aᵀ W b of CURL, scoring every anchor against every candidate.
#[derive(Module, Debug)]
pub struct BilinearCritic {
    weight: Param<Tensor<2>>,
}

impl BilinearCritic {
    /// W starts as the identity, so the first scores are plain dot products.
    pub fn new(latent_dim: usize, device: &Device) -> Self {
        Self { weight: Param::from_tensor(Tensor::eye(latent_dim, device)) }
    }

    /// Scores [batch, batch]: entry (i, j) = a_iᵀ W b_j.
    pub fn scores(&self, anchors: Tensor<2>, candidates: Tensor<2>) -> Tensor<2> {
        anchors.matmul(self.weight.val()).matmul(candidates.transpose())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// burn's own Conv2d layers, for comparison.
    fn by_conv2d(torso: &ConvTorso, pixels: Tensor<2>) -> Tensor<2> {
        let [batch, _] = pixels.dims();
        let x = pixels.reshape([batch, 1, torso.height, torso.width]);
        let x = relu(torso.conv1.forward(x));
        let x = relu(torso.conv2.forward(x));
        let x = relu(torso.conv3.forward(x));
        relu(torso.linear.forward(x.flatten::<2>(1, 3)))
    }

    fn max_difference(a: Tensor<2>, b: Tensor<2>) -> f32 {
        (a - b).abs().max().into_scalar::<f32>()
    }

    #[test]
    fn the_torso_by_matmul_equals_burns_conv2d_forward_and_backward() {
        let device = Device::flex().autodiff();
        // Not square, so that a height mixed up with a width shows.
        let torso = ConvTorso::new(ImageShape { height: 48, width: 40 }, &device);
        let values: Vec<f32> = (0..3 * 48 * 40).map(|i| ((i * 7919) % 256) as f32 / 255.0).collect();
        let pixels = Tensor::<2>::from_data(TensorData::new(values, [3, 48 * 40]), &device);
        let ours = torso.forward(pixels.clone());
        let burns = by_conv2d(&torso, pixels);
        assert!(max_difference(ours.clone(), burns.clone()) < 1e-5);

        let ours = ours.sum().backward();
        let burns = burns.sum().backward();
        for (name, weight) in [("conv1", &torso.conv1.weight), ("conv2", &torso.conv2.weight)] {
            let (a, b) = (weight.grad(&ours).unwrap(), weight.grad(&burns).unwrap());
            let [o, c, h, w] = a.dims();
            let difference = max_difference(a.reshape([o, c * h * w]), b.reshape([o, c * h * w]));
            assert!(difference < 1e-4, "{name}: gradients differ by {difference}");
        }
        assert_eq!(torso.conv1.weight.val().dims(), [32, 1, 8, 8], "the parameters keep Conv2d's shapes");
    }
}
