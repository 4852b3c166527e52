//! What the learner's rounds of updates cost, counted as they run: the FLOPs of every matmul
//! (each layer and critic of [`crate::networks`] multiplies through [`matmul`]), forward and,
//! for each operand that carries a gradient, backward; the bytes Adam reads and writes; and
//! the time of each part of a round (the losses' forward passes, the backward passes, the
//! Adam steps). They are what docs/performance.md's roofline divides by the core's peak
//! (`bench/roofline.sh`): nearly all of a round's arithmetic is in its matmuls, and all of its
//! optimiser traffic in Adam's one pass over each stepped parameter.
//!
//! The FLOPs of the matmuls a thread runs are summed in a thread-local counter (a layer has
//! no agent to report to); [`crate::Agent::update`] takes what its round added. The counters
//! cost two additions per matmul.

use std::cell::Cell;
use std::time::{Duration, Instant};

use burn::tensor::Tensor;

thread_local! {
    static MATMUL_FLOPS: Cell<Flops> = const { Cell::new(Flops { forward: 0, backward: 0 }) };
}

/// Matmul FLOPs: those of the forward pass, and those the backward pass will take for the
/// operands that carry a gradient (tracked by the autodiff graph: 2·m·k·n for each).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Flops {
    pub forward: u64,
    pub backward: u64,
}

/// `a` · `b` (batched over the leading axes), counted.
pub fn matmul<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> Tensor<D> {
    let (a_dims, b_dims) = (a.dims(), b.dims());
    let batch: usize = a_dims[..D - 2].iter().product();
    let flops = 2 * (batch * a_dims[D - 2] * a_dims[D - 1] * b_dims[D - 1]) as u64;
    let carried = u64::from(a.is_tracked()) + u64::from(b.is_tracked());
    MATMUL_FLOPS.with(|counter| {
        let Flops { forward, backward } = counter.get();
        counter.set(Flops { forward: forward + flops, backward: backward + carried * flops });
    });
    a.matmul(b)
}

/// Counts `flops` of matmuls run outside [`matmul`] (the torso's own operation,
/// [`crate::torso_op`]).
pub(crate) fn count_matmuls(flops: Flops) {
    MATMUL_FLOPS.with(|counter| {
        let Flops { forward, backward } = counter.get();
        counter.set(Flops { forward: forward + flops.forward, backward: backward + flops.backward });
    });
}

/// The matmul FLOPs this thread has counted so far.
pub fn matmul_flops() -> Flops {
    MATMUL_FLOPS.with(Cell::get)
}

/// The work of an agent's rounds of updates so far, summed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RoundWork {
    pub rounds: u64,
    pub flops: Flops,
    /// Bytes Adam read and wrote: each stepped value's value, gradient and two moments read,
    /// value and moments written.
    pub adam_bytes: u64,
    /// The losses' forward passes (and the round's inputs and draws).
    pub losses: Duration,
    pub backward: Duration,
    pub adam: Duration,
}

impl RoundWork {
    /// Adds the time since `start` to `part` and returns now.
    pub(crate) fn lap(part: &mut Duration, start: Instant) -> Instant {
        let now = Instant::now();
        *part += now - start;
        now
    }
}

/// Bytes Adam moves for `values` stepped values: four f32 read, three written.
pub(crate) fn adam_bytes(values: u64) -> u64 {
    values * 7 * std::mem::size_of::<f32>() as u64
}

#[cfg(test)]
mod tests {
    use burn::tensor::{Device, TensorData};

    use super::*;

    /// 2·m·k·n forward per matmul, and as much backward for each operand in the graph.
    #[test]
    fn matmuls_are_counted_forward_and_backward_by_their_tracked_operands() {
        let device = Device::flex().autodiff();
        let tensor = |rows: usize, cols: usize| {
            Tensor::<3>::from_data(TensorData::new(vec![0.5; 2 * rows * cols], [2, rows, cols]), &device)
        };
        let (weight, data) = (tensor(3, 4).require_grad(), tensor(5, 3));
        let before = matmul_flops();
        let hidden = matmul(data, weight);
        let _ = matmul(hidden.clone(), tensor(4, 6));
        let _ = matmul(hidden.detach(), tensor(4, 6));
        let after = matmul_flops();
        let (first, second) = (2 * 2 * 5 * 3 * 4, 2 * 2 * 5 * 4 * 6);
        assert_eq!(after.forward - before.forward, first + 2 * second);
        assert_eq!(after.backward - before.backward, first + second, "the detached one has no backward");
    }
}
