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
use burn::tensor::{Device, Tensor};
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
        let [batch, _] = pixels.dims();
        let x = pixels.reshape([batch, 1, self.height, self.width]);
        let x = relu(self.conv1.forward(x));
        let x = relu(self.conv2.forward(x));
        let x = relu(self.conv3.forward(x));
        relu(self.linear.forward(x.flatten::<2>(1, 3)))
    }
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
