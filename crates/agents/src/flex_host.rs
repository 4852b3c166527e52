//! burn-flex tensors as host memory: where this project's own loops (the fused torso, Adam)
//! read and write a tensor's values in place rather than through burn's `into_data` and
//! `from_data`, each of which copies them (and `from_data` once more to realign them).

use burn::backend::flex::FlexTensor;
use burn::backend::{BackendTensor, DispatchAutodiffContext, DispatchTensor, DispatchTensorKind};
use burn::tensor::Tensor;

/// The flex tensor of `tensor` outside autodiff, or `tensor` back (boxed) where it is another
/// backend's or under autodiff.
pub(crate) fn into_flex<const D: usize>(tensor: Tensor<D>) -> Result<FlexTensor, Box<Tensor<D>>> {
    let dispatch = tensor.into_dispatch();
    match dispatch {
        DispatchTensor {
            kind: DispatchTensorKind::Flex(BackendTensor::Float(tensor)),
            autodiff: DispatchAutodiffContext::Disabled,
        } => Ok(tensor),
        other => Err(Box::new(Tensor::from_dispatch(other))),
    }
}

/// A flex tensor as a tensor outside autodiff.
pub(crate) fn from_flex<const D: usize>(tensor: FlexTensor) -> Tensor<D> {
    let kind = DispatchTensorKind::Flex(BackendTensor::Float(tensor));
    Tensor::from_dispatch(DispatchTensor { kind, autodiff: DispatchAutodiffContext::Disabled })
}

/// Whether `tensor` is f32 values in row-major order that start its buffer and fill it.
pub(crate) fn is_whole(tensor: &FlexTensor) -> bool {
    let len = tensor.layout().shape().num_elements();
    // `as_slice` is `None` for another dtype; the offsets say the values start the buffer.
    tensor.as_slice::<f32>().is_some()
        && tensor.layout().contiguous_offsets() == Some((0, len))
        && tensor.storage::<f32>().len() == len
}

/// The values of a tensor that [`is_whole`], to write in place (copied first where the buffer
/// is shared).
pub(crate) fn values_mut(tensor: &mut FlexTensor) -> &mut [f32] {
    assert!(is_whole(tensor), "a tensor that fills its buffer");
    tensor.storage_mut::<f32>()
}
