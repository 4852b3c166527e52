//! The static description of an environment: what the agent sees and may do.

use serde::{Deserialize, Serialize};

/// Height and width of a grey image, in pixels, stored row-major as `u8`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct ImageShape {
    pub height: usize,
    pub width: usize,
}

impl ImageShape {
    pub const fn new(height: usize, width: usize) -> Self {
        Self { height, width }
    }

    /// Number of pixels (and bytes) of one image.
    pub const fn len(&self) -> usize {
        self.height * self.width
    }

    pub const fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl std::fmt::Display for ImageShape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{}", self.height, self.width)
    }
}

/// The form in which goals are given to the agent (paper, section III-A: g ∈ R^{d_g}).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum GoalForm {
    /// A grey image (Object Manipulation: the object at the goal pose in another scene).
    Image(ImageShape),
    /// A vector of `dim` floats (a sentence embedding for the text-goal benchmarks).
    Vector { dim: usize },
}

impl GoalForm {
    /// Number of scalars in one goal input.
    pub const fn len(&self) -> usize {
        match self {
            GoalForm::Image(shape) => shape.len(),
            GoalForm::Vector { dim } => *dim,
        }
    }

    pub const fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl std::fmt::Display for GoalForm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GoalForm::Image(shape) => write!(f, "image {shape}"),
            GoalForm::Vector { dim } => write!(f, "vector {dim}"),
        }
    }
}

/// Everything an agent may know about an environment before it acts.
///
/// Deliberately absent: the goal set, its size, and any way to test a goal in a state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct EnvSpec {
    /// Shape of the grey observation images.
    pub observation: ImageShape,
    /// Form of the goal input.
    pub goal: GoalForm,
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
