//! The static description of an environment: what the agent sees and may do.

use serde::{Deserialize, Serialize};

/// Height, width and channels of an image, stored row-major as `u8`, channels last (a grey
/// image has one channel; the benchmarks' are grey).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct ImageShape {
    pub height: usize,
    pub width: usize,
    #[serde(default = "one_channel")]
    pub channels: usize,
}

const fn one_channel() -> usize {
    1
}

impl ImageShape {
    /// A grey image.
    pub const fn new(height: usize, width: usize) -> Self {
        Self { height, width, channels: 1 }
    }

    /// An image of `channels` channels (3 for RGB), channels last.
    pub const fn with_channels(height: usize, width: usize, channels: usize) -> Self {
        Self { height, width, channels }
    }

    /// Number of values (and bytes) of one image: pixels times channels.
    pub const fn len(&self) -> usize {
        self.height * self.width * self.channels
    }

    pub const fn is_grey(&self) -> bool {
        self.channels == 1
    }

    pub const fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl std::fmt::Display for ImageShape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.is_grey() {
            write!(f, "{}x{}", self.height, self.width)
        } else {
            write!(f, "{}x{}x{}", self.height, self.width, self.channels)
        }
    }
}

/// The form of what the agent is given: its observations and its goal inputs (paper, section
/// III-A: s ∈ S, g ∈ R^{d_g}). Images go through the convolutional torso, vectors through the
/// MLP torso.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum InputForm {
    /// An image, grey or colour (the benchmarks' observations; Object Manipulation's goals: the object at
    /// the goal pose in another scene).
    Image(ImageShape),
    /// A vector of `dim` floats (a sentence embedding for the text-goal benchmarks; a user's
    /// own state vector or goal vector).
    Vector { dim: usize },
}

impl InputForm {
    /// Number of scalars in one input: pixels or vector entries.
    pub const fn len(&self) -> usize {
        match self {
            InputForm::Image(shape) => shape.len(),
            InputForm::Vector { dim } => *dim,
        }
    }

    pub const fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Bytes of one input as it is stored: a byte a pixel, four a float.
    pub const fn bytes(&self) -> usize {
        match self {
            InputForm::Image(shape) => shape.len(),
            InputForm::Vector { dim } => 4 * *dim,
        }
    }

    /// The image's shape, for an image form.
    pub const fn image(&self) -> Option<ImageShape> {
        match self {
            InputForm::Image(shape) => Some(*shape),
            InputForm::Vector { .. } => None,
        }
    }
}

impl std::fmt::Display for InputForm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            InputForm::Image(shape) => write!(f, "image {shape}"),
            InputForm::Vector { dim } => write!(f, "vector {dim}"),
        }
    }
}

/// Everything an agent may know about an environment before it acts.
///
/// Deliberately absent: the goal set, its size, and any way to test a goal in a state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct EnvSpec {
    /// Form of the observations: images or vectors.
    pub observation: InputForm,
    /// Form of the goal input.
    pub goal: InputForm,
    /// Number of discrete actions; actions are `0..num_actions`.
    pub num_actions: usize,
    /// Episode length limit T: an episode is truncated after this many steps.
    pub max_steps: usize,
}

/// What one step tells the agent: only whether the *commanded* goal is reached now.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StepOutcome {
    /// The state reached holds the commanded goal: reward 1 and the episode ends (Eq. 1).
    pub reached: bool,
    /// The step limit T ran out before the goal was reached; not a terminal state.
    pub truncated: bool,
}

impl StepOutcome {
    /// The reward of Eq. (1): 1 exactly when the commanded goal is reached.
    pub fn reward(&self) -> f32 {
        if self.reached { 1.0 } else { 0.0 }
    }

    /// The episode is over, by success or by truncation.
    pub fn done(&self) -> bool {
        self.reached || self.truncated
    }
}
