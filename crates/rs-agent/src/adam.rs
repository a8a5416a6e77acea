//! Adam for a population: element-wise, with a learning rate, a step count and a freeze flag
//! per agent.
//!
//! Burn's `Adam` takes one scalar learning rate for the whole module; a learning-rate grid
//! trained as one population needs one per agent. This optimizer performs, for agent k,
//! exactly the arithmetic of Burn 0.21's `Adam` (same operations, same order, f32 factors),
//! so with equal rates it reproduces Burn's optimizer bit for bit (tested):
//!
//! ```text
//! m ← β1·m + (1−β1)·g            v ← β2·v + (1−β2)·g²          t ← t + 1
//! c ← √(1−β2^t) / (1−β1^t)       θ ← θ − lr_k · (c·m) / (√v + ε·√(1−β2^t))
//! ```
//!
//! which is PyTorch's Adam rearranged. Defaults are PyTorch's (β1 0.9, β2 0.999, ε 1e-8), not
//! Burn's (ε 1e-5, which would swamp the ~1e-6 gradients that β = 0.001 produces). There is no
//! global-norm gradient clipping: it would couple the agents.
//!
//! One departure from Burn's arithmetic: moments that fall below `f32::MIN_POSITIVE`
//! (subnormal) are set to zero, as flush-to-zero hardware would. A parameter whose gradient
//! stays zero (a dead ReLU unit) has m decaying by β1 a step until it sticks at the smallest
//! subnormal (β1 · 2^-149 rounds back to 2^-149), and subnormal arithmetic is much slower on
//! x86, so such moments made the optimizer slower and slower as a run went on (the test
//! `subnormal_moments_are_flushed_to_zero` shows the sticking). Values above 1.2e-38 are
//! untouched, so the bit-for-bit equality with Burn holds wherever Burn's moments are normal.
//!
//! An agent that is not active in a step (its episode budget is spent) keeps its parameters,
//! moments and step count exactly.
//!
//! Every parameter of the network is updated in one pass: the gradients are flattened into
//! one `[P, n]` tensor (n = parameters per agent), updated element-wise, and split back. The
//! arithmetic per element is the same as per parameter tensor; the number of tensor operations
//! per step no longer grows with the number of layers. Per-agent factors are applied as scalars
//! when the agents share them (bias corrections while every active agent is at the same step,
//! the learning rate when all rates are equal) and as full `[P, n]` tensors otherwise: the same
//! f32 operation per element, without the backends' slow broadcasting of `[P, 1]` columns.

use crate::population::PopulationMlp;
use crate::{float_options, float_tensor};
use burn::config::Config;
use burn::module::Param;
use burn::tensor::backend::{AutodiffBackend, Backend};
use burn::tensor::{FloatDType, Int, Tensor, TensorData};
use serde::{Deserialize, Serialize};

/// Adam's hyper-parameters (learning rates are per agent, given to [`PopulationAdam::new`]).
#[derive(Config, Debug, PartialEq)]
pub struct PopulationAdamConfig {
    /// Decay of the first moment. Default 0.9 (PyTorch).
    #[config(default = 0.9)]
    pub beta_1: f32,
    /// Decay of the second moment. Default 0.999 (PyTorch).
    #[config(default = 0.999)]
    pub beta_2: f32,
    /// Added to √v. Default 1e-8 (PyTorch; Burn's default is 1e-5).
    #[config(default = 1e-8)]
    pub epsilon: f32,
}

impl PopulationAdamConfig {
    /// An optimizer for a network with parameters of `net_shapes` (`[P, a, b]` each, see
    /// [`param_shapes`]), with one learning rate per agent.
    pub fn init<B: Backend>(
        &self,
        lrs: &[f64],
        net_shapes: &[[usize; 3]],
        device: &B::Device,
    ) -> PopulationAdam<B> {
        let p = lrs.len();
        let n = net_shapes.iter().map(|s| s[1] * s[2]).sum();
        let lr: Vec<f32> = lrs.iter().map(|&l| l as f32).collect();
        PopulationAdam {
            config: self.clone(),
            lr_factor: Factor::new(&lr, n, device),
            frozen: None,
            lr,
            time: vec![0; p],
            shapes: net_shapes.to_vec(),
            m: Tensor::zeros([p, n], float_options::<B>(device)),
            v: Tensor::zeros([p, n], float_options::<B>(device)),
        }
    }
}

/// Adam's state for P agents. See the [module documentation](self).
#[derive(Debug, Clone)]
pub struct PopulationAdam<B: Backend> {
    config: PopulationAdamConfig,
    lr: Vec<f32>,
    /// The learning rates as a multiplier of `[P, n]` tensors (built once).
    lr_factor: Factor<B>,
    /// Row masks for the current set of frozen agents (rebuilt when it changes).
    frozen: Option<FrozenRows<B>>,
    time: Vec<u32>,
    /// Shapes of the network's parameters, in the order of [`PopulationMlp::params`].
    shapes: Vec<[usize; 3]>,
    /// First moments of every parameter, flattened per agent: `[P, n]`.
    m: Tensor<B, 2>,
    /// Second moments, `[P, n]`.
    v: Tensor<B, 2>,
}

/// Adam's state as plain numbers, for checkpoints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AdamSnapshot {
    /// Per-agent step counts.
    pub time: Vec<u32>,
    /// The network's parameter shapes.
    pub shapes: Vec<[usize; 3]>,
    /// First moments, `[P, n]` row-major (agent k's n values, parameter after parameter).
    pub m: Vec<f32>,
    /// Second moments, like `m`.
    pub v: Vec<f32>,
}

/// Adam for an actor and for a critic, with the agents' actor and critic learning rates.
pub fn init_pair<B: AutodiffBackend>(
    config: &PopulationAdamConfig,
    agents: &[crate::AgentSpec],
    actor: &PopulationMlp<B>,
    critic: &PopulationMlp<B>,
    device: &B::Device,
) -> (
    PopulationAdam<B::InnerBackend>,
    PopulationAdam<B::InnerBackend>,
) {
    let lr_a: Vec<f64> = agents.iter().map(|a| a.lr_actor).collect();
    let lr_c: Vec<f64> = agents.iter().map(|a| a.lr_critic).collect();
    (
        config.init(&lr_a, &param_shapes(actor), device),
        config.init(&lr_c, &param_shapes(critic), device),
    )
}

/// The shapes of a network's parameters, in the order of [`PopulationMlp::params`].
pub fn param_shapes<B: Backend>(net: &PopulationMlp<B>) -> Vec<[usize; 3]> {
    net.params().iter().map(|p| p.dims()).collect()
}

impl<B: Backend> PopulationAdam<B> {
    /// Per-agent step counts.
    pub fn time(&self) -> &[u32] {
        &self.time
    }

    /// Per-agent learning rates.
    pub fn learning_rates(&self) -> &[f32] {
        &self.lr
    }

    /// One Adam step on `net` with the gradients of `grads`, for the agents with `active[k]`.
    pub fn step<AB>(&mut self, net: &mut PopulationMlp<AB>, grads: &AB::Gradients, active: &[bool])
    where
        AB: AutodiffBackend<InnerBackend = B>,
    {
        let p = self.lr.len();
        assert_eq!(active.len(), p, "one active flag per agent");
        let c = &self.config;
        for (t, &a) in self.time.iter_mut().zip(active) {
            if a {
                *t += 1;
            }
        }
        // Per-agent factors in f32, exactly as Burn's AdaptiveMomentum computes its scalars.
        // Frozen agents' values are discarded below, so when every active agent is at the same
        // step (the usual case) the factors are scalars.
        let factors = |t: u32| {
            let t = t.max(1) as i32;
            let bc2_sqrt = (1.0 - c.beta_2.powi(t)).sqrt();
            (bc2_sqrt / (1.0 - c.beta_1.powi(t)), c.epsilon * bc2_sqrt)
        };
        let device = self.m.device();
        let mut active_times = self.time.iter().zip(active).filter(|(_, a)| **a);
        let shared_time = active_times
            .next()
            .map(|(&t0, _)| t0)
            .filter(|&t0| active_times.all(|(&t, _)| t == t0));
        let (combined, eps) = match shared_time {
            Some(t) => {
                let (combined, eps) = factors(t);
                (Factor::Scalar(combined), Factor::Scalar(eps))
            }
            None => {
                let (combined, eps): (Vec<f32>, Vec<f32>) =
                    self.time.iter().map(|&t| factors(t)).unzip();
                let column = |v: Vec<f32>| Factor::Column(float_tensor(v, [p, 1], &device));
                (column(combined), column(eps))
            }
        };

        // θ and g of every parameter, flattened per agent into [P, n].
        let mut params = net.params_mut();
        let (thetas, grads): (Vec<_>, Vec<_>) = params
            .iter()
            .map(|param| {
                let value = param.val();
                let [_, a, b] = value.dims();
                let theta = value.clone().inner();
                let grad = value.grad(grads).unwrap_or_else(|| theta.zeros_like());
                (theta.reshape([p, a * b]), grad.reshape([p, a * b]))
            })
            .unzip();
        let theta = Tensor::cat(thetas, 1);
        let grad = Tensor::cat(grads, 1);

        let m_new = self
            .m
            .clone()
            .mul_scalar(c.beta_1)
            .add(grad.clone().mul_scalar(1.0 - c.beta_1));
        let v_new = self
            .v
            .clone()
            .mul_scalar(c.beta_2)
            .add(grad.square().mul_scalar(1.0 - c.beta_2));
        // Flush subnormal moments to zero (see the module documentation).
        // (x · 1 for normal x, x · 0 otherwise: cheaper than `mask_fill` on both backends.)
        let dtype = FloatDType::from(m_new.dtype());
        let normal = |x: Tensor<B, 2>| x.greater_equal_elem(f32::MIN_POSITIVE).cast(dtype);
        let m_new = m_new.clone() * normal(m_new.abs());
        let v_new = v_new.clone() * normal(v_new);
        let update = combined
            .mul(m_new.clone())
            .div(eps.add(v_new.clone().sqrt()));
        let theta_new = if active.iter().all(|&a| a) {
            self.m = m_new;
            self.v = v_new;
            theta - self.lr_factor.mul(update)
        } else {
            // Frozen agents keep θ, m and v: their rows get rate 0 (θ − 0·update = θ) and
            // the moments are blended with 0/1 rows (x·1 + y·0 = x), cheaper than
            // `mask_where` on both backends. The masks change only when an agent freezes.
            let n = theta.dims()[1];
            if self.frozen.as_ref().is_none_or(|f| f.active != active) {
                let keep: Vec<f32> = active.iter().map(|&a| if a { 1.0 } else { 0.0 }).collect();
                let full = |v: &[f32]| {
                    let data: Vec<f32> =
                        v.iter().flat_map(|&x| std::iter::repeat_n(x, n)).collect();
                    float_tensor(data, [p, n], &device)
                };
                let rates: Vec<f32> = self.lr.iter().zip(&keep).map(|(l, k)| l * k).collect();
                self.frozen = Some(FrozenRows {
                    active: active.to_vec(),
                    new: full(&keep),
                    old: full(&keep.iter().map(|k| 1.0 - k).collect::<Vec<_>>()),
                    rate: Factor::Full(full(&rates)),
                });
            }
            let f = self.frozen.as_ref().expect("built above");
            self.m = m_new * f.new.clone() + self.m.clone() * f.old.clone();
            self.v = v_new * f.new.clone() + self.v.clone() * f.old.clone();
            theta - f.rate.mul(update)
        };

        // Split back into the parameters.
        let mut offset = 0;
        for (param, shape) in params.iter_mut().zip(&self.shapes) {
            let len = shape[1] * shape[2];
            let value = theta_new.clone().narrow(1, offset, len).reshape(*shape);
            offset += len;
            **param = Param::initialized(param.id, Tensor::from_inner(value).require_grad());
        }
    }

    /// The optimizer of the agents at `rows` (distinct), in that order.
    pub fn select(&self, rows: &[usize]) -> Self {
        let device = self.m.device();
        let idx = row_index::<B>(rows.iter().map(|&k| k as i64).collect(), &device);
        let lr: Vec<f32> = rows.iter().map(|&k| self.lr[k]).collect();
        let n = self.m.dims()[1];
        PopulationAdam {
            config: self.config.clone(),
            lr_factor: Factor::new(&lr, n, &device),
            lr,
            frozen: None,
            time: rows.iter().map(|&k| self.time[k]).collect(),
            shapes: self
                .shapes
                .iter()
                .map(|s| [rows.len(), s[1], s[2]])
                .collect(),
            m: self.m.clone().select(0, idx.clone()),
            v: self.v.clone().select(0, idx),
        }
    }

    /// Write `part` (made by `self.select(rows)`) back into rows `rows`.
    pub fn absorb(&mut self, part: &Self, rows: &[usize]) {
        let p = self.lr.len();
        let mut gather: Vec<i64> = (0..p as i64).collect();
        for (i, &k) in rows.iter().enumerate() {
            gather[k] = (p + i) as i64;
            self.time[k] = part.time[i];
        }
        let idx = row_index::<B>(gather, &self.m.device());
        self.m = Tensor::cat(vec![self.m.clone(), part.m.clone()], 0).select(0, idx.clone());
        self.v = Tensor::cat(vec![self.v.clone(), part.v.clone()], 0).select(0, idx);
        self.frozen = None;
    }

    /// The state as plain numbers.
    pub fn snapshot(&self) -> AdamSnapshot {
        AdamSnapshot {
            time: self.time.clone(),
            shapes: self.shapes.clone(),
            m: self.m.to_data().iter::<f32>().collect(),
            v: self.v.to_data().iter::<f32>().collect(),
        }
    }

    /// Restore a state taken by [`Self::snapshot`] (shapes must match).
    pub fn restore(&mut self, snap: &AdamSnapshot) -> Result<(), String> {
        let dims = self.m.dims();
        if snap.time.len() != self.time.len()
            || snap.shapes != self.shapes
            || snap.m.len() != dims[0] * dims[1]
            || snap.v.len() != snap.m.len()
        {
            return Err("optimizer state does not match the network".into());
        }
        let device = self.m.device();
        self.m = float_tensor(snap.m.clone(), dims, &device);
        self.v = float_tensor(snap.v.clone(), dims, &device);
        self.time.clone_from(&snap.time);
        Ok(())
    }
}

fn row_index<B: Backend>(rows: Vec<i64>, device: &B::Device) -> Tensor<B, 1, Int> {
    let n = rows.len();
    Tensor::from_data(TensorData::new(rows, [n]), device)
}

/// `[P, n]` row masks of one set of active agents.
#[derive(Debug, Clone)]
struct FrozenRows<B: Backend> {
    active: Vec<bool>,
    /// 1 on active rows, 0 on frozen ones.
    new: Tensor<B, 2>,
    /// 1 − `new`.
    old: Tensor<B, 2>,
    /// The learning rates with 0 on frozen rows.
    rate: Factor<B>,
}

/// A per-agent factor applied to `[P, n]` tensors: one scalar when all agents share it, else
/// a `[P, 1]` column (broadcast) or a full `[P, n]` tensor. Each form performs the same f32
/// operation on every element; the scalar and full forms avoid flex's slow broadcasting.
#[derive(Debug, Clone)]
enum Factor<B: Backend> {
    Scalar(f32),
    Column(Tensor<B, 2>),
    Full(Tensor<B, 2>),
}

impl<B: Backend> Factor<B> {
    /// One factor per agent, for tensors `[P, n]`: a scalar if they are all equal, else a
    /// full-size tensor.
    fn new(values: &[f32], n: usize, device: &B::Device) -> Self {
        match values.split_first() {
            Some((&first, rest)) if rest.iter().all(|&v| v.to_bits() == first.to_bits()) => {
                Factor::Scalar(first)
            }
            _ => {
                let full = values
                    .iter()
                    .flat_map(|&v| std::iter::repeat_n(v, n))
                    .collect::<Vec<_>>();
                Factor::Full(float_tensor(full, [values.len(), n], device))
            }
        }
    }

    /// `x · factor`, element-wise per agent.
    fn mul(&self, x: Tensor<B, 2>) -> Tensor<B, 2> {
        match self {
            Factor::Scalar(f) => x.mul_scalar(*f),
            Factor::Column(f) | Factor::Full(f) => x.mul(f.clone()),
        }
    }

    /// `x + factor`, element-wise per agent.
    fn add(&self, x: Tensor<B, 2>) -> Tensor<B, 2> {
        match self {
            Factor::Scalar(f) => x.add_scalar(*f),
            Factor::Column(f) | Factor::Full(f) => x.add(f.clone()),
        }
    }
}
