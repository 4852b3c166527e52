//! Every hyper-parameter of the agents, with its default and the reason for it, in one place.
//!
//! The paper fixes β (0.01, Fig. 5) and the use of DQN; it is silent on the rest. Where it is,
//! we follow the closest published code: PI-SAC for d_z and the bottleneck, CURL for the
//! bilinear critic and the momentum encoder, RAD for the augmentations, Stable-Baselines3's
//! DQN for the optimiser and the schedule, scaled to the shorter runs of a 2-core CPU.

use serde::{Deserialize, Serialize};

/// The agent's hyper-parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AgentConfig {
    /// d_z, the dimension of every representation. 50, as PI-SAC.
    pub latent_dim: usize,
    /// β, the weight of the infomin terms of Eq. (3) and (4) against their InfoNCE terms.
    /// 0.01, the paper's best (Fig. 5) and PI-SAC's.
    pub beta: f32,
    /// β_IB, the weight of IB's KL(φ(g) ‖ N(0, I)) against the TD loss (methods/ib.rs), set
    /// so that the infomin term weighs against its partner as PI-Goal's does: β = 0.01 against
    /// an InfoNCE of about 3.5 is β_IB = 0.01 × 1e-3 / 3.5 ≈ 3e-6 against a TD loss of 0/1
    /// rewards of about 1e-3. PI-Goal's 0.01 collapsed φ to the prior within 2,500 steps, and
    /// 1e-4 within 10,000 (README, "The methods"). The tuning of the study spans it.
    pub ib_beta: f32,
    /// β_vae, the weight of the VAE's KL against its summed Gaussian log-likelihood
    /// (methods/vae.rs). 1: the evidence lower bound.
    pub vae_beta: f32,
    /// Adam learning rate of every network. SB3 uses 1e-4 over millions of steps. 3e-4 with
    /// γ = 0.9 learns every built-in benchmark in runs a 2-core CPU affords; 1e-3 learned Object
    /// Manipulation but left DQN's greedy policy on Object Search `tiny` a constant action
    /// (greedy success 0.29 against 0.90 at 12,500 steps, seed 0; README, "Defaults").
    pub learning_rate: f64,
    /// Adam ε. PyTorch's 1e-8; burn's default would be 1e-5.
    pub adam_epsilon: f32,
    /// Gradient clipping by norm, as SB3's max_grad_norm = 10. burn clips each parameter
    /// tensor's gradient to this norm, not the global norm of all of them.
    pub max_grad_norm: f32,
    /// Discount factor γ. 0.9: goals lie 5 to 30 steps away, so that at 0.99 the values of an
    /// action and its neighbours differ by about 1% (the mean gap between the best and the
    /// second-best action of Q* on Object Search `tiny` is 0.0017), less than a network's
    /// error; at 0.9 the gaps are ten times as large (README, "Defaults").
    pub gamma: f32,
    /// Minibatch size of every loss, and the number of InfoNCE candidates. 32, as SB3's DQN:
    /// an update's cost grows with it, and updates are what a CPU run spends its time on.
    pub batch_size: usize,
    /// Replay memory capacity, in frames (≈ transitions).
    pub replay_capacity: usize,
    /// Capacity of the goal-state buffer of (g, s_g) pairs.
    pub goal_state_capacity: usize,
    /// Environment steps before the first gradient update.
    pub learning_starts: usize,
    /// Environment steps per gradient update (SB3: 4; 2 learns sooner in short runs).
    pub train_frequency: usize,
    /// Environment steps between copies of the online networks into the target networks
    /// (SB3: 10,000 over millions of steps; scaled to runs of tens of thousands).
    pub target_update_interval: usize,
    /// ε of the ε-greedy policy at the start, …
    pub exploration_initial: f64,
    /// … at the end, …
    pub exploration_final: f64,
    /// … reached linearly over this fraction of the training steps. SB3 uses 0.1; on `tiny`
    /// at 5,000 steps (seed 0), 0.2 gave greedy success 0.63 vs 0.51 (DQN) and 0.54 vs 0.29
    /// (PI-Goal).
    pub exploration_fraction: f64,
    /// Double DQN: the online network picks a', the target network values it.
    pub double_dqn: bool,
    /// Number of environments stepped in lock step.
    pub num_envs: usize,
    /// CURL: the key encoder follows the query encoder as k ← (1 − τ) k + τ q (CURL's τ).
    pub curl_momentum: f32,
    /// RAD and CURL: image goals are shifted by up to this many pixels (pad and random crop).
    pub augment_shift: usize,
    /// RAD and CURL: vector goals are scaled by a factor drawn uniformly from this range (RAD's).
    pub augment_amplitude: (f32, f32),
    /// The Adam of a method's update steps (methods with more than one: PI-Goal, CURL, VAE):
    /// `per-step`, an Adam of its own for each step, as PI-SAC, CURL and RIG step theirs; or
    /// `shared`, one Adam state per parameter, stepped by every step that reaches it
    /// (docs/decisions.md has both measured).
    pub step_optimizers: StepOptimizers,
}

/// Whether each update step of a round has an Adam of its own.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StepOptimizers {
    /// One Adam per step: a parameter that two steps reach (φ under Eq. (4) and the TD loss)
    /// has two sets of moments.
    #[default]
    PerStep,
    /// One Adam for every step: each parameter has one set of moments and one step count,
    /// advanced by every step that reaches it.
    Shared,
}

impl StepOptimizers {
    /// The optimiser that steps step `step` of a round.
    pub fn of_step(self, step: usize) -> usize {
        match self {
            StepOptimizers::PerStep => step,
            StepOptimizers::Shared => 0,
        }
    }

    /// How many optimisers a round of `steps` steps has.
    pub fn count(self, steps: usize) -> usize {
        match self {
            StepOptimizers::PerStep => steps,
            StepOptimizers::Shared => 1,
        }
    }
}

impl Default for AgentConfig {
    fn default() -> Self {
        Self {
            latent_dim: 50,
            beta: 0.01,
            ib_beta: 3e-6,
            vae_beta: 1.0,
            learning_rate: 3e-4,
            adam_epsilon: 1e-8,
            max_grad_norm: 10.0,
            gamma: 0.9,
            batch_size: 32,
            replay_capacity: 100_000,
            goal_state_capacity: 10_000,
            learning_starts: 500,
            train_frequency: 2,
            target_update_interval: 500,
            exploration_initial: 1.0,
            exploration_final: 0.05,
            exploration_fraction: 0.2,
            double_dqn: false,
            num_envs: 8,
            curl_momentum: 0.05,
            augment_shift: 4,
            augment_amplitude: (0.6, 1.4),
            step_optimizers: StepOptimizers::PerStep,
        }
    }
}

/// A configuration value that cannot work: the message names the key and the accepted range.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("{0}")]
pub struct InvalidConfig(pub String);

impl AgentConfig {
    /// ε at `step` of a run of `total_steps`.
    pub fn exploration_rate(&self, step: usize, total_steps: usize) -> f64 {
        let span = (self.exploration_fraction * total_steps as f64).max(1.0);
        let progress = (step as f64 / span).min(1.0);
        self.exploration_initial + progress * (self.exploration_final - self.exploration_initial)
    }

    /// Checks the values that cannot work; the error names the key and the accepted range.
    pub fn validate(&self) -> Result<(), InvalidConfig> {
        let sized = |key: &str, value: usize, min: usize, max: usize| {
            if (min..=max).contains(&value) {
                Ok(())
            } else {
                Err(InvalidConfig(format!("{key} = {value} cannot work: accepted {min} to {max}")))
            }
        };
        sized("latent_dim", self.latent_dim, 1, 4096)?;
        sized("batch_size", self.batch_size, 2, 65_536)?;
        sized("num_envs", self.num_envs, 1, 4096)?;
        sized("replay_capacity", self.replay_capacity, 2 * self.batch_size.max(self.num_envs), 100_000_000)?;
        sized("goal_state_capacity", self.goal_state_capacity, 2, 10_000_000)?;
        sized("train_frequency", self.train_frequency, 1, 1_000_000)?;
        sized("target_update_interval", self.target_update_interval, 1, 100_000_000)?;
        sized("augment_shift", self.augment_shift, 0, 64)?;
        // 1e30 and 1e-12 as a user writes them, 0.05 and 1000 as they are.
        let show = |v: f64| {
            if v != 0.0 && v.is_finite() && !(1e-4..1e6).contains(&v.abs()) {
                format!("{v:e}")
            } else {
                v.to_string()
            }
        };
        let within = |key: &str, value: f64, low: f64, high: f64, low_open: bool| {
            let above_low = if low_open { value > low } else { value >= low };
            if value.is_finite() && above_low && value <= high {
                Ok(())
            } else {
                let (low, high) = (show(low), show(high));
                let from = if low_open { format!("more than {low}, up to") } else { format!("{low} to") };
                Err(InvalidConfig(format!("{key} = {} cannot work: accepted {from} {high}", show(value))))
            }
        };
        within("learning_rate", self.learning_rate, 0.0, 1.0, true)?;
        within("adam_epsilon", self.adam_epsilon as f64, 1e-12, 1.0, false)?;
        within("max_grad_norm", self.max_grad_norm as f64, 0.0, 1e6, true)?;
        for (key, value) in [("beta", self.beta), ("ib_beta", self.ib_beta), ("vae_beta", self.vae_beta)] {
            within(key, value as f64, 0.0, 1e6, false)?;
        }
        within("gamma", self.gamma as f64, 0.0, 1.0, false)?;
        within("curl_momentum", self.curl_momentum as f64, 0.0, 1.0, false)?;
        for (key, value) in [
            ("exploration_initial", self.exploration_initial),
            ("exploration_final", self.exploration_final),
            ("exploration_fraction", self.exploration_fraction),
        ] {
            within(key, value, 0.0, 1.0, false)?;
        }
        let (low, high) = self.augment_amplitude;
        if !(low.is_finite() && high.is_finite() && 0.0 < low && low <= high && high <= 100.0) {
            return Err(InvalidConfig(format!(
                "augment_amplitude = [{low}, {high}] cannot work: accepted [LOW, HIGH] with 0 < LOW <= HIGH <= 100"
            )));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn epsilon_falls_linearly_to_its_final_value_over_the_exploration_fraction() {
        let config = AgentConfig::default();
        let close = |step, expected: f64| (config.exploration_rate(step, 10_000) - expected).abs() < 1e-12;
        assert!(close(0, 1.0));
        assert!(close(1_000, 0.525));
        assert!(close(2_000, 0.05));
        assert!(close(9_000, 0.05));
    }

    #[test]
    fn values_that_cannot_work_are_refused_by_name() {
        let bad = |config: AgentConfig| config.validate().unwrap_err().to_string();
        assert_eq!(
            bad(AgentConfig { batch_size: 1, ..Default::default() }),
            "batch_size = 1 cannot work: accepted 2 to 65536"
        );
        assert_eq!(
            bad(AgentConfig { learning_rate: 0.0, ..Default::default() }),
            "learning_rate = 0 cannot work: accepted more than 0, up to 1"
        );
        assert_eq!(
            bad(AgentConfig { learning_rate: f64::INFINITY, ..Default::default() }),
            "learning_rate = inf cannot work: accepted more than 0, up to 1"
        );
        assert_eq!(
            bad(AgentConfig { adam_epsilon: 1e-20, ..Default::default() }),
            format!("adam_epsilon = {:e} cannot work: accepted 1e-12 to 1", 1e-20_f32 as f64)
        );
        assert!(bad(AgentConfig { gamma: 1.5, ..Default::default() }).starts_with("gamma = 1.5"));
        assert!(bad(AgentConfig { beta: -1.0, ..Default::default() }).starts_with("beta = -1"));
        assert!(AgentConfig::default().validate().is_ok());
    }
}
