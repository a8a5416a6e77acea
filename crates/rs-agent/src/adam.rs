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
//! An agent that is not active in a step (its episode budget is spent) keeps its parameters,
//! moments and step count exactly.

use crate::population::PopulationMlp;
use crate::{float_options, float_tensor};
use burn::config::Config;
use burn::module::Param;
use burn::tensor::backend::{AutodiffBackend, Backend};
use burn::tensor::{Bool, Tensor, TensorData};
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
    /// An optimizer for a network of `net`'s shape, with one learning rate per agent.
    pub fn init<B: Backend>(
        &self,
        lrs: &[f64],
        net_shapes: &[[usize; 3]],
        device: &B::Device,
    ) -> PopulationAdam<B> {
        PopulationAdam {
            config: self.clone(),
            lr: lrs.iter().map(|&l| l as f32).collect(),
            time: vec![0; lrs.len()],
            moments: net_shapes
                .iter()
                .map(|&s| {
                    (
                        Tensor::zeros(s, float_options::<B>(device)),
                        Tensor::zeros(s, float_options::<B>(device)),
                    )
                })
                .collect(),
        }
    }
}

/// Adam's state for P agents. See the [module documentation](self).
#[derive(Debug, Clone)]
pub struct PopulationAdam<B: Backend> {
    config: PopulationAdamConfig,
    lr: Vec<f32>,
    time: Vec<u32>,
    /// (first, second) moments, one pair per parameter of the network.
    moments: Vec<(Tensor<B, 3>, Tensor<B, 3>)>,
}

/// Adam's state as plain numbers, for checkpoints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AdamSnapshot {
    /// Per-agent step counts.
    pub time: Vec<u32>,
    /// Per-parameter (shape, first moment, second moment), row-major.
    pub moments: Vec<([usize; 3], Vec<f32>, Vec<f32>)>,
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
        let (mut combined, mut eps) = (Vec::with_capacity(p), Vec::with_capacity(p));
        for &t in &self.time {
            let t = t.max(1) as i32;
            let bc2_sqrt = (1.0 - c.beta_2.powi(t)).sqrt();
            combined.push(bc2_sqrt / (1.0 - c.beta_1.powi(t)));
            eps.push(c.epsilon * bc2_sqrt);
        }
        let inner_device = self.moments[0].0.device();
        let column = |v: Vec<f32>| -> Tensor<B, 3> { float_tensor(v, [p, 1, 1], &inner_device) };
        let combined = column(combined);
        let eps = column(eps);
        let lr = column(self.lr.clone());
        let frozen: Tensor<B, 3, Bool> = Tensor::from_data(
            TensorData::new(active.iter().map(|a| !a).collect::<Vec<_>>(), [p, 1, 1]),
            &inner_device,
        );
        let all_active = active.iter().all(|&a| a);

        for (param, (m, v)) in net.params_mut().into_iter().zip(self.moments.iter_mut()) {
            let value = param.val();
            let shape = value.dims();
            let theta = value.clone().inner();
            let grad = value.grad(grads).unwrap_or_else(|| theta.zeros_like());
            let m_new = m
                .clone()
                .mul_scalar(c.beta_1)
                .add(grad.clone().mul_scalar(1.0 - c.beta_1));
            let v_new = v
                .clone()
                .mul_scalar(c.beta_2)
                .add(grad.square().mul_scalar(1.0 - c.beta_2));
            let update = m_new
                .clone()
                .mul(combined.clone())
                .div(v_new.clone().sqrt().add(eps.clone()));
            let theta_new = theta.clone() - update.mul(lr.clone());
            let (theta_new, m_new, v_new) = if all_active {
                (theta_new, m_new, v_new)
            } else {
                let mask = frozen.clone().expand(shape);
                (
                    theta_new.mask_where(mask.clone(), theta),
                    m_new.mask_where(mask.clone(), m.clone()),
                    v_new.mask_where(mask, v.clone()),
                )
            };
            *m = m_new;
            *v = v_new;
            *param = Param::initialized(param.id, Tensor::from_inner(theta_new).require_grad());
        }
    }

    /// The state as plain numbers.
    pub fn snapshot(&self) -> AdamSnapshot {
        AdamSnapshot {
            time: self.time.clone(),
            moments: self
                .moments
                .iter()
                .map(|(m, v)| {
                    (
                        m.dims(),
                        m.to_data().iter::<f32>().collect(),
                        v.to_data().iter::<f32>().collect(),
                    )
                })
                .collect(),
        }
    }

    /// Restore a state taken by [`Self::snapshot`] (shapes must match).
    pub fn restore(&mut self, snap: &AdamSnapshot) -> Result<(), String> {
        if snap.time.len() != self.time.len() || snap.moments.len() != self.moments.len() {
            return Err("optimizer state does not match the network".into());
        }
        let device = self.moments[0].0.device();
        for ((m, v), (shape, ms, vs)) in self.moments.iter_mut().zip(&snap.moments) {
            if m.dims() != *shape {
                return Err(format!(
                    "optimizer moment shape {shape:?} != {:?}",
                    m.dims()
                ));
            }
            *m = float_tensor(ms.clone(), *shape, &device);
            *v = float_tensor(vs.clone(), *shape, &device);
        }
        self.time.clone_from(&snap.time);
        Ok(())
    }
}
