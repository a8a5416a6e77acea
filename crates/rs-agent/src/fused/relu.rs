//! The hidden layers' ReLU as one autodiff node whose backward step is the backend's
//! [`PopulationOps::population_relu_backward`], with the bits of Burn's `relu`.
//!
//! ```text
//! forward   y = relu(x)                        the inner backend's own relu
//! backward  ∂x = ∂y where x > 0, else +0       from the input x, as Burn's node takes it
//! ```
//!
//! Burn's node calls the inner backend's `relu_backward(x, ∂y)`; on ndarray that is its
//! default, `mask_fill(∂y, x ≤ 0, 0)`, a comparison and a fill that each iterate over
//! dynamic-rank views (a seventh of an Acrobot step on ndarray). Here ndarray makes the same
//! selection in one pass over contiguous values; every other backend keeps its own
//! `relu_backward` (flex's is already one pass).

use super::linear::float;
use crate::ops::PopulationOps;
use burn::backend::Autodiff;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::tensor::ops::FloatTensor;
use burn::tensor::{Tensor, TensorPrimitive};

/// `relu(x)` as one node of `Autodiff<I, C>`'s graph ([`PopulationOps::population_relu`] of
/// autodiff): the inner backend's relu forward, [`PopulationOps::population_relu_backward`]
/// backward.
pub(crate) fn autodiff<I: PopulationOps, C: CheckpointStrategy>(
    x: Tensor<Autodiff<I, C>, 3>,
) -> Tensor<Autodiff<I, C>, 3> {
    let xp = float(&x);
    let y = match ReluBackward
        .prepare::<C>([xp.node.clone()])
        .compute_bound()
        .stateful()
    {
        OpsKind::Tracked(prep) => {
            let y = I::relu(xp.primitive.clone());
            prep.finish(xp.primitive, y)
        }
        OpsKind::UnTracked(prep) => prep.finish(I::relu(xp.primitive)),
    };
    Tensor::from_primitive(TensorPrimitive::Float(y))
}

/// ndarray's `relu_backward` (Burn's default, `mask_fill(∂y, x ≤ 0, 0)`) in one pass: ∂y
/// where `x ≤ 0` is false (a NaN in x keeps its ∂y), +0 where it is true. `None` where either
/// tensor's values are not contiguous f32 on the host.
#[cfg(feature = "ndarray")]
pub(crate) fn host_backward<I: PopulationOps>(
    x: &FloatTensor<I>,
    grad: &FloatTensor<I>,
) -> Option<FloatTensor<I>> {
    use super::primitive;
    use burn::tensor::TensorMetadata;
    let shape = x.shape();
    if shape != grad.shape() || shape.num_dims() != 3 {
        return None;
    }
    let dims = shape.dims::<3>();
    let dx = I::host_values(x, |x| {
        I::host_values(grad, |g| {
            x.iter()
                .zip(g)
                .map(|(&x, &g)| if x <= 0.0 { 0.0 } else { g })
                .collect::<Vec<f32>>()
        })
    })
    .flatten()?;
    Some(primitive::<I>(dx, dims, &I::float_device(x)))
}

/// The ReLU's node in the autodiff graph; its state is the input x.
#[derive(Debug)]
struct ReluBackward;

impl<I: PopulationOps> Backward<I, 1> for ReluBackward {
    type State = FloatTensor<I>;

    fn backward(
        self,
        ops: Ops<Self::State, 1>,
        grads: &mut Gradients,
        _checkpointer: &mut Checkpointer,
    ) {
        let dy = grads.consume::<I>(&ops.node);
        let [parent] = ops.parents;
        if let Some(node) = parent {
            grads.register::<I>(node.id, I::population_relu_backward(ops.state, dy));
        }
    }
}
