//! Adam over every trained parameter of an agent, fused: one pass over each parameter's
//! values in host memory.
//!
//! burn's `ModuleOptimizer` steps parameter tensors one by one: about 13 tensor operations
//! for Adam and 7 for its norm clipping, per tensor, each a fresh allocation and a pass over
//! memory. An agent's networks are small (a few thousand to a few hundred thousand values per
//! tensor) at batch 32, so an update spent more time issuing and allocating those operations
//! than computing them (docs/performance.md). This Adam takes each gradient out of the
//! backward pass once, and updates the parameter's values and both moments in one loop per
//! segment: clip, moments, bias correction and step together, reading and writing each value
//! once. A parameter that the step's losses did not reach is not touched at all, so an update
//! step that trains one network (Eq. (3) on ψ) costs that network's values only.
//!
//! It computes what burn's Adam with `GradientClippingConfig::Norm` computes, operation for
//! operation in f32: each *segment* (one parameter tensor; one seed's slice of it when seeds
//! are batched) has its gradient clipped to `max_norm` by its own L2 norm, its own step count
//! and bias correction, and is left untouched in a step where it received no gradient, or
//! where its seed is left out of the step (Eq. (4) for a seed that has not reached a goal
//! yet). The one difference is the order of the sum of squares in a norm (here in f64, eight
//! partial sums; burn-flex sums f32 lanes), which changes a step only where a gradient is
//! clipped, by the last bits of its scale.

use burn::backend::flex::FlexTensor;
use burn::tensor::{Device, Tensor, TensorData};
use multiversion::multiversion;

use crate::config::AgentConfig;
use crate::flex_host::{from_flex, into_flex, is_whole, values_mut};

/// A parameter's value and gradient in host memory for one step: on burn-flex, the value's own
/// buffer (copied once, where the parameter shares it) and the gradient's, borrowed; elsewhere,
/// copies through `into_data`.
enum HostParameter {
    Flex { value: FlexTensor, gradient: FlexTensor },
    Data { value: TensorData, gradient: TensorData, device: Device },
}

impl HostParameter {
    fn new(value: Tensor<1>, gradient: Tensor<1>) -> Self {
        match (into_flex(value), into_flex(gradient)) {
            (Ok(value), Ok(gradient)) if is_whole(&value) && gradient.as_slice::<f32>().is_some() => {
                HostParameter::Flex { value, gradient }
            }
            (value, gradient) => {
                let (value, gradient) =
                    (value.map_or_else(|t| *t, from_flex), gradient.map_or_else(|t| *t, from_flex));
                HostParameter::Data {
                    device: value.device(),
                    value: value.into_data(),
                    gradient: gradient.into_data(),
                }
            }
        }
    }

    /// The values to update and the gradient.
    fn values(&mut self) -> (&mut [f32], &[f32]) {
        match self {
            HostParameter::Flex { value, gradient } => {
                (values_mut(value), gradient.as_slice::<f32>().expect("checked in new"))
            }
            HostParameter::Data { value, gradient, .. } => (
                value.as_mut_slice::<f32>().expect("f32 parameters"),
                gradient.as_slice::<f32>().expect("f32 gradients"),
            ),
        }
    }

    fn into_value(self) -> Tensor<1> {
        match self {
            HostParameter::Flex { value, .. } => from_flex(value),
            HostParameter::Data { value, device, .. } => Tensor::from_data(value, &device),
        }
    }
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
    /// Values stepped so far, for the bytes of [`crate::work::RoundWork`].
    stepped_values: u64,
}

/// Adam's moments, flat in the order of the parameters, and each segment's step count.
#[derive(Clone, Debug, Default)]
pub struct AdamState {
    pub moment_1: Vec<f32>,
    pub moment_2: Vec<f32>,
    pub steps: Vec<usize>,
    /// The length of every parameter tensor, in order; fixed by the first step.
    lengths: Vec<usize>,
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
            stepped_values: 0,
        }
    }

    /// How many values (a segment's each time it steps) this Adam has stepped.
    pub fn stepped_values(&self) -> u64 {
        self.stepped_values
    }

    /// The moments and step counts, `None` before the first step.
    pub fn state(&self) -> Option<&AdamState> {
        self.state.as_ref()
    }

    /// Replaces the state by moments and step counts saved from an Adam over parameters of
    /// `lengths` (every tensor's number of values, in order).
    pub fn load_state(
        &mut self,
        moments: Option<(Vec<f32>, Vec<f32>, Vec<usize>)>,
        lengths: Vec<usize>,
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
        self.state = Some(AdamState { moment_1, moment_2, steps, lengths });
        Ok(())
    }

    /// Starts one step of every trained parameter, which the returned pass takes one at a time
    /// in Adam's order ([`AdamPass::next`]). Where `seeds` is given, the segments of the seeds
    /// marked false stay as they are, values and moments.
    pub fn begin<'a>(&'a mut self, learning_rate: f64, seeds: Option<&'a [bool]>) -> AdamPass<'a> {
        let fresh = self.state.is_none();
        let state = self.state.take().unwrap_or_default();
        AdamPass {
            adam: self,
            state,
            fresh,
            learning_rate: learning_rate as f32,
            seeds,
            tensor: 0,
            offset: 0,
        }
    }

    /// burn's `clip_by_norm`, `AdaptiveMomentum::transform` and `Adam::step` on one segment at
    /// its `steps`-th step, in one pass ([`adam_update`]).
    fn step_segment(&self, learning_rate: f32, steps: usize, segment: Segment) {
        let Segment { value, gradient, moment_1, moment_2 } = segment;
        let clip = (self.max_norm / (norm(&gradient[..value.len()]) + f32::MIN_POSITIVE)).min(1.0);
        // Bias corrections in f32, as burn computes them.
        let t = steps as i32;
        let correction_2 = (1.0 - self.beta_2.powi(t)).sqrt();
        let constants = StepConstants {
            clip,
            beta_1: self.beta_1,
            beta_2: self.beta_2,
            combined: correction_2 / (1.0 - self.beta_1.powi(t)),
            epsilon: self.epsilon * correction_2,
            learning_rate,
        };
        adam_update(value, gradient, moment_1, moment_2, constants);
    }
}

/// One Adam step in progress: the parameters are stepped one at a time, in the same order at
/// every step, each in its own buffer where nothing else holds it (no copy).
pub struct AdamPass<'a> {
    adam: &'a mut Adam,
    state: AdamState,
    /// The first step: the moments grow as the parameters come.
    fresh: bool,
    learning_rate: f32,
    seeds: Option<&'a [bool]>,
    /// The next parameter's place in Adam's order, and its first value's in the moments.
    tensor: usize,
    offset: usize,
}

impl AdamPass<'_> {
    /// Steps the next parameter: its value (flat) after the step, or as it was where it got no
    /// gradient or none of its seeds steps.
    pub fn next(&mut self, value: Tensor<1>, gradient: Option<Tensor<1>>) -> Tensor<1> {
        let len = value.dims()[0];
        let per_segment = self.adam.segments_per_tensor;
        if self.fresh {
            let state = &mut self.state;
            state.lengths.push(len);
            state.moment_1.resize(state.moment_1.len() + len, 0.0);
            state.moment_2.resize(state.moment_2.len() + len, 0.0);
            state.steps.resize(state.steps.len() + per_segment, 0);
        }
        assert_eq!(
            self.state.lengths.get(self.tensor),
            Some(&len),
            "Adam steps the same parameters every round"
        );
        let (tensor, start) = (self.tensor, self.offset);
        self.tensor += 1;
        self.offset += len;
        let Some(gradient) = gradient else { return value };
        let seeds = self.seeds;
        let stepped: Vec<bool> = (0..per_segment).map(|s| seeds.is_none_or(|seeds| seeds[s])).collect();
        if !stepped.contains(&true) {
            return value;
        }
        let mut host = HostParameter::new(value, gradient);
        let (value, gradient) = host.values();
        let segment_len = len / per_segment;
        for segment in (0..per_segment).filter(|&s| stepped[s]) {
            let values = segment * segment_len..(segment + 1) * segment_len;
            let moments = start + values.start..start + values.end;
            let steps = &mut self.state.steps[tensor * per_segment + segment];
            *steps += 1;
            self.adam.stepped_values += segment_len as u64;
            let segment = Segment {
                value: &mut value[values.clone()],
                gradient: &gradient[values],
                moment_1: &mut self.state.moment_1[moments.clone()],
                moment_2: &mut self.state.moment_2[moments],
            };
            self.adam.step_segment(self.learning_rate, *steps, segment);
        }
        host.into_value()
    }
}

impl Drop for AdamPass<'_> {
    /// Puts the moments back into the Adam (after every parameter, as the next step checks).
    fn drop(&mut self) {
        if !std::thread::panicking() {
            assert_eq!(self.tensor, self.state.lengths.len(), "Adam steps every parameter in a step");
        }
        self.adam.state = Some(std::mem::take(&mut self.state));
    }
}

/// One segment's values, gradient and moments.
struct Segment<'a> {
    value: &'a mut [f32],
    gradient: &'a [f32],
    moment_1: &'a mut [f32],
    moment_2: &'a mut [f32],
}

/// What one segment's step multiplies by: the clipping factor, the decay rates, the combined bias
/// correction, ε scaled by the second moment's correction, the learning rate.
#[derive(Clone, Copy)]
struct StepConstants {
    clip: f32,
    beta_1: f32,
    beta_2: f32,
    combined: f32,
    epsilon: f32,
    learning_rate: f32,
}

/// Value and both moments of one segment in one pass, indexed so that it compiles to vector
/// instructions, compiled for AVX-512 and AVX2 too and chosen at run time (`multiversion`):
/// the same operations on each value in the same order however wide the vectors, so the same
/// bits.
#[multiversion(targets("x86_64+avx512f+avx512bw+avx512vl", "x86_64+avx2"))]
fn adam_update(
    value: &mut [f32],
    gradient: &[f32],
    moment_1: &mut [f32],
    moment_2: &mut [f32],
    c: StepConstants,
) {
    let len = value.len();
    let (gradient, moment_1, moment_2) = (&gradient[..len], &mut moment_1[..len], &mut moment_2[..len]);
    let (keep_1, keep_2) = (1.0 - c.beta_1, 1.0 - c.beta_2);
    for i in 0..len {
        let g = gradient[i] * c.clip;
        let m = moment_1[i] * c.beta_1 + g * keep_1;
        let v = moment_2[i] * c.beta_2 + g * g * keep_2;
        moment_1[i] = m;
        moment_2[i] = v;
        value[i] -= m * c.combined / (v.sqrt() + c.epsilon) * c.learning_rate;
    }
}

/// The L2 norm of `values`, summed in f64 in eight interleaved partial sums (a fixed order, so
/// that it vectorises and stays deterministic; AVX-512 or AVX2 where the CPU has it, as [`adam_update`]).
#[multiversion(targets("x86_64+avx512f+avx512bw+avx512vl", "x86_64+avx2"))]
fn norm(values: &[f32]) -> f32 {
    const LANES: usize = 8;
    let mut partial = [0.0f64; LANES];
    let chunks = values.chunks_exact(LANES);
    let rest = chunks.remainder();
    for chunk in chunks {
        for lane in 0..LANES {
            partial[lane] += f64::from(chunk[lane]) * f64::from(chunk[lane]);
        }
    }
    let tail: f64 = rest.iter().map(|&v| f64::from(v) * f64::from(v)).sum();
    (partial.iter().sum::<f64>() + tail).sqrt() as f32
}

#[cfg(test)]
mod tests {
    use burn::module::Module;
    use burn::nn::{Linear, LinearConfig};
    use burn::optim::grad_clipping::GradientClippingConfig;
    use burn::optim::{AdamConfig, GradientsParams};
    use burn::tensor::{Device, TensorData};

    use super::*;
    use crate::parameters::{OwnNetworks, Trained};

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
            let mut pass = ours.begin(1e-2, None);
            let mut without_gradient = 0;
            mine.step(&mut gradients, &mut |value, gradient| {
                without_gradient += usize::from(gradient.is_none());
                pass.next(value, gradient)
            });
            drop(pass);
            assert_eq!(without_gradient, if through_b { 0 } else { 2 });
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
