//! Adam over every trained parameter of an agent as one flat computation.
//!
//! burn's `ModuleOptimizer` steps parameter tensors one by one: about 13 tensor operations
//! for Adam and 7 for its norm clipping, per tensor. An agent's networks are small (a few
//! thousand to a few hundred thousand values per tensor) at batch 32, so an update spent more
//! time issuing those operations than computing them (README, "Performance"). This Adam clips
//! each tensor's gradient in five operations, for every seed of a group at once, then
//! concatenates all parameters and gradients into one vector each and steps them in about a
//! dozen operations in all, whatever the number of tensors.
//!
//! It computes what burn's Adam with `GradientClippingConfig::Norm` computes, operation for
//! operation: each *segment* (one parameter tensor; one seed's slice of it when seeds are
//! batched) has its gradient clipped to `max_norm` by its own L2 norm, its own step count and
//! bias correction, and is left untouched in a step where it received no gradient, or where
//! its seed is left out of the step (Eq. (4) for a seed that has not reached a goal yet).

use burn::tensor::{Bool, Device, Int, Tensor, TensorData};

use crate::config::AgentConfig;

/// One trained parameter tensor for a step: its value (flattened, without autodiff) and its
/// gradient (flattened), or `None` if this round's losses did not reach it.
pub struct FlatParameter {
    pub value: Tensor<1>,
    pub gradient: Option<Tensor<1>>,
}

/// Adam with per-segment gradient clipping by norm (PyTorch's ε, burn's β₁ = 0.9, β₂ = 0.999).
#[derive(Clone, Debug)]
pub struct Adam {
    beta_1: f32,
    beta_2: f32,
    epsilon: f32,
    max_norm: f32,
    /// Segments per parameter tensor: its leading axis is split into this many equal parts.
    segments_per_tensor: usize,
    state: Option<AdamState>,
}

/// Adam's moments, flat in the order of the parameters, and each segment's step count.
#[derive(Clone, Debug)]
pub struct AdamState {
    pub moment_1: Tensor<1>,
    pub moment_2: Tensor<1>,
    pub steps: Vec<usize>,
    /// The length of every parameter tensor, in order; fixed by the first step.
    lengths: Vec<usize>,
    /// For every value of the flat vector, its segment.
    segment_of: Tensor<1, Int>,
}

/// Why saved moments cannot be loaded.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("{0}")]
pub struct AdamStateError(pub String);

impl Adam {
    pub fn new(config: &AgentConfig, segments_per_tensor: usize) -> Self {
        Self {
            beta_1: 0.9,
            beta_2: 0.999,
            epsilon: config.adam_epsilon,
            max_norm: config.max_grad_norm,
            segments_per_tensor,
            state: None,
        }
    }

    /// The moments and step counts, `None` before the first step.
    pub fn state(&self) -> Option<&AdamState> {
        self.state.as_ref()
    }

    /// Replaces the state by moments and step counts saved from an Adam over parameters of
    /// `lengths` (every tensor's number of values, in order) on `device`.
    pub fn load_state(
        &mut self,
        moments: Option<(Vec<f32>, Vec<f32>, Vec<usize>)>,
        lengths: Vec<usize>,
        device: &Device,
    ) -> Result<(), AdamStateError> {
        let Some((moment_1, moment_2, steps)) = moments else {
            self.state = None;
            return Ok(());
        };
        let total: usize = lengths.iter().sum();
        let segments = lengths.len() * self.segments_per_tensor;
        if moment_1.len() != total || moment_2.len() != total || steps.len() != segments {
            return Err(AdamStateError(format!(
                "Adam's state has {} and {} moments and {} step counts, not {total}, {total} and {segments}",
                moment_1.len(),
                moment_2.len(),
                steps.len()
            )));
        }
        let flat = |values: Vec<f32>| Tensor::from_data(TensorData::new(values, [total]), device);
        self.state = Some(AdamState {
            moment_1: flat(moment_1),
            moment_2: flat(moment_2),
            steps,
            segment_of: self.segment_index(&lengths, device),
            lengths,
        });
        Ok(())
    }

    /// One step of every parameter: returns their new values, flat, in order. Where `seeds` is
    /// given, the segments of the seeds marked false stay as they are, values and moments.
    pub fn step(
        &mut self,
        learning_rate: f64,
        parameters: Vec<FlatParameter>,
        seeds: Option<&[bool]>,
    ) -> Vec<Tensor<1>> {
        let device = parameters[0].value.device();
        let lengths: Vec<usize> = parameters.iter().map(|p| p.value.dims()[0]).collect();
        let state = self.state.take().unwrap_or_else(|| self.fresh_state(lengths.clone(), &device));
        assert_eq!(state.lengths, lengths, "Adam steps the same parameters every round");
        let active = self.active_segments(&parameters, seeds);
        let (values, gradients): (Vec<_>, Vec<_>) = parameters
            .into_iter()
            .map(|p| {
                let gradient = match p.gradient {
                    Some(gradient) => self.clip(gradient),
                    None => p.value.zeros_like(),
                };
                (p.value, gradient)
            })
            .unzip();
        let value = Tensor::cat(values, 0);
        let gradient = Tensor::cat(gradients, 0);
        let (updated, state) = self.adam(learning_rate, value, gradient, state, &active);
        self.state = Some(state);
        let mut offset = 0;
        lengths
            .iter()
            .map(|&length| {
                offset += length;
                updated.clone().narrow(0, offset - length, length)
            })
            .collect()
    }

    /// One tensor's gradient (flat, its segments one after another), each segment scaled to a
    /// norm of at most `max_norm` (burn's `clip_by_norm`): five operations per tensor, whatever
    /// the number of seeds. A gather of per-segment factors over the whole flat vector would be
    /// one operation for all tensors, but burn-flex gathers a 1-D tensor element by element with
    /// index arithmetic, which took longer than all of Adam's arithmetic.
    fn clip(&self, gradient: Tensor<1>) -> Tensor<1> {
        let [length] = gradient.dims();
        let segments = gradient.reshape([self.segments_per_tensor, length / self.segments_per_tensor]);
        let norm = segments.clone().square().sum_dim(1).sqrt();
        let coefficient = (self.max_norm / norm.add_scalar(f32::MIN_POSITIVE)).clamp_max(1.0);
        (segments * coefficient).reshape([length])
    }

    /// burn's `AdaptiveMomentum::transform` and `Adam::step`, on every segment at once.
    fn adam(
        &self,
        learning_rate: f64,
        value: Tensor<1>,
        gradient: Tensor<1>,
        mut state: AdamState,
        active: &[bool],
    ) -> (Tensor<1>, AdamState) {
        for (steps, &active) in state.steps.iter_mut().zip(active) {
            *steps += usize::from(active);
        }
        let moment_1 = state
            .moment_1
            .clone()
            .mul_scalar(self.beta_1)
            .add(gradient.clone().mul_scalar(1.0 - self.beta_1));
        let moment_2 = state
            .moment_2
            .clone()
            .mul_scalar(self.beta_2)
            .add(gradient.square().mul_scalar(1.0 - self.beta_2));
        // Bias corrections per segment, in f32 as burn computes them.
        let (combined, epsilon): (Vec<f32>, Vec<f32>) = state
            .steps
            .iter()
            .map(|&t| {
                let t = t.max(1) as i32;
                let correction_2 = (1.0 - self.beta_2.powi(t)).sqrt();
                (correction_2 / (1.0 - self.beta_1.powi(t)), self.epsilon * correction_2)
            })
            .unzip();
        let delta = if state.steps.iter().all(|&t| t == state.steps[0]) {
            // Every segment at the same step: every round, once each has had a gradient.
            moment_1.clone().mul_scalar(combined[0]).div(moment_2.clone().sqrt().add_scalar(epsilon[0]))
        } else {
            let per_value = |factors: Vec<f32>| {
                let segments = factors.len();
                Tensor::<1>::from_data(TensorData::new(factors, [segments]), &value.device())
                    .select(0, state.segment_of.clone())
            };
            (moment_1.clone() * per_value(combined)).div(moment_2.clone().sqrt() + per_value(epsilon))
        };
        let mut updated = value.clone() - delta.mul_scalar(learning_rate);
        if active.iter().all(|&a| a) {
            (state.moment_1, state.moment_2) = (moment_1, moment_2);
        } else {
            // A segment that received no gradient keeps its value and its moments.
            let mask = self.active_values(active, &state.segment_of);
            updated = value.mask_where(mask.clone(), updated);
            state.moment_1 = state.moment_1.mask_where(mask.clone(), moment_1);
            state.moment_2 = state.moment_2.mask_where(mask, moment_2);
        }
        (updated, state)
    }

    fn fresh_state(&self, lengths: Vec<usize>, device: &Device) -> AdamState {
        let total: usize = lengths.iter().sum();
        AdamState {
            moment_1: Tensor::zeros([total], device),
            moment_2: Tensor::zeros([total], device),
            steps: vec![0; lengths.len() * self.segments_per_tensor],
            segment_of: self.segment_index(&lengths, device),
            lengths,
        }
    }

    fn segment_index(&self, lengths: &[usize], device: &Device) -> Tensor<1, Int> {
        let mut index = Vec::with_capacity(lengths.iter().sum());
        for (tensor, &length) in lengths.iter().enumerate() {
            let per_segment = length / self.segments_per_tensor;
            for segment in 0..self.segments_per_tensor {
                let id = (tensor * self.segments_per_tensor + segment) as i64;
                index.extend(std::iter::repeat_n(id, per_segment));
            }
        }
        let total = index.len();
        Tensor::from_data(TensorData::new(index, [total]), device)
    }

    fn active_segments(&self, parameters: &[FlatParameter], seeds: Option<&[bool]>) -> Vec<bool> {
        let seed_steps = |segment: usize| seeds.is_none_or(|seeds| seeds[segment]);
        parameters
            .iter()
            .flat_map(|p| (0..self.segments_per_tensor).map(move |s| p.gradient.is_some() && seed_steps(s)))
            .collect()
    }

    fn active_values(&self, active: &[bool], segment_of: &Tensor<1, Int>) -> Tensor<1, Bool> {
        let flags: Vec<i64> = active.iter().map(|&a| i64::from(a)).collect();
        let segments = flags.len();
        Tensor::<1, Int>::from_data(TensorData::new(flags, [segments]), &segment_of.device())
            .select(0, segment_of.clone())
            .equal_elem(1)
    }
}

#[cfg(test)]
mod tests {
    use burn::module::Module;
    use burn::nn::{Linear, LinearConfig};
    use burn::optim::grad_clipping::GradientClippingConfig;
    use burn::optim::{AdamConfig, GradientsParams};

    use super::*;
    use crate::methods::{OwnNetworks, Trained};

    #[derive(Module, Debug)]
    struct Two {
        a: Linear,
        b: Linear,
    }

    impl Two {
        /// Both layers, or `a` alone (so that `b` gets no gradient).
        fn loss(&self, x: Tensor<2>, scale: f32, through_b: bool) -> Tensor<1> {
            let hidden = self.a.forward(x);
            let out = if through_b { self.b.forward(hidden) } else { hidden };
            out.square().sum().mul_scalar(scale)
        }
    }

    fn values(module: &Two) -> Vec<f32> {
        let mut out = Vec::new();
        Trained::new(module.clone()).save("m", &mut out);
        out.into_iter().flat_map(|t| t.values).collect()
    }

    /// Against burn's own Adam with per-tensor norm clipping: steps where no gradient is
    /// clipped, where every one is, and where one layer gets no gradient at all.
    #[test]
    fn it_steps_as_burns_adam_with_norm_clipping() {
        let device = Device::flex().autodiff();
        device.seed(3);
        let config = AgentConfig::default();
        let module =
            Two { a: LinearConfig::new(4, 3).init(&device), b: LinearConfig::new(3, 2).init(&device) };
        let mut burns = AdamConfig::new()
            .with_epsilon(config.adam_epsilon)
            .with_grad_clipping(Some(GradientClippingConfig::Norm(config.max_grad_norm)))
            .init();
        let mut ours = Adam::new(&config, 1);
        let (mut theirs, mut mine) = (module.clone(), Trained::new(module));
        let x = Tensor::<2>::from_data(
            TensorData::new((0..8).map(|i| i as f32 / 4.0 - 1.0).collect(), [2, 4]),
            &device,
        );
        for (step, (scale, through_b)) in
            [(0.1, true), (1e3, true), (0.1, false), (0.5, true), (1e4, false), (0.2, true)]
                .into_iter()
                .enumerate()
        {
            let gradients = theirs.loss(x.clone(), scale, through_b).backward();
            theirs = burns.step(1e-2, theirs.clone(), GradientsParams::from_grads(gradients, &theirs));
            let mut gradients = mine.get().loss(x.clone(), scale, through_b).backward();
            let mut parameters = Vec::new();
            mine.parameters(&mut gradients, &mut parameters);
            assert_eq!(
                parameters.iter().filter(|p| p.gradient.is_none()).count(),
                if through_b { 0 } else { 2 }
            );
            mine.assign(&mut ours.step(1e-2, parameters, None).into_iter());
            for (i, (a, b)) in values(&theirs).into_iter().zip(values(mine.get())).enumerate() {
                assert!(
                    (a - b).abs() <= 1e-6 * a.abs().max(1.0),
                    "step {step}, value {i}: burn {a}, ours {b}"
                );
            }
        }
        assert_eq!(ours.state().unwrap().steps, [6, 6, 4, 4], "b skipped the rounds without its gradient");
    }
}
