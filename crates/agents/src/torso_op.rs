//! The convolutional torso's three convolutions as one operation of burn's flex backend, forward
//! and backward, on the host with the `gemm` crate.
//!
//! Composed of burn's operations, each convolution of the torso is a patch gather (`select`),
//! a matmul, a bias broadcast, a ReLU and the reshapes between them, and its backward pass a
//! scatter-add and the matmuls' transposes: about thirty operations per torso and pass, each
//! allocating its zeroed output, so that a round spent about half of its time outside its
//! arithmetic (docs/performance.md). This operation computes the same function in one pass per
//! direction: each layer's patches are copied in runs of one kernel row (the weights are taken
//! in (kernel row, kernel column, channel) order, so a kernel row's k channel vectors are
//! contiguous in the channels-last feature map), one matmul per seed writes the output once,
//! and one pass adds the bias and applies the ReLU; the backward pass is each layer's two
//! matmuls, its bias sums and the patches' gradients summed back into the map. The first
//! layer's patches are data ([`crate::networks::FirstPatches`]), so they take no gradient.
//! Other backends (LibTorch), and graphs with gradient checkpointing, run the composed
//! operations.

use std::cell::RefCell;
use std::collections::VecDeque;
use std::sync::{Arc, Weak};

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::NoCheckpointing;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::{FlexTensor, Layout};
use burn::backend::{
    Autodiff, BackendTensor, DispatchAutodiffContext, DispatchTensor, DispatchTensorKind, Flex,
    GradientCheckpointingStrategy,
};
use burn::tensor::{Bytes, Tensor, TensorData};
use multiversion::multiversion;

use crate::work;

/// One valid convolution of the torso: its channels, kernel and stride, and its input plane.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layer {
    pub channels: usize,
    pub out_channels: usize,
    pub kernel: usize,
    pub stride: usize,
    /// The input's height and width.
    pub input: [usize; 2],
}

impl Layer {
    /// The output's height and width.
    pub fn output(&self) -> [usize; 2] {
        self.input.map(|side| (side - self.kernel) / self.stride + 1)
    }

    fn positions(&self) -> usize {
        let [h, w] = self.output();
        h * w
    }

    /// Values per patch: k·k·C.
    fn patch(&self) -> usize {
        self.kernel * self.kernel * self.channels
    }
}

/// The three layers' shapes, the seeds and the images per seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TorsoShape {
    pub layers: [Layer; 3],
    pub seeds: usize,
    pub rows: usize,
}

/// ReLU(conv3(ReLU(conv2(ReLU(conv1))))) of `first_patches` ([S, rows·P₁, k₁²], the first layer's
/// patches in its weight's order) as [S, rows, P₃·C₃], channels last; `weights` and `biases`
/// as the torso holds them ([S, out, in, k, k] and [S, out]). `None` where the tensors are not
/// on burn-flex, or are checkpointed: the caller composes the operations instead.
pub fn conv_torso(
    shape: TorsoShape,
    first_patches: Tensor<3>,
    weights: [Tensor<5>; 3],
    biases: [Tensor<2>; 3],
) -> Option<Tensor<3>> {
    let [w1, w2, w3] = weights.map(Tensor::into_dispatch);
    let [b1, b2, b3] = biases.map(Tensor::into_dispatch);
    let inputs = [first_patches.into_dispatch(), w1, b1, w2, b2, w3, b3];
    let autodiff =
        inputs.iter().fold(DispatchAutodiffContext::Disabled, |context, t| context.merge(t.autodiff));
    let output = match autodiff {
        DispatchAutodiffContext::Disabled => {
            let host = inputs.map(plain_flex);
            if host.iter().any(Option::is_none) {
                return None;
            }
            let host = host.map(Option::unwrap);
            let (output, _) = forward(shape, &host.each_ref(), false);
            DispatchTensor { kind: DispatchTensorKind::Flex(BackendTensor::Float(output)), autodiff }
        }
        DispatchAutodiffContext::Enabled(GradientCheckpointingStrategy::Disabled) => {
            let tracked = inputs.map(autodiff_flex);
            if tracked.iter().any(Option::is_none) {
                return None;
            }
            let output = tracked_forward(shape, tracked.map(Option::unwrap));
            let kind = DispatchTensorKind::Autodiff(Box::new(DispatchTensorKind::Flex(
                BackendTensor::Autodiff(output),
            )));
            DispatchTensor { kind, autodiff }
        }
        DispatchAutodiffContext::Enabled(_) => return None,
    };
    Some(Tensor::from_dispatch(output))
}

type AutodiffFlexTensor = burn::backend::tensor::FloatTensor<Autodiff<Flex>>;

fn plain_flex(tensor: DispatchTensor) -> Option<FlexTensor> {
    match tensor.kind {
        DispatchTensorKind::Flex(BackendTensor::Float(tensor)) => Some(tensor),
        _ => None,
    }
}

/// A tensor under autodiff on flex; an untracked one (data) becomes a graph leaf.
fn autodiff_flex(tensor: DispatchTensor) -> Option<AutodiffFlexTensor> {
    match tensor.kind {
        DispatchTensorKind::Autodiff(inner) => match *inner {
            DispatchTensorKind::Flex(BackendTensor::Autodiff(tensor)) => Some(tensor),
            _ => None,
        },
        DispatchTensorKind::Flex(BackendTensor::Float(tensor)) => {
            Some(<Autodiff<Flex> as burn::backend::AutodiffBackend>::from_inner(tensor))
        }
        _ => None,
    }
}

/// The operation in the autodiff graph: parents the first patches, then each layer's weight
/// and bias.
fn tracked_forward(shape: TorsoShape, inputs: [AutodiffFlexTensor; 7]) -> AutodiffFlexTensor {
    let nodes = inputs.each_ref().map(|t| t.node());
    let host = inputs.each_ref().map(|t| t.primitive());
    let keep = inputs.iter().any(|t| t.is_tracked());
    let (output, saved) = forward(shape, &host, keep);
    work::count_matmuls(work::Flops {
        forward: 0,
        backward: backward_flops(&shape, inputs.each_ref().map(|t| t.is_tracked())),
    });
    match TorsoBackward.prepare::<NoCheckpointing>(nodes).compute_bound().stateful() {
        OpsKind::Tracked(prep) => prep.finish(Arc::new(saved.expect("kept for a tracked weight")), output),
        OpsKind::UnTracked(prep) => prep.finish(output),
    }
}

/// The FLOPs [`backward`] will take for the parents marked in `tracked`: each trained layer's
/// weight gradient, and the input gradient of every layer after the first trained one.
fn backward_flops(shape: &TorsoShape, tracked: [bool; 7]) -> u64 {
    let earliest = (0..3).find(|&l| tracked[1 + 2 * l] || tracked[2 + 2 * l]).unwrap_or(3);
    let matmul = |layer: &Layer| {
        2 * (shape.seeds * shape.rows * layer.positions() * layer.patch() * layer.out_channels) as u64
    };
    (earliest..3)
        .map(|l| {
            u64::from(tracked[1 + 2 * l]) * matmul(&shape.layers[l])
                + u64::from(l > earliest) * matmul(&shape.layers[l])
        })
        .sum()
}

/// What the backward pass reads: the shape, each layer's patches and output, the weights in
/// patch order.
#[derive(Debug)]
struct Saved {
    shape: TorsoShape,
    first_patches: FlexTensor,
    /// The last layer's output, as handed on.
    output: FlexTensor,
    /// The second and third layers' patches, [S, rows·P, k²C] (the first's are `first_patches`).
    patches: [Vec<f32>; 3],
    /// The first and second layers' ReLU outputs [S, rows·P, C_out] (the third's is `output`).
    outputs: [Vec<f32>; 3],
    /// Per layer, [S, C_out, k²C] in (kernel row, kernel column, channel) order.
    weights: [Arc<Vec<f32>>; 3],
}

#[derive(Debug)]
struct TorsoBackward;

impl Backward<Flex, 7> for TorsoBackward {
    type State = Arc<Saved>;

    fn backward(self, ops: Ops<Self::State, 7>, grads: &mut Gradients, _: &mut Checkpointer) {
        let grad = grads.consume::<Flex>(&ops.node);
        let wanted = ops.parents.each_ref().map(Option::is_some);
        let computed = backward(&ops.state, host_slice(&grad).into_owned(), wanted);
        for (parent, grad) in ops.parents.into_iter().zip(computed) {
            if let (Some(parent), Some(grad)) = (parent, grad) {
                grads.register::<Flex>(parent.id, grad);
            }
        }
    }
}

/// A tensor's values in row-major order, borrowed where it is contiguous.
fn host_slice(tensor: &FlexTensor) -> std::borrow::Cow<'_, [f32]> {
    match tensor.as_slice::<f32>() {
        Some(values) => std::borrow::Cow::Borrowed(values),
        None => {
            std::borrow::Cow::Owned(tensor.to_contiguous().as_slice::<f32>().expect("f32 values").to_vec())
        }
    }
}

fn flex(values: Vec<f32>, shape: Vec<usize>) -> FlexTensor {
    FlexTensor::from_data(TensorData::new(values, shape))
}

/// The forward pass: the output [S, rows, P₃·C₃] and, where `keep`, what the backward pass needs.
fn forward(shape: TorsoShape, inputs: &[&FlexTensor; 7], keep: bool) -> (FlexTensor, Option<Saved>) {
    let TorsoShape { layers, seeds, rows } = shape;
    let mut patches: [Vec<f32>; 3] = Default::default();
    let mut outputs: [Vec<f32>; 3] = Default::default();
    let mut weights: [Arc<Vec<f32>>; 3] = Default::default();
    for (index, layer) in layers.iter().enumerate() {
        weights[index] = patch_ordered(inputs[1 + 2 * index], layer);
        let bias = host_slice(inputs[2 + 2 * index]);
        outputs[index] = if index == 0 {
            layer_forward(&host_slice(inputs[0]), &weights[0], &bias, layer, seeds, rows)
        } else {
            patches[index] = im2col(&outputs[index - 1], layer, seeds * rows);
            layer_forward(&patches[index], &weights[index], &bias, layer, seeds, rows)
        };
    }
    let last = &layers[2];
    let [_, _, last_output] = &mut outputs;
    let output = flex(std::mem::take(last_output), vec![seeds, rows, last.positions() * last.out_channels]);
    let saved = keep.then(|| Saved {
        shape,
        first_patches: inputs[0].clone(),
        output: output.clone(),
        patches,
        outputs,
        weights,
    });
    (output, saved)
}

/// ReLU(patches · Wᵀ + b) per seed: [rows·P, C_out].
fn layer_forward(
    patches: &[f32],
    weight: &[f32],
    bias: &[f32],
    layer: &Layer,
    seeds: usize,
    rows: usize,
) -> Vec<f32> {
    let (m, k, n) = (rows * layer.positions(), layer.patch(), layer.out_channels);
    let mut out = Vec::with_capacity(seeds * m * n);
    for seed in 0..seeds {
        // patches (m×k) · weightᵀ (k×n; the weight is n×k row-major).
        gemm_append(
            &mut out,
            [m, n, k],
            &patches[seed * m * k..][..m * k],
            [k, 1],
            &weight[seed * n * k..][..n * k],
            [1, k],
        );
    }
    work::count_matmuls(work::Flops { forward: 2 * (seeds * m * k * n) as u64, backward: 0 });
    for (seed_out, bias) in out.chunks_exact_mut(m * n).zip(bias.chunks_exact(n)) {
        add_bias_relu(seed_out, bias);
    }
    out
}

// The element-wise passes below are compiled for AVX-512 and AVX2 too and chosen at run time
// (`multiversion`): each value gets the same operations in the same order however wide the
// vectors, so the results are the same bits on every CPU.

/// Each row of `rows` (row-major, `bias.len()` columns) plus the bias, through the ReLU.
#[multiversion(targets("x86_64+avx512f+avx512bw+avx512vl", "x86_64+avx2"))]
fn add_bias_relu(rows: &mut [f32], bias: &[f32]) {
    for row in rows.chunks_exact_mut(bias.len()) {
        for (value, b) in row.iter_mut().zip(bias) {
            *value = (*value + b).max(0.0);
        }
    }
}

/// The gradient through the ReLU: zero where its output `output` was not positive.
#[multiversion(targets("x86_64+avx512f+avx512bw+avx512vl", "x86_64+avx2"))]
fn mask_by_relu(grad: &mut [f32], output: &[f32]) {
    for (g, &y) in grad.iter_mut().zip(output) {
        *g = if y > 0.0 { *g } else { 0.0 };
    }
}

/// The column sums of `rows` (row-major, `sums.len()` columns) added to `sums`, row by row.
fn add_column_sums(sums: &mut [f32], rows: &[f32]) {
    for row in rows.chunks_exact(sums.len()) {
        add_into(sums, row);
    }
}

/// `values` added to `into`, value by value.
#[multiversion(targets("x86_64+avx512f+avx512bw+avx512vl", "x86_64+avx2"))]
fn add_into(into: &mut [f32], values: &[f32]) {
    for (value, add) in into.iter_mut().zip(values) {
        *value += add;
    }
}

/// lhs (m×k) · rhs (k×n) as a new m×n row-major matrix, appended to `out` (written once, never
/// zeroed first); each operand given by its row and column strides.
fn gemm_append(
    out: &mut Vec<f32>,
    dims: [usize; 3],
    lhs: &[f32],
    lhs_strides: [usize; 2],
    rhs: &[f32],
    rhs_strides: [usize; 2],
) {
    let [m, n, _] = dims;
    out.reserve(m * n);
    let len = out.len();
    // SAFETY: the reserved m×n values after `len` are written by gemm (read_dst = false
    // overwrites every entry of dst) before the length covers them.
    unsafe {
        gemm_raw(out.as_mut_ptr().add(len), dims, lhs, lhs_strides, rhs, rhs_strides);
        out.set_len(len + m * n);
    }
}

/// dst = lhs · rhs, m×n row-major.
///
/// # Safety
/// `dst` must be valid for m×n row-major writes and must not alias `lhs` or `rhs`.
unsafe fn gemm_raw(
    dst: *mut f32,
    [m, n, k]: [usize; 3],
    lhs: &[f32],
    [lhs_rs, lhs_cs]: [usize; 2],
    rhs: &[f32],
    [rhs_rs, rhs_cs]: [usize; 2],
) {
    assert!(m == 0 || k == 0 || lhs.len() > (m - 1) * lhs_rs + (k - 1) * lhs_cs);
    assert!(k == 0 || n == 0 || rhs.len() > (k - 1) * rhs_rs + (n - 1) * rhs_cs);
    // SAFETY: the asserts keep every index the operands' strides reach inside their slices;
    // the caller vouches for dst.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst,
            1,
            n as isize,
            false,
            lhs.as_ptr(),
            lhs_cs as isize,
            lhs_rs as isize,
            rhs.as_ptr(),
            rhs_cs as isize,
            rhs_rs as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// The most weight tensors whose patch order [`patch_ordered`] keeps per thread.
const KEPT_WEIGHTS: usize = 32;

thread_local! {
    /// Recently reordered weights by their buffer and place in it. The buffer is held weakly:
    /// a weight's owner (Adam) can still write it in place, which parts it from the weak
    /// reference, and a buffer that is dropped or written is never mistaken for a kept one.
    static PATCH_ORDERED: RefCell<VecDeque<KeptOrder>> = RefCell::default();
}

/// A weight's buffer (weakly), its layout in it, and its values in patch order.
type KeptOrder = (Weak<Bytes>, Layout, Arc<Vec<f32>>);

/// [`patch_order`] of a weight tensor, kept for the tensors used most recently: the target
/// networks' and the acting networks' weights are read by many passes between changes, and
/// an online weight by every pass of a step.
fn patch_ordered(weight: &FlexTensor, layer: &Layer) -> Arc<Vec<f32>> {
    let buffer = weight.data_arc();
    PATCH_ORDERED.with(|kept| {
        let mut kept = kept.borrow_mut();
        kept.retain(|(held, _, _)| held.strong_count() > 0);
        let same = |(held, layout, _): &&KeptOrder| {
            std::ptr::eq(held.as_ptr(), Arc::as_ptr(&buffer)) && layout == weight.layout()
        };
        if let Some((_, _, ordered)) = kept.iter().find(same) {
            return ordered.clone();
        }
        let ordered = Arc::new(patch_order(&host_slice(weight), layer));
        kept.push_front((Arc::downgrade(&buffer), weight.layout().clone(), ordered.clone()));
        kept.truncate(KEPT_WEIGHTS);
        ordered
    })
}

/// Weights [S, out, C, k, k] in (kernel row, kernel column, channel) order per output channel.
fn patch_order(weight: &[f32], layer: &Layer) -> Vec<f32> {
    transposed_blocks(weight, layer.channels, layer.kernel * layer.kernel)
}

/// Weight gradients in patch order back to [S, out, C, k, k].
fn burn_order(weight: Vec<f32>, layer: &Layer) -> Vec<f32> {
    if layer.channels == 1 {
        return weight; // one channel: the two orders are the same
    }
    transposed_blocks(&weight, layer.kernel * layer.kernel, layer.channels)
}

/// Each block of `rows`×`cols` values of `values` (row-major) transposed: written in order,
/// read across (a block is a few kilobytes, in the first-level cache).
fn transposed_blocks(values: &[f32], rows: usize, cols: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(values.len());
    for block in values.chunks_exact(rows * cols) {
        for col in 0..cols {
            out.extend(block[col..].iter().step_by(cols).copied());
        }
    }
    out
}

/// Where each patch's runs start: per output position, per kernel row, the offset in one
/// image's channels-last map of the kernel row's k·C contiguous values (k neighbouring
/// positions' channel vectors, in the weight's patch order).
fn patch_runs(layer: &Layer) -> (Vec<usize>, usize) {
    let [_, width] = layer.input;
    let [out_h, out_w] = layer.output();
    let mut starts = Vec::with_capacity(out_h * out_w * layer.kernel);
    for oy in 0..out_h {
        for ox in 0..out_w {
            for ky in 0..layer.kernel {
                starts.push(((oy * layer.stride + ky) * width + ox * layer.stride) * layer.channels);
            }
        }
    }
    (starts, layer.kernel * layer.channels)
}

/// The patches of `images` channels-last maps: [images·P, k²C].
fn im2col(maps: &[f32], layer: &Layer, images: usize) -> Vec<f32> {
    let [h, w] = layer.input;
    let image = h * w * layer.channels;
    let (starts, run) = patch_runs(layer);
    let mut out = Vec::with_capacity(images * starts.len() * run);
    for map in maps.chunks_exact(image).take(images) {
        for &start in &starts {
            out.extend_from_slice(&map[start..start + run]);
        }
    }
    out
}

/// The patches' gradient summed back into the maps' gradient: the adjoint of [`im2col`].
fn col2im(patches: &[f32], layer: &Layer, images: usize) -> Vec<f32> {
    let [h, w] = layer.input;
    let image = h * w * layer.channels;
    let (starts, run) = patch_runs(layer);
    let mut maps = vec![0.0; images * image];
    for (map, image_patches) in maps.chunks_exact_mut(image).zip(patches.chunks_exact(starts.len() * run)) {
        for (&start, values) in starts.iter().zip(image_patches.chunks_exact(run)) {
            add_into(&mut map[start..start + run], values);
        }
    }
    maps
}

/// The gradients of the parents marked in `wanted` (first patches, then each layer's weight and
/// bias) from the output's gradient.
fn backward(saved: &Saved, output_grad: Vec<f32>, wanted: [bool; 7]) -> [Option<FlexTensor>; 7] {
    let TorsoShape { layers, seeds, rows } = saved.shape;
    let mut grads: [Option<FlexTensor>; 7] = Default::default();
    let mut grad = output_grad;
    let first_patches = host_slice(&saved.first_patches);
    let last_output = host_slice(&saved.output);
    // Each layer needs its input's gradient only if a layer before it is trained.
    let earliest = (0..3).find(|&l| wanted[1 + 2 * l] || wanted[2 + 2 * l]).unwrap_or(3);
    for index in (earliest..3).rev() {
        let layer = &layers[index];
        let (m, k, n) = (rows * layer.positions(), layer.patch(), layer.out_channels);
        // Through the ReLU: its output is positive exactly where its input was.
        let output: &[f32] = if index == 2 { &last_output } else { &saved.outputs[index] };
        mask_by_relu(&mut grad, output);
        if wanted[2 + 2 * index] {
            let mut bias = vec![0.0; seeds * n];
            for seed in 0..seeds {
                add_column_sums(&mut bias[seed * n..][..n], &grad[seed * m * n..][..m * n]);
            }
            grads[2 + 2 * index] = Some(flex(bias, vec![seeds, n]));
        }
        if wanted[1 + 2 * index] {
            let mut weight = Vec::with_capacity(seeds * n * k);
            for seed in 0..seeds {
                // dW (n×k) = gradᵀ (n×m) · patches (m×k).
                let patches: &[f32] = if index == 0 { &first_patches } else { &saved.patches[index] };
                let (g, p) = (&grad[seed * m * n..][..m * n], &patches[seed * m * k..][..m * k]);
                gemm_append(&mut weight, [n, k, m], g, [1, n], p, [k, 1]);
            }
            let [c, kk] = [layer.channels, layer.kernel];
            grads[1 + 2 * index] = Some(flex(burn_order(weight, layer), vec![seeds, n, c, kk, kk]));
        }
        if index > earliest {
            let mut patches = Vec::with_capacity(seeds * m * k);
            for seed in 0..seeds {
                // dpatches (m×k) = grad (m×n) · W (n×k).
                let (g, w) = (&grad[seed * m * n..][..m * n], &saved.weights[index][seed * n * k..][..n * k]);
                gemm_append(&mut patches, [m, k, n], g, [n, 1], w, [k, 1]);
            }
            grad = col2im(&patches, layer, seeds * rows);
        }
    }
    grads
}
