//! The population update written by hand: plain Rust, f32, no Burn, one thread — the limit
//! that Burn's tensor program is measured against (`cargo bench -p exptd --bench update`),
//! and a second implementation of the same arithmetic for the tests to compare with.
//!
//! It computes what [`crate::td::ActorCritic`] computes for the default mathematics (neutral
//! agents with β = 0, exponential agents with a log-space critic and the paper's loss, reward
//! scale 1, no γ^t weights): per agent, for one transition (s, a, r, s')
//!
//! ```text
//! forward   π(·|s) = softmax(MLP_actor(s)),  u = MLP_critic(s),  u' = 0 | sg(MLP_critic(s'))
//! neutral   δ = r + γu' − u,  critic loss δ²,  A = δ
//! exponent. τ = βr + γu',  d = e^u (e^{τ−u} − 1),  critic loss d²,  A = β d
//! actor     loss −A · log π(a|s)
//! backward  by hand, layer by layer (ReLU between layers)
//! Adam      m ← β1 m + (1−β1) g,  v ← β2 v + (1−β2) g²,  θ ← θ − lr·c·m / (√v + ε')
//! ```
//!
//! with c = √(1−β2^t)/(1−β1^t) and ε' = ε√(1−β2^t), as [`crate::optim`] applies Burn's Adam.
//! Parameters are laid out with the agents innermost (`W[i][j][k]` for input i, output j,
//! agent k), so every loop over agents is a contiguous, vectorisable pass.

use crate::nn::PopulationMlp;
use burn::tensor::backend::Backend;

/// A population MLP with the agents innermost.
#[derive(Debug, Clone)]
pub struct ReferenceMlp {
    /// Layer widths, input first.
    pub widths: Vec<usize>,
    /// Per layer, weights `[in][out][P]`.
    pub weights: Vec<Vec<f32>>,
    /// Per layer, biases `[out][P]`.
    pub biases: Vec<Vec<f32>>,
    p: usize,
}

/// Activations of one forward pass: per layer its input `[in][P]` and pre-activation
/// `[out][P]`.
#[derive(Debug, Clone, Default)]
struct Trace {
    inputs: Vec<Vec<f32>>,
    pre: Vec<Vec<f32>>,
}

impl ReferenceMlp {
    /// The same networks as `net` (a Burn population MLP), transposed to agents-innermost.
    pub fn from_burn<B: Backend>(net: &PopulationMlp<B>) -> Self {
        let p = net.population();
        let mut widths = Vec::new();
        let (mut weights, mut biases) = (Vec::new(), Vec::new());
        for (l, layer) in net.layers.iter().enumerate() {
            let [_, n_in, n_out] = layer.weight.dims();
            if l == 0 {
                widths.push(n_in);
            }
            widths.push(n_out);
            let w: Vec<f32> = layer.weight.val().into_data().iter::<f32>().collect();
            let b: Vec<f32> = layer.bias.val().into_data().iter::<f32>().collect();
            let mut wt = vec![0.0; w.len()];
            for k in 0..p {
                for ij in 0..n_in * n_out {
                    wt[ij * p + k] = w[k * n_in * n_out + ij];
                }
            }
            let mut bt = vec![0.0; b.len()];
            for k in 0..p {
                for j in 0..n_out {
                    bt[j * p + k] = b[k * n_out + j];
                }
            }
            weights.push(wt);
            biases.push(bt);
        }
        ReferenceMlp {
            widths,
            weights,
            biases,
            p,
        }
    }

    /// Agent k's parameters in [`PopulationMlp::agent_parameters`]' order.
    pub fn agent_parameters(&self, k: usize) -> Vec<f32> {
        let p = self.p;
        let mut out = Vec::new();
        for (w, b) in self.weights.iter().zip(&self.biases) {
            out.extend((0..w.len() / p).map(|ij| w[ij * p + k]));
            out.extend((0..b.len() / p).map(|j| b[j * p + k]));
        }
        out
    }

    /// `x` `[in][P]` → output `[out][P]`, recording the trace for the backward pass.
    #[inline(always)]
    fn forward(&self, x: &[f32], trace: &mut Trace) -> Vec<f32> {
        let p = self.p;
        let last = self.weights.len() - 1;
        trace.inputs.clear();
        trace.pre.clear();
        let mut h = x.to_vec();
        for (l, (w, b)) in self.weights.iter().zip(&self.biases).enumerate() {
            let (n_in, n_out) = (self.widths[l], self.widths[l + 1]);
            let mut z = b.clone();
            for i in 0..n_in {
                let xi = &h[i * p..(i + 1) * p];
                for j in 0..n_out {
                    let wij = &w[(i * n_out + j) * p..(i * n_out + j + 1) * p];
                    let zj = &mut z[j * p..(j + 1) * p];
                    for k in 0..p {
                        zj[k] += xi[k] * wij[k];
                    }
                }
            }
            trace.inputs.push(h);
            h = if l < last {
                z.iter().map(|&v| v.max(0.0)).collect()
            } else {
                z.clone()
            };
            trace.pre.push(z);
        }
        h
    }

    /// Gradients of every parameter, into `gw` and `gb` (shaped like the parameters), given
    /// d(loss)/d(output) `[out][P]`.
    #[inline(always)]
    fn backward(&self, trace: &Trace, d_out: Vec<f32>, gw: &mut [Vec<f32>], gb: &mut [Vec<f32>]) {
        let p = self.p;
        let n_layers = self.weights.len();
        let mut dz = d_out;
        for l in (0..n_layers).rev() {
            let (n_in, n_out) = (self.widths[l], self.widths[l + 1]);
            let x = &trace.inputs[l];
            let w = &self.weights[l];
            let mut dx = vec![0.0; if l > 0 { n_in * p } else { 0 }];
            for i in 0..n_in {
                let xi = &x[i * p..(i + 1) * p];
                for j in 0..n_out {
                    let at = (i * n_out + j) * p;
                    let dzj = &dz[j * p..(j + 1) * p];
                    let gwij = &mut gw[l][at..at + p];
                    for k in 0..p {
                        gwij[k] = xi[k] * dzj[k];
                    }
                    if l > 0 {
                        let wij = &w[at..at + p];
                        let dxi = &mut dx[i * p..(i + 1) * p];
                        for k in 0..p {
                            dxi[k] += wij[k] * dzj[k];
                        }
                    }
                }
            }
            gb[l].copy_from_slice(&dz);
            if l > 0 {
                // through the ReLU of the layer below
                let pre = &trace.pre[l - 1];
                for (d, &z) in dx.iter_mut().zip(pre) {
                    if z <= 0.0 {
                        *d = 0.0;
                    }
                }
            }
            dz = dx;
        }
    }

    /// Buffers shaped like the weights and like the biases.
    fn zeros_like(&self) -> (Vec<Vec<f32>>, Vec<Vec<f32>>) {
        (
            self.weights.iter().map(|w| vec![0.0; w.len()]).collect(),
            self.biases.iter().map(|b| vec![0.0; b.len()]).collect(),
        )
    }
}

/// Adam's moments for one network, laid out like its parameters.
#[derive(Debug, Clone)]
struct Moments {
    m: Vec<Vec<f32>>,
    v: Vec<Vec<f32>>,
}

impl Moments {
    fn zeros(net: &ReferenceMlp) -> Self {
        let shapes = net
            .weights
            .iter()
            .zip(&net.biases)
            .flat_map(|(w, b)| [vec![0.0; w.len()], vec![0.0; b.len()]]);
        let m: Vec<Vec<f32>> = shapes.collect();
        Moments { v: m.clone(), m }
    }
}

/// A population of TD actor-critic agents, updated by hand.
#[derive(Debug, Clone)]
pub struct ReferencePopulation {
    /// The actors.
    pub actor: ReferenceMlp,
    /// The critics.
    pub critic: ReferenceMlp,
    actor_moments: Moments,
    critic_moments: Moments,
    beta: Vec<f32>,
    lr_actor: Vec<f32>,
    lr_critic: Vec<f32>,
    gamma: f32,
    step: i32,
    /// Gradient buffers (weights, biases) of the actors and the critics, reused every update.
    actor_grads: (Vec<Vec<f32>>, Vec<Vec<f32>>),
    critic_grads: (Vec<Vec<f32>>, Vec<Vec<f32>>),
}

/// One transition per agent, agent-major (`obs[k·d..]` is agent k's state).
#[derive(Debug, Clone, Copy)]
pub struct ReferenceBatch<'a> {
    /// s, `P × obs`.
    pub obs: &'a [f32],
    /// s', `P × obs`.
    pub next_obs: &'a [f32],
    /// a, `P`.
    pub actions: &'a [usize],
    /// r, `P`.
    pub rewards: &'a [f32],
    /// s' is terminal, `P`.
    pub terminated: &'a [bool],
}

impl ReferencePopulation {
    /// The population of a Burn learner with its current parameters and fresh optimizer
    /// state (`gamma` its discount factor).
    pub fn from_burn<B: Backend>(
        actor: &PopulationMlp<B>,
        critic: &PopulationMlp<B>,
        agents: &[crate::spec::AgentSpec],
        gamma: f64,
    ) -> Self {
        let (actor, critic) = (
            ReferenceMlp::from_burn(actor),
            ReferenceMlp::from_burn(critic),
        );
        ReferencePopulation {
            actor_grads: actor.zeros_like(),
            critic_grads: critic.zeros_like(),
            actor_moments: Moments::zeros(&actor),
            critic_moments: Moments::zeros(&critic),
            actor,
            critic,
            beta: agents.iter().map(|a| a.beta as f32).collect(),
            lr_actor: agents.iter().map(|a| a.lr_actor as f32).collect(),
            lr_critic: agents.iter().map(|a| a.lr_critic as f32).collect(),
            gamma: gamma as f32,
            step: 0,
        }
    }

    /// Agent-major `P × d` to feature-major `[d][P]`.
    #[inline(always)]
    fn transpose(&self, x: &[f32], d: usize) -> Vec<f32> {
        let p = self.actor.p;
        let mut t = vec![0.0; x.len()];
        for k in 0..p {
            for i in 0..d {
                t[i * p + k] = x[k * d + i];
            }
        }
        t
    }

    /// One update of every agent on its transition (all agents active), compiled for the
    /// machine's SIMD (AVX2/AVX-512 where it has them, chosen at run time by `pulp`, as the
    /// population Adam is).
    pub fn update(&mut self, batch: &ReferenceBatch<'_>) {
        pulp::Arch::new().dispatch(|| self.update_scalar(batch));
    }

    #[inline(always)]
    fn update_scalar(&mut self, batch: &ReferenceBatch<'_>) {
        let p = self.actor.p;
        let d = self.actor.widths[0];
        let n_act = *self.actor.widths.last().expect("layers");
        let s = self.transpose(batch.obs, d);
        let s_next = self.transpose(batch.next_obs, d);
        // forward: logits [A][P], u(s) [1][P], u(s') [1][P] (a detached target)
        let mut actor_trace = Trace::default();
        let mut critic_trace = Trace::default();
        let logits = self.actor.forward(&s, &mut actor_trace);
        let u = self.critic.forward(&s, &mut critic_trace);
        let u_next = self.critic.forward(&s_next, &mut Trace::default());
        // TD terms: dL/du and the advantage A per agent
        let mut d_u = vec![0.0; p];
        let mut advantage = vec![0.0; p];
        for k in 0..p {
            let next = if batch.terminated[k] { 0.0 } else { u_next[k] };
            let beta = self.beta[k];
            if beta == 0.0 {
                let delta = batch.rewards[k] + next * self.gamma - u[k];
                d_u[k] = -2.0 * delta;
                advantage[k] = delta;
            } else {
                let tau = beta * batch.rewards[k] + next * self.gamma;
                let (eu, r) = (u[k].exp(), (tau - u[k]).exp());
                let diff = eu * (r - 1.0);
                // d diff / du = e^u (e^{τ−u} − 1) − e^u e^{τ−u}
                d_u[k] = 2.0 * diff * (diff - eu * r);
                advantage[k] = beta * diff;
            }
        }
        // actor: d(−A log π(a))/d logit_j = −A (1[j = a] − π_j)
        let mut d_logits = vec![0.0; n_act * p];
        for k in 0..p {
            let max = (0..n_act)
                .map(|j| logits[j * p + k])
                .fold(f32::NEG_INFINITY, f32::max);
            let sum: f32 = (0..n_act).map(|j| (logits[j * p + k] - max).exp()).sum();
            for j in 0..n_act {
                let pi = (logits[j * p + k] - max).exp() / sum;
                let onehot = if j == batch.actions[k] { 1.0 } else { 0.0 };
                d_logits[j * p + k] = -advantage[k] * (onehot - pi);
            }
        }
        // backward
        let (ga_w, ga_b) = &mut self.actor_grads;
        self.actor.backward(&actor_trace, d_logits, ga_w, ga_b);
        let (gc_w, gc_b) = &mut self.critic_grads;
        self.critic.backward(&critic_trace, d_u, gc_w, gc_b);
        // Adam
        self.step += 1;
        let t = self.step;
        let (ga_w, ga_b) = &self.actor_grads;
        adam(
            &mut self.actor,
            &mut self.actor_moments,
            ga_w,
            ga_b,
            &self.lr_actor,
            t,
        );
        let (gc_w, gc_b) = &self.critic_grads;
        adam(
            &mut self.critic,
            &mut self.critic_moments,
            gc_w,
            gc_b,
            &self.lr_critic,
            t,
        );
    }
}

/// PyTorch's defaults, as [`crate::optim::PopulationAdamConfig`] has them.
const B1: f32 = 0.9;
const B2: f32 = 0.999;
const EPS: f32 = 1e-8;

#[inline(always)]
fn adam(
    net: &mut ReferenceMlp,
    moments: &mut Moments,
    gw: &[Vec<f32>],
    gb: &[Vec<f32>],
    lr: &[f32],
    t: i32,
) {
    let p = net.p;
    let bc2_sqrt = (1.0 - f64::from(B2).powi(t)).sqrt();
    let combined = (bc2_sqrt / (1.0 - f64::from(B1).powi(t))) as f32;
    let eps = (f64::from(EPS) * bc2_sqrt) as f32;
    let mut slot = 0;
    for l in 0..net.weights.len() {
        for (theta, g) in [(&mut net.weights[l], &gw[l]), (&mut net.biases[l], &gb[l])] {
            let (m, v) = (&mut moments.m[slot], &mut moments.v[slot]);
            // one row of P values (one parameter entry of every agent) at a time
            let rows = theta
                .chunks_exact_mut(p)
                .zip(g.chunks_exact(p))
                .zip(m.chunks_exact_mut(p).zip(v.chunks_exact_mut(p)));
            for ((th, g), (m, v)) in rows {
                for k in 0..p {
                    let m_new = m[k] * B1 + g[k] * (1.0 - B1);
                    let v_new = v[k] * B2 + (g[k] * g[k]) * (1.0 - B2);
                    // subnormal moments flushed to zero, as the population Adam does
                    m[k] = if m_new.abs() < f32::MIN_POSITIVE {
                        0.0
                    } else {
                        m_new
                    };
                    v[k] = if v_new < f32::MIN_POSITIVE {
                        0.0
                    } else {
                        v_new
                    };
                    th[k] -= (combined * m[k] / (v[k].sqrt() + eps)) * lr[k];
                }
            }
            slot += 1;
        }
    }
}
