//! The goal-representation methods, one file each, as section V describes them. Each file
//! holds only what makes the method itself: its auxiliary losses, and which networks they train.
//! The shared DQN is in [`dqn`].

pub mod curl;
pub mod dqn;
pub mod ib;
pub mod pi_goal;
pub mod rad;
pub mod vae;

use burn::tensor::Tensor;

/// A named scalar loss; the agent sums them, and logs each by name.
pub struct NamedLoss {
    pub name: &'static str,
    pub value: Tensor<1>,
}

impl NamedLoss {
    pub fn new(name: &'static str, value: Tensor<1>) -> Self {
        Self { name, value }
    }
}
