//! A network of one hidden layer — the paper's actor and critic — as one autodiff node on
//! Burn's CPU backends, with the bits of its three nodes ([`super::linear`], the ReLU,
//! [`super::linear`]) and so of Burn's `relu(x.matmul(W₁) + b₁).matmul(W₂) + b₂`.
//!
//! For one row per agent (x `[P, 1, in]`, W₁ `[P, in, h]`, b₁ `[P, 1, h]`, W₂ `[P, h, out]`,
//! b₂ `[P, 1, out]`):
//!
//! ```text
//! forward   a  = x·W₁ + b₁             [P, 1, h]
//!           z  = relu(a)               [P, 1, h]
//!           y  = z·W₂ + b₂             [P, 1, out]
//! backward  ∂b₂ = ∂y,  ∂W₂ = zᵀ·∂y
//!           ∂z = ∂y·W₂ᵀ
//!           ∂a = ∂z where a > 0         the backend's ReLU backward step
//!           ∂b₁ = ∂a,  ∂W₁ = xᵀ·∂a,  ∂x = ∂a·W₁ᵀ (when x is tracked)
//! ```
//!
//! Each step is the very kernel or backend operation the three nodes call, on the same
//! values, so outputs and gradients are the same bits (`tests/it/fused.rs`). One node instead
//! of three saves the graph two nodes, and two gradients registered and consumed, on each
//! forward pass with a graph: a Cart-Pole learning update is dominated by such per-node
//! costs. Where a layer is not fused (see [`super::linear`]), the network is its three nodes.

use super::linear::{Dims, backward_host, float, forward_host};
use crate::ops::{FusedMlp, PopulationOps};
use burn::backend::Autodiff;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::tensor::backend::Backend;
use burn::tensor::ops::FloatTensor;
use burn::tensor::{Tensor, TensorPrimitive};

/// The network `[w₁, b₁, w₂, b₂]` on `x` as one node of `Autodiff<I, C>`'s graph
/// ([`PopulationOps::fused_mlp`] of autodiff), or the arguments back where a layer is not one
/// the host kernels reproduce. `[P, 1, in] → [P, 1, out]`.
pub(crate) fn autodiff<I: PopulationOps, C: CheckpointStrategy>(
    x: Tensor<Autodiff<I, C>, 3>,
    params: [Tensor<Autodiff<I, C>, 3>; 4],
) -> FusedMlp<Autodiff<I, C>> {
    let [w1, b1, w2, b2] = &params;
    let dims = Dims::of(&x, w1, b1).zip(Dims::of_layer(x.dims()[0], w2, b2));
    let Some((d1, d2)) = dims.filter(|(d1, d2)| d1.output == d2.input) else {
        return Err((x, params));
    };
    let xp = float(&x);
    let [w1p, b1p, w2p, b2p] = params.each_ref().map(float);
    let Some(a) = forward_host::<I>(&xp.primitive, &w1p.primitive, &b1p.primitive, d1) else {
        return Err((x, params));
    };
    let z = I::relu(a.clone());
    let Some(y) = forward_host::<I>(&z, &w2p.primitive, &b2p.primitive, d2) else {
        return Err((x, params));
    };
    let nodes = [
        xp.node.clone(),
        w1p.node.clone(),
        b1p.node.clone(),
        w2p.node.clone(),
        b2p.node.clone(),
    ];
    let y = match MlpBackward.prepare::<C>(nodes).compute_bound().stateful() {
        OpsKind::Tracked(prep) => prep.finish(
            MlpState {
                x: xp.primitive,
                w1: w1p.primitive,
                w2: w2p.primitive,
                a,
                z,
                dims: [d1, d2],
            },
            y,
        ),
        OpsKind::UnTracked(prep) => prep.finish(y),
    };
    Ok(Tensor::from_primitive(TensorPrimitive::Float(y)))
}

/// What the backward pass needs: the input, the weights, the hidden layer before and after
/// the ReLU (inner primitives), and both layers' sizes.
#[derive(Debug, Clone)]
struct MlpState<I: Backend> {
    x: FloatTensor<I>,
    w1: FloatTensor<I>,
    w2: FloatTensor<I>,
    a: FloatTensor<I>,
    z: FloatTensor<I>,
    dims: [Dims; 2],
}

/// The network's node in the autodiff graph.
#[derive(Debug)]
struct MlpBackward;

impl<I: PopulationOps> Backward<I, 5> for MlpBackward {
    type State = MlpState<I>;

    fn backward(
        self,
        ops: Ops<Self::State, 5>,
        grads: &mut Gradients,
        _checkpointer: &mut Checkpointer,
    ) {
        let MlpState {
            x,
            w1,
            w2,
            a,
            z,
            dims: [d1, d2],
        } = ops.state;
        let dy = grads.consume::<I>(&ops.node);
        let [node_x, node_w1, node_b1, node_w2, node_b2] = ops.parents;
        let first_layer = node_x.is_some() || node_w1.is_some() || node_b1.is_some();
        // the output layer: ∂z = ∂y·W₂ᵀ, ∂W₂ = zᵀ·∂y, ∂b₂ = ∂y
        let (dz, dw2) = backward_host::<I>(z, w2, &dy, d2, first_layer, node_w2.is_some());
        if let (Some(node), Some(dw2)) = (node_w2, dw2) {
            grads.register::<I>(node.id, dw2);
        }
        if let Some(node) = node_b2 {
            grads.register::<I>(node.id, dy);
        }
        let Some(dz) = dz else { return };
        // the ReLU: ∂a = ∂z where a > 0
        let da = I::population_relu_backward(a, dz);
        // the hidden layer: ∂x = ∂a·W₁ᵀ, ∂W₁ = xᵀ·∂a, ∂b₁ = ∂a
        let (dx, dw1) = backward_host::<I>(x, w1, &da, d1, node_x.is_some(), node_w1.is_some());
        if let (Some(node), Some(dx)) = (node_x, dx) {
            grads.register::<I>(node.id, dx);
        }
        if let (Some(node), Some(dw1)) = (node_w1, dw1) {
            grads.register::<I>(node.id, dw1);
        }
        if let Some(node) = node_b1 {
            grads.register::<I>(node.id, da);
        }
    }
}
