//! The TD actor-critic's summed loss as one host kernel and one autodiff node, with the bits
//! of the Burn operations that [`crate::td::ActorCritic::losses`] composes and of their
//! gradients.
//!
//! For one transition per agent k (`value` u_k or V_k `[P, 1, 1]`, `log_probs` `[P, 1, A]`):
//!
//! ```text
//! critic loss_k  the owner branch's: neutral (β_k = 0)   δ = y − V,  δ²
//!                                    log space (paper)   (e^u · (e^{τ−u} − 1))²
//!                                    log space (relative) (e^{τ−sg u} − e^{u−sg u})²
//!                                    linear space        (V̄* − V̄)²
//! actor loss_k   −A_k · log π_k(a_k|s_k)
//! loss           Σ_k [frozen_k ? 0 : w_k · (critic loss_k + actor loss_k)]
//! ```
//!
//! Burn records this as up to eighteen operations (the branches' masks and merges, the
//! squares, the gather, the weights, the frozen agents' mask and the sum) and as many more
//! detached ones. Here it is one node whose parents are the critic's output on s and the
//! actor's log-probabilities. The forward pass performs, element by element, the f32
//! operations of Burn's forward pass, so the per-agent numbers are Burn's. The backward pass
//! performs those of Burn's backward pass in its order:
//!
//! - the sum's ones times the root's gradient;
//! - the frozen agents' zeros;
//! - times w;
//! - the addition passed to both terms;
//! - each merge's zeros for the agents it overwrites;
//! - a square `x·x` as (g·x) + (g·x);
//! - `exp` as g·e^x;
//! - a subtraction's negation for its right-hand side;
//! - each branch's mask's zeros;
//! - the value's three branch contributions added;
//! - the gather's scatter into zeros (0 + g).
//!
//! Everything happens in exact IEEE f32 arithmetic, with no fused multiply-add, so the kernel
//! needs no particular CPU. `tests/it/fused.rs` compares every bit of the per-agent numbers
//! and of both gradients with Burn's composed operations, for every mix of branches, both loss
//! forms, frozen agents, loss weights and signed zeros.
//!
//! The loss's own value (the sum) is not what Burn's `sum` gives bit for bit (a left-to-right
//! f32 sum). Nothing reads it: the update needs its gradient and the per-agent numbers.

use super::linear::float;
use super::primitive;
use crate::ops::{FusedTdLoss, PopulationOps};
use burn::backend::Autodiff;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::tensor::ops::FloatTensor;
use burn::tensor::{Tensor, TensorPrimitive};
use rs_settings::CriticLoss;
use std::sync::Arc;

pub use crate::ops::{AgentTerms, Branch, TdLossPlan, TdLossStep};

/// Agent k's critic loss, advantage and certainty equivalent, the way Burn's composed
/// operations compute the owner branch's (the merges select the owner's; the other branches'
/// values are discarded).
fn owner_terms(plan: &TdLossPlan, step: &TdLossStep, k: usize, v: f32) -> (f32, f32, f32) {
    let (beta, scale) = (plan.beta[k], plan.actor_scale[k]);
    match plan.branch[k] {
        Branch::Neutral => {
            let delta = target(&step.neutral_target, k) - v;
            (delta * delta, delta, v)
        }
        Branch::Log => {
            let tau = target(&step.log_target, k);
            let ce = v / beta;
            match plan.form {
                CriticLoss::Paper => {
                    let diff = v.exp() * ((tau - v).exp() - 1.0);
                    (diff * diff, scale * diff, ce)
                }
                CriticLoss::Relative => {
                    let ratio = (tau - v).exp();
                    let u0 = v; // sg(u)
                    let x = ratio - (v - u0).exp();
                    (x * x, scale * (ratio - 1.0), ce)
                }
            }
        }
        Branch::Linear => {
            let diff = target(&step.linear_target, k) - v;
            let ce = v.max(1e-30f64 as f32).ln() / beta;
            (diff * diff, scale * diff, ce)
        }
    }
}

fn target(t: &Option<Vec<f32>>, k: usize) -> f32 {
    t.as_ref().expect("the plan's branches have their targets")[k]
}

/// The gradient at the summed loss's per-agent terms: ones · g₀, the frozen agents' zeros,
/// times w (Burn's `sum`, `mask_fill` and `mul` backward, in that order).
fn term_grad(step: &TdLossStep, k: usize, g0: f32) -> f32 {
    let mut g = 1.0 * g0;
    if step.frozen.as_ref().is_some_and(|f| f[k]) {
        g = 0.0;
    }
    if let Some(w) = &step.weight {
        g *= w[k];
    }
    g
}

/// ∂value_k: the three branches' contributions, each from its own chain of Burn's backward
/// operations (a branch that does not own agent k gets the merge's zero and still runs its
/// chain, as Burn's does, so that the signs of zeros and NaNs are Burn's).
fn agent_value_grad(plan: &TdLossPlan, step: &TdLossStep, k: usize, v: f32, g: f32) -> f32 {
    let mixed = plan.mixed();
    let owner = plan.branch[k];
    // A merge passes g to the owner's loss and +0 to the others'.
    let upstream = |b: Branch| if !mixed || owner == b { g } else { 0.0 };
    let mut total: Option<f32> = None;
    let mut add = |c: f32| total = Some(total.map_or(c, |t| c + t));
    if plan.has(Branch::Neutral) {
        // δ = y − V, δ²: (g·δ) + (g·δ), then the subtraction's negation.
        let delta = target(&step.neutral_target, k) - v;
        let u = upstream(Branch::Neutral);
        add(-((u * delta) + (u * delta)));
    }
    if plan.has(Branch::Log) {
        let outside = mixed && owner != Branch::Log;
        let u = if outside { 0.0 } else { v };
        let tau = target(&step.log_target, k);
        let gl = upstream(Branch::Log);
        let c = match plan.form {
            CriticLoss::Paper => {
                // diff = e^u · m, m = e^{τ−u} − 1
                let (eu, ed) = (u.exp(), (tau - u).exp());
                let m = ed - 1.0;
                let diff = eu * m;
                let g_diff = (gl * diff) + (gl * diff);
                // the product: to e^u times m, to m times e^u; m's subtraction passes it on
                let (g_eu, g_ed) = (g_diff * m, g_diff * eu);
                // exp backward; τ − u's negation; the two contributions to u added
                let from_sub = -(g_ed * ed);
                let from_exp = g_eu * eu;
                from_exp + from_sub
            }
            CriticLoss::Relative => {
                // x = e^{τ−sg u} − e^{u−sg u}
                let u0 = u; // sg(u)
                let e2 = (u - u0).exp();
                let x = (tau - u).exp() - e2;
                let g_x = (gl * x) + (gl * x);
                -g_x * e2
            }
        };
        // the mask's zeros for the agents outside the branch
        add(if outside { 0.0 } else { c });
    }
    if plan.has(Branch::Linear) {
        let outside = mixed && owner != Branch::Linear;
        let vn = if outside { 1.0 } else { v };
        let diff = target(&step.linear_target, k) - vn;
        let u = upstream(Branch::Linear);
        let c = -((u * diff) + (u * diff));
        add(if outside { 0.0 } else { c });
    }
    total.expect("a plan has at least one branch")
}

/// The forward pass on host values: each agent's numbers, its advantage A_k (which the
/// backward pass needs again) and the summed loss.
pub fn forward(
    plan: &TdLossPlan,
    step: &TdLossStep,
    value: &[f32],
    log_probs: &[f32],
) -> (Vec<AgentTerms>, Vec<f32>, f32) {
    let a = log_probs.len() / value.len();
    let mut loss = 0.0;
    let mut advantages = Vec::with_capacity(value.len());
    let terms = (0..value.len())
        .map(|k| {
            let (critic, advantage, ce) = owner_terms(plan, step, k, value[k]);
            advantages.push(advantage);
            // actor loss = log π(a|s) · (−A)
            let t = [critic, log_probs[k * a + step.actions[k]] * -advantage, ce];
            let mut term = t[0] + t[1];
            if let Some(w) = &step.weight {
                term *= w[k];
            }
            if !step.frozen.as_ref().is_some_and(|f| f[k]) {
                loss += term;
            }
            t
        })
        .collect();
    (terms, advantages, loss)
}

/// The backward pass on host values for the root's gradient `g0`, with the forward pass's
/// advantages and A actions: (∂value `[P]`, ∂log π `[P·A]`).
pub fn backward(
    plan: &TdLossPlan,
    step: &TdLossStep,
    value: &[f32],
    advantages: &[f32],
    num_actions: usize,
    g0: f32,
) -> (Vec<f32>, Vec<f32>) {
    let p = value.len();
    let a = num_actions;
    let mut dv = Vec::with_capacity(p);
    let mut dlp = vec![0.0f32; p * a];
    for k in 0..p {
        let g = term_grad(step, k, g0);
        dv.push(agent_value_grad(plan, step, k, value[k], g));
        // the actor's term: g · (−A), scattered into zeros at the action
        dlp[k * a + step.actions[k]] = 0.0 + g * -advantages[k];
    }
    (dv, dlp)
}

/// The summed loss as one node, with each agent's numbers, or the arguments back where the
/// node does not apply (a backend other than autodiff over flex or ndarray, more than one
/// transition per agent, a non-contiguous tensor).
pub fn try_fused_td_loss<B: PopulationOps>(
    value: Tensor<B, 3>,
    log_probs: Tensor<B, 3>,
    plan: &Arc<TdLossPlan>,
    step: &TdLossStep,
) -> FusedTdLoss<B> {
    B::fused_td_loss(value, log_probs, plan, step)
}

/// Whether [`try_fused_td_loss`] fuses on backend `B` (autodiff over flex or ndarray) for one
/// transition per agent.
pub fn fuses_on<B: PopulationOps>() -> bool {
    B::FUSES_TD_LOSS
}

/// The summed loss as one node of `Autodiff<I, C>`'s graph, computed on the inner backend's
/// host values ([`PopulationOps::fused_td_loss`] of autodiff).
pub(crate) fn autodiff<I: PopulationOps, C: CheckpointStrategy>(
    value: Tensor<Autodiff<I, C>, 3>,
    log_probs: Tensor<Autodiff<I, C>, 3>,
    plan: &Arc<TdLossPlan>,
    step: &TdLossStep,
) -> FusedTdLoss<Autodiff<I, C>> {
    let [p, n, one] = value.dims();
    let [lp, ln, a] = log_probs.dims();
    let fits = I::HOST.is_some()
        && n == 1
        && one == 1
        && (lp, ln) == (p, 1)
        && plan.branch.len() == p
        && step.actions.len() == p
        && step.actions.iter().all(|&x| x < a);
    if !fits {
        return Err((value, log_probs));
    }
    let (vp, lpp) = (float(&value), float(&log_probs));
    let Some((v, lp)) = I::host_values(&vp.primitive, <[f32]>::to_vec)
        .zip(I::host_values(&lpp.primitive, <[f32]>::to_vec))
    else {
        return Err((value, log_probs));
    };
    let (terms, advantages, loss) = forward(plan, step, &v, &lp);
    let device = I::float_device(&vp.primitive);
    let out = I::float_from_data(burn::tensor::TensorData::new(vec![loss], [1]), &device);
    let node = match TdLossBackward
        .prepare::<C>([vp.node.clone(), lpp.node.clone()])
        .compute_bound()
        .stateful()
    {
        OpsKind::Tracked(prep) => prep.finish(
            TdLossState {
                plan: Arc::clone(plan),
                step: step.clone(),
                value: v,
                advantages,
                num_actions: a,
            },
            out,
        ),
        OpsKind::UnTracked(prep) => prep.finish(out),
    };
    Ok((Tensor::from_primitive(TensorPrimitive::Float(node)), terms))
}

/// What the backward pass needs: the plan, the step, the critic's values and the forward
/// pass's advantages (it recomputes every other intermediate value), and the number of actions.
#[derive(Debug, Clone)]
struct TdLossState {
    plan: Arc<TdLossPlan>,
    step: TdLossStep,
    value: Vec<f32>,
    advantages: Vec<f32>,
    num_actions: usize,
}

/// The summed loss's node in the autodiff graph.
#[derive(Debug)]
struct TdLossBackward;

impl<I: PopulationOps> Backward<I, 2> for TdLossBackward {
    type State = TdLossState;

    fn backward(
        self,
        ops: Ops<Self::State, 2>,
        grads: &mut Gradients,
        _checkpointer: &mut Checkpointer,
    ) {
        let state = ops.state;
        let grad: FloatTensor<I> = grads.consume::<I>(&ops.node);
        let device = I::float_device(&grad);
        // the root's gradient, one value (1 for `loss.backward()`)
        let g0 = I::host_values(&grad, |g| g[0]).unwrap_or_else(|| {
            Tensor::<I, 1>::from_primitive(TensorPrimitive::Float(grad))
                .into_data()
                .iter::<f32>()
                .next()
                .unwrap_or(1.0)
        });
        let (dv, dlp) = backward(
            &state.plan,
            &state.step,
            &state.value,
            &state.advantages,
            state.num_actions,
            g0,
        );
        let p = state.value.len();
        let a = state.num_actions;
        let [value_node, log_probs_node] = ops.parents;
        if let Some(node) = value_node {
            grads.register::<I>(node.id, primitive::<I>(dv, [p, 1, 1], &device));
        }
        if let Some(node) = log_probs_node {
            grads.register::<I>(node.id, primitive::<I>(dlp, [p, 1, a], &device));
        }
    }
}
