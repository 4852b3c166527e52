//! The goal-representation methods of section V, one file each. Each file owns what makes its
//! method: the networks it adds to DQN, its declaration (the update steps of a round, the
//! losses each computes, what it logs), the losses of each step with the equation numbers on
//! the lines that compute them, and its tests. The TD loss every method shares is in [`dqn`];
//! the agent ([`crate::agent`]) acts, stores, samples, runs the declared steps in order and
//! steps their optimisers, and never asks which method it runs.
//!
//! # A round is the method's update steps, in order
//!
//! Each step computes its own losses on the parameters as the previous step left them, takes
//! its own backward pass and its own Adam step. PI-Goal has Algorithm 1's three: Eq. (3) for ψ
//! (line 5), Eq. (4) for φ (line 7, skipped until a commanded goal has been reached), the TD
//! loss for φ, κ and Q (line 9). CURL steps its contrastive loss after the TD step, as CURL's
//! code does; the VAE steps its evidence lower bound apart from the TD step, as RIG does; DQN,
//! RAD and IB have one step. `pi-goal-joint` keeps the first edition's one step over the sum
//! of all of PI-Goal's losses. docs/methods.md tabulates every method's steps with sources.
//!
//! # The files, and adding a method
//!
//! [`registry`] lists the methods; [`contract`] is what a method declares
//! ([`contract::Declaration`]) and implements ([`contract::GoalMethod`]); the Q-learner every
//! method extends is [`crate::q_learner`], and the plumbing its networks' parameters go
//! through [`crate::parameters`]. A new method is one new file with a declaration and a
//! `GoalMethod` implementation (its networks and the losses of each declared step), and one
//! line in the registry's table. Nothing else reads a method's name.

pub mod contract;
pub mod curl;
pub mod dqn;
pub mod ib;
pub mod pi_goal;
pub mod rad;
pub mod registry;
pub mod vae;

#[cfg(test)]
pub(crate) mod tests;
