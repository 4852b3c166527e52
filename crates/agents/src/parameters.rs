//! Parameter plumbing between burn modules and the rest of the agent: a trained module held so
//! that Adam steps each parameter in place ([`Trained`]), and its parameters and gradients
//! read and written by path for snapshots and the numerics check ([`OwnNetworks`]).

use std::collections::HashMap;

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::tensor::{Gradients, Tensor, TensorData};

use crate::snapshot::{NamedTensor, SnapshotError};

/// A method's own trained networks (one burn module), stepped in place by the steps' Adams
/// and saved by parameter path in snapshots.
pub trait OwnNetworks {
    /// Replaces every trained parameter, in Adam's order, by `step` of its value (flat, without
    /// autodiff, in its own buffer) and of its gradient (flat), taken out of `gradients`: `None`
    /// where the step's losses did not reach it.
    fn step(&mut self, gradients: &mut Gradients, step: &mut ParameterStep<'_>);
    /// Every parameter, named `prefix.path`.
    fn save(&self, prefix: &str, out: &mut Vec<NamedTensor>);
    /// The parameters Adam steps (those of [`Self::parameters`]), named `prefix.path`.
    fn save_trained(&self, prefix: &str, out: &mut Vec<NamedTensor>);
    /// Overwrites every parameter with the tensor named `prefix.path`, which it removes.
    fn load(&mut self, prefix: &str, tensors: &mut HashMap<String, NamedTensor>)
    -> Result<(), SnapshotError>;
    /// Every parameter's gradient in `gradients`, named `prefix.path` (zeros where none).
    fn gradients(&self, prefix: &str, gradients: &mut Gradients, out: &mut Vec<NamedTensor>);
}

/// A burn module held so that the optimiser can update it in place. Empty only where a
/// [`BuildContext`] has no spec or networks, which never trains.
pub struct Trained<M>(Option<M>);

impl<M: Module> Trained<M> {
    pub fn new(module: M) -> Self {
        Self(Some(module))
    }

    /// The empty holder of a [`BuildContext`](crate::methods::contract::BuildContext) that has no
    /// spec or networks.
    pub(crate) fn unbuilt() -> Self {
        Self(None)
    }

    pub fn get(&self) -> &M {
        self.0.as_ref().expect("the networks are built and back after each step")
    }

    /// Replaces the module by `f` of it (a momentum update, a load).
    pub fn map(&mut self, f: impl FnOnce(M) -> M) {
        let module = self.0.take().expect("the networks are built and back after each step");
        self.0 = Some(f(module));
    }
}

impl<M: Module> OwnNetworks for Trained<M> {
    fn step(&mut self, gradients: &mut Gradients, step: &mut ParameterStep<'_>) {
        self.map(|module| module.map(&mut StepEach { gradients, step }));
    }

    fn save(&self, prefix: &str, out: &mut Vec<NamedTensor>) {
        self.get().visit(&mut Collect {
            path: vec![prefix.to_string()],
            out,
            gradients: None,
            trained_only: false,
        });
    }

    fn save_trained(&self, prefix: &str, out: &mut Vec<NamedTensor>) {
        self.get().visit(&mut Collect {
            path: vec![prefix.to_string()],
            out,
            gradients: None,
            trained_only: true,
        });
    }

    fn load(
        &mut self,
        prefix: &str,
        tensors: &mut HashMap<String, NamedTensor>,
    ) -> Result<(), SnapshotError> {
        let mut error = None;
        self.map(|module| {
            let mut mapper = Load { path: vec![prefix.to_string()], tensors, error: None };
            let module = module.map(&mut mapper);
            error = mapper.error;
            module
        });
        error.map_or(Ok(()), |e| Err(SnapshotError::Mismatch(e)))
    }

    fn gradients(&self, prefix: &str, gradients: &mut Gradients, out: &mut Vec<NamedTensor>) {
        let grads = GradientsParams::from_module(gradients, self.get());
        let mut collect =
            Collect { path: vec![prefix.to_string()], out, gradients: Some(&grads), trained_only: false };
        self.get().visit(&mut collect);
    }
}

/// What an optimiser does to one trained parameter: its new value (flat) from its value and
/// gradient (flat, `None` where the step's losses did not reach it).
pub type ParameterStep<'a> = dyn FnMut(Tensor<1>, Option<Tensor<1>>) -> Tensor<1> + 'a;

/// Replaces every trained parameter (one that requires a gradient: not CURL's key encoder) by
/// its step. The value is taken out of the module, not cloned, so that where nothing else holds
/// its buffer the step writes it in place.
struct StepEach<'a, 'b> {
    gradients: &'a mut Gradients,
    step: &'a mut ParameterStep<'b>,
}

impl ModuleMapper for StepEach<'_, '_> {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        if !param.val().is_require_grad() {
            return param;
        }
        let (id, value, mapper) = param.consume();
        let shape = value.shape();
        let length = shape.num_elements();
        let gradient = value.grad_remove(self.gradients).map(|g| g.reshape([length]));
        let stepped = (self.step)(value.inner().reshape([length]), gradient);
        Param::from_mapped_value(id, Tensor::from_inner(stepped.reshape(shape)).require_grad(), mapper)
    }
}

/// Collects parameters (or, given `gradients`, their gradients) by path.
struct Collect<'a> {
    path: Vec<String>,
    out: &'a mut Vec<NamedTensor>,
    gradients: Option<&'a GradientsParams>,
    /// Only the parameters that require a gradient.
    trained_only: bool,
}

impl ModuleVisitor for Collect<'_> {
    fn enter_module(&mut self, name: &str, _container_type: &str) {
        self.path.push(name.to_string());
    }

    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.pop();
    }

    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let value = param.val();
        if self.trained_only && !value.is_require_grad() {
            return;
        }
        let shape = value.dims().to_vec();
        let values = match self.gradients {
            None => value.into_data(),
            Some(gradients) => match gradients.get::<D>(param.id) {
                Some(gradient) => gradient.into_data(),
                None => value.zeros_like().into_data(),
            },
        };
        self.out.push(NamedTensor {
            name: self.path.join("."),
            shape,
            values: values.try_to_vec::<f32>().expect("parameters are f32"),
        });
    }
}

/// Replaces each parameter by the saved tensor of the same path.
struct Load<'a> {
    path: Vec<String>,
    tensors: &'a mut HashMap<String, NamedTensor>,
    error: Option<String>,
}

impl ModuleMapper for Load<'_> {
    fn enter_module(&mut self, name: &str, _container_type: &str) {
        self.path.push(name.to_string());
    }

    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.pop();
    }

    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let name = self.path.join(".");
        let expected = param.lazy_shape().to_vec();
        match self.tensors.remove(&name) {
            Some(saved) if saved.shape == expected => {
                let device = param.lazy_device();
                let tensor = Tensor::from_data(TensorData::new(saved.values, saved.shape), &device);
                let id = param.id;
                param.transform_for_load(tensor, id)
            }
            found => {
                if self.error.is_none() {
                    self.error = Some(match found {
                        Some(saved) => format!(
                            "parameter '{name}' has shape {:?} in the snapshot, {expected:?} in this agent",
                            saved.shape
                        ),
                        None => format!("the snapshot lacks parameter '{name}'"),
                    });
                }
                param
            }
        }
    }
}
