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
//! The update runs on the host, fused: one pass over each parameter's values, gradients and
//! moments with the f32 operations above in the tensor formulation's order (so the bits are
//! those of Burn's optimizer), vectorised for the machine's SIMD (`pulp` picks it at run
//! time). Element-wise tensor operations would each make a pass over all P·n values — an Adam
//! step was about fifteen of them. The moments live on the host laid out as the parameters are
//! (`[P, a, b]` each), so consecutive agents with the same factors (learning rate and step
//! count) are one contiguous pass rather than one short pass per agent (Cart-Pole's biases
//! have one or two values an agent). The parameters and gradients cross once each way per
//! step (without a copy on flex, whose tensors are plain host buffers). Frozen agents are
//! skipped.

use crate::nn::{PopulationLinear, PopulationMlp};
use crate::ops::PopulationBackend;
use crate::spec::float_options;
use burn::config::Config;
use burn::module::Param;
use burn::tensor::backend::Backend;
use burn::tensor::{Tensor, TensorData};
use serde::{Deserialize, Serialize};

/// Adam's hyper-parameters (learning rates are per agent, given to [`PopulationAdamConfig::init`]).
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
        PopulationAdam {
            config: self.clone(),
            lr: lrs.iter().map(|&l| l as f32).collect(),
            time: vec![0; p],
            shapes: net_shapes.to_vec(),
            n,
            m: net_shapes
                .iter()
                .map(|s| vec![0.0; p * s[1] * s[2]])
                .collect(),
            v: net_shapes
                .iter()
                .map(|s| vec![0.0; p * s[1] * s[2]])
                .collect(),
            device: device.clone(),
        }
    }
}

/// Adam's state for P agents. See the [module documentation](self).
#[derive(Debug, Clone)]
pub struct PopulationAdam<B: Backend> {
    config: PopulationAdamConfig,
    lr: Vec<f32>,
    time: Vec<u32>,
    /// Shapes of the network's parameters, in the order of [`PopulationMlp::params`].
    shapes: Vec<[usize; 3]>,
    /// Parameters per agent.
    n: usize,
    /// First moments, one `[P, a, b]` row-major vector per parameter (as the parameter's
    /// values are laid out).
    m: Vec<Vec<f32>>,
    /// Second moments, like `m`.
    v: Vec<Vec<f32>>,
    device: B::Device,
}

/// Adam's state as plain numbers, for checkpoints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AdamSnapshot {
    /// Per-agent step counts.
    pub time: Vec<u32>,
    /// The network's parameter shapes.
    pub shapes: Vec<[usize; 3]>,
    /// First moments, `[P, n]` row-major (agent k's n values, parameter after parameter).
    /// Empty in a checkpoint's `state.json` from format 2 on (they are in `optimizer.mpk`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub m: Vec<f32>,
    /// Second moments, like `m`. JSON has no infinity, so serde_json writes an overflowed
    /// second moment (g² beyond f32, which Adam survives: the step is m/√∞ = 0) as `null`;
    /// it is read back as +∞, the only value a second moment of a finite run can have there.
    #[serde(
        default,
        skip_serializing_if = "Vec::is_empty",
        deserialize_with = "second_moments"
    )]
    pub v: Vec<f32>,
}

/// Second moments with `null` read as +∞ (see [`AdamSnapshot::v`]).
fn second_moments<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<f32>, D::Error> {
    let v: Vec<Option<f32>> = Deserialize::deserialize(d)?;
    Ok(v.into_iter().map(|x| x.unwrap_or(f32::INFINITY)).collect())
}

/// Adam for an actor and for a critic, with the agents' actor and critic learning rates.
pub fn init_pair<B: PopulationBackend>(
    config: &PopulationAdamConfig,
    agents: &[crate::spec::AgentSpec],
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

    /// One Adam step on `net` with the gradients of `grads` (taken out of it), for the agents
    /// with `active[k]`.
    pub fn step<AB>(
        &mut self,
        net: &mut PopulationMlp<AB>,
        grads: &mut AB::Gradients,
        active: &[bool],
    ) where
        AB: PopulationBackend<InnerBackend = B>,
    {
        let p = self.lr.len();
        assert_eq!(active.len(), p, "one active flag per agent");
        let c = &self.config;
        // Per-agent factors in f32, exactly as Burn's AdaptiveMomentum computes its scalars:
        // (√(1−β2^t) / (1−β1^t), ε·√(1−β2^t)).
        let (b1, b2) = (c.beta_1, c.beta_2);
        // The agents of a population usually share their step count: the factors of the
        // previous agent's t are reused (the same f32 function of the same t, so the same bits;
        // `powi` was 6% of a Cart-Pole step when computed per agent).
        let mut last: Option<(i32, f32, f32)> = None;
        let mut bias_corrections = |t: i32| match last {
            Some((lt, combined, bc2_sqrt)) if lt == t => (combined, bc2_sqrt),
            _ => {
                let bc2_sqrt = (1.0 - b2.powi(t)).sqrt();
                let combined = bc2_sqrt / (1.0 - b1.powi(t));
                last = Some((t, combined, bc2_sqrt));
                (combined, bc2_sqrt)
            }
        };
        let rates = self
            .time
            .iter_mut()
            .zip(active)
            .zip(&self.lr)
            .map(|((t, &a), &lr)| {
                a.then(|| {
                    *t += 1;
                    let (combined, bc2_sqrt) = bias_corrections(*t as i32);
                    Rates {
                        b1,
                        b2,
                        combined,
                        eps: c.epsilon * bc2_sqrt,
                        lr,
                    }
                })
            });
        // Runs of consecutive agents with the same factors (frozen agents end a run).
        let runs = runs_of(rates);
        let mut moments = self.m.iter_mut().zip(self.v.iter_mut());
        let device = self.device.clone();
        // Each parameter is taken out of the network by value (so that, once the backward pass
        // has released the graph, nothing else holds its buffer and it is updated in place),
        // updated and put back.
        let mut update = |param: Param<Tensor<AB, 3>>| {
            let (m, v) = moments.next().expect("one moment pair per parameter");
            let id = param.id;
            let value = param.into_value();
            let grad = value.grad_remove(grads).map(host_data);
            let mut theta = host_data(value.inner());
            let zeros;
            let grad: &[f32] = match &grad {
                Some(g) => g.as_slice().expect("f32 data"),
                None => {
                    zeros = vec![0.0; m.len()];
                    &zeros
                }
            };
            let theta_values: &mut [f32] = theta.as_mut_slice().expect("f32 data");
            let len = theta_values.len() / p;
            // Vectorised for the machine's widest SIMD (detected at run time); the same f32
            // operations per element, so the same bits.
            pulp::Arch::new().dispatch(ParameterPass {
                theta: theta_values,
                grad,
                m,
                v,
                len,
                runs: &runs,
            });
            let theta = theta.convert::<B::FloatElem>();
            let value = Tensor::<B, 3>::from_data(theta, float_options::<B>(&device));
            Param::initialized(id, Tensor::from_inner(value).require_grad())
        };
        net.layers = std::mem::take(&mut net.layers)
            .into_iter()
            .map(|layer| {
                let weight = update(layer.weight);
                let bias = update(layer.bias);
                PopulationLinear { weight, bias }
            })
            .collect();
    }

    /// Set agent `agent`'s learning rate.
    pub fn set_learning_rate(&mut self, agent: usize, lr: f64) {
        self.lr[agent] = lr as f32;
    }

    /// The optimizer of the agents at `rows` (distinct), in that order.
    pub fn select(&self, rows: &[usize]) -> Self {
        let pick = |x: &[Vec<f32>]| -> Vec<Vec<f32>> {
            x.iter()
                .zip(&self.shapes)
                .map(|(x, s)| {
                    let len = s[1] * s[2];
                    rows.iter()
                        .flat_map(|&k| x[k * len..(k + 1) * len].iter().copied())
                        .collect()
                })
                .collect()
        };
        PopulationAdam {
            config: self.config.clone(),
            lr: rows.iter().map(|&k| self.lr[k]).collect(),
            time: rows.iter().map(|&k| self.time[k]).collect(),
            shapes: self
                .shapes
                .iter()
                .map(|s| [rows.len(), s[1], s[2]])
                .collect(),
            n: self.n,
            m: pick(&self.m),
            v: pick(&self.v),
            device: self.device.clone(),
        }
    }

    /// Write `part` (made by `self.select(rows)`) back into rows `rows`.
    pub fn absorb(&mut self, part: &Self, rows: &[usize]) {
        for (i, &k) in rows.iter().enumerate() {
            self.time[k] = part.time[i];
        }
        for (j, s) in self.shapes.iter().enumerate() {
            let len = s[1] * s[2];
            for (i, &k) in rows.iter().enumerate() {
                let (to, from) = (k * len..(k + 1) * len, i * len..(i + 1) * len);
                self.m[j][to.clone()].copy_from_slice(&part.m[j][from.clone()]);
                self.v[j][to].copy_from_slice(&part.v[j][from]);
            }
        }
    }

    /// The state as plain numbers.
    pub fn snapshot(&self) -> AdamSnapshot {
        AdamSnapshot {
            time: self.time.clone(),
            shapes: self.shapes.clone(),
            m: self.agent_major(&self.m),
            v: self.agent_major(&self.v),
        }
    }

    /// Restore a state taken by [`Self::snapshot`] (shapes must match).
    pub fn restore(&mut self, snap: &AdamSnapshot) -> Result<(), String> {
        let p = self.time.len();
        if snap.time.len() != p
            || snap.shapes != self.shapes
            || snap.m.len() != p * self.n
            || snap.v.len() != snap.m.len()
        {
            return Err("optimizer state does not match the network".into());
        }
        self.m = self.per_parameter(&snap.m);
        self.v = self.per_parameter(&snap.v);
        self.time.clone_from(&snap.time);
        Ok(())
    }

    /// Moments laid out per parameter as `[P, n]` agent-major (agent k's n values, parameter
    /// after parameter: the snapshot's layout).
    fn agent_major(&self, x: &[Vec<f32>]) -> Vec<f32> {
        let mut out = Vec::with_capacity(self.time.len() * self.n);
        for k in 0..self.time.len() {
            for (x, s) in x.iter().zip(&self.shapes) {
                let len = s[1] * s[2];
                out.extend_from_slice(&x[k * len..(k + 1) * len]);
            }
        }
        out
    }

    /// The inverse of [`Self::agent_major`].
    fn per_parameter(&self, x: &[f32]) -> Vec<Vec<f32>> {
        let mut offset = 0;
        self.shapes
            .iter()
            .map(|s| {
                let len = s[1] * s[2];
                let out = (0..self.time.len())
                    .flat_map(|k| &x[k * self.n + offset..k * self.n + offset + len])
                    .copied()
                    .collect();
                offset += len;
                out
            })
            .collect()
    }
}

/// The runs `[start, end)` of consecutive agents that take a step with the same factors
/// (bit for bit); frozen agents belong to none.
fn runs_of(rates: impl IntoIterator<Item = Option<Rates>>) -> Vec<(usize, usize, Rates)> {
    let mut runs: Vec<(usize, usize, Rates)> = Vec::new();
    for (k, r) in rates.into_iter().enumerate() {
        let Some(r) = r else { continue };
        match runs.last_mut() {
            Some((_, end, last)) if *end == k && last.bits() == r.bits() => *end = k + 1,
            _ => runs.push((k, k + 1, r)),
        }
    }
    runs
}

/// One parameter's update for every active agent: agent k's `len` values are at `k·len` in
/// `theta`, `grad`, `m` and `v`; each run of agents with the same factors is one pass.
struct ParameterPass<'a> {
    theta: &'a mut [f32],
    grad: &'a [f32],
    m: &'a mut [f32],
    v: &'a mut [f32],
    len: usize,
    /// `[start, end)` and the factors of each run (see [`runs_of`]).
    runs: &'a [(usize, usize, Rates)],
}

impl pulp::WithSimd for ParameterPass<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let len = self.len;
        for &(start, end, rates) in self.runs {
            let span = start * len..end * len;
            rates.apply(
                &mut self.theta[span.clone()],
                &self.grad[span.clone()],
                &mut self.m[span.clone()],
                &mut self.v[span],
            );
        }
    }
}

/// One agent's factors for one Adam step.
#[derive(Debug, Clone, Copy)]
struct Rates {
    b1: f32,
    b2: f32,
    /// √(1−β2^t) / (1−β1^t)
    combined: f32,
    /// ε·√(1−β2^t)
    eps: f32,
    lr: f32,
}

impl Rates {
    /// The factors' bits, to tell runs apart.
    fn bits(&self) -> [u32; 5] {
        [self.b1, self.b2, self.combined, self.eps, self.lr].map(f32::to_bits)
    }

    /// The step on a slice of one parameter (of one agent or of a run of agents with these
    /// factors; equal lengths).
    #[inline(always)]
    fn apply(&self, theta: &mut [f32], grad: &[f32], m: &mut [f32], v: &mut [f32]) {
        let Rates {
            b1,
            b2,
            combined,
            eps,
            lr,
        } = *self;
        let values = theta
            .iter_mut()
            .zip(grad)
            .zip(m.iter_mut().zip(v.iter_mut()));
        for ((theta, &g), (m, v)) in values {
            // m ← β1·m + (1−β1)·g,  v ← β2·v + (1−β2)·g², subnormals flushed (x·0)
            let m_new = *m * b1 + g * (1.0 - b1);
            let v_new = *v * b2 + (g * g) * (1.0 - b2);
            let m_new = m_new * normal(m_new.abs());
            let v_new = v_new * normal(v_new);
            *m = m_new;
            *v = v_new;
            // θ ← θ − lr · (c·m) / (√v + ε')
            *theta -= (combined * m_new / (v_new.sqrt() + eps)) * lr;
        }
    }
}

/// 1 for a normal (or infinite) magnitude, 0 below `f32::MIN_POSITIVE`: x · normal(|x|)
/// flushes subnormal x to (signed) zero.
#[inline(always)]
fn normal(magnitude: f32) -> f32 {
    if magnitude >= f32::MIN_POSITIVE {
        1.0
    } else {
        0.0
    }
}

/// A tensor's values as f32 on the host (no copy for a flex f32 tensor nobody else holds).
fn host_data<B: Backend, const D: usize>(t: Tensor<B, D>) -> TensorData {
    t.into_data().convert::<f32>()
}

#[cfg(test)]
mod tests {
    use super::{AdamSnapshot, Rates, runs_of};

    fn rates(lr: f32, combined: f32) -> Option<Rates> {
        Some(Rates {
            b1: 0.9,
            b2: 0.999,
            combined,
            eps: 1e-8,
            lr,
        })
    }

    /// Consecutive agents with the same factors are one run; a frozen agent or any factor
    /// that differs (the learning rate, or the bias correction of another step count) ends it.
    #[test]
    fn runs_split_where_the_factors_differ() {
        let r = [
            rates(1e-3, 0.5),
            rates(1e-3, 0.5),
            None,
            rates(1e-3, 0.5),
            rates(2e-3, 0.5),
            rates(2e-3, 0.5),
            rates(2e-3, 0.25),
            None,
        ];
        let spans: Vec<(usize, usize)> = runs_of(r).iter().map(|&(a, b, _)| (a, b)).collect();
        assert_eq!(spans, [(0, 2), (3, 4), (4, 6), (6, 7)]);
        assert_eq!(runs_of(r)[2].2.lr, 2e-3);
        assert!(runs_of([None, None]).is_empty());
    }

    /// The moments live per parameter; snapshots keep the agent-major layout of the checkpoint
    /// format, and selecting, absorbing and restoring move whole agents.
    #[test]
    fn moments_keep_the_snapshot_layout_and_move_by_agent() {
        type B = crate::DefaultBackend;
        // three agents, parameters of 2×2 and 1×2 values: n = 6
        let shapes = [[3, 2, 2], [3, 1, 2]];
        let mut adam =
            super::PopulationAdamConfig::new().init::<B>(&[1e-3; 3], &shapes, &Default::default());
        // moment value 100·agent + index within the agent's n values, in snapshot order
        let m: Vec<f32> = (0..3)
            .flat_map(|k| (0..6).map(move |i| (100 * k + i) as f32))
            .collect();
        let v: Vec<f32> = m.iter().map(|x| -x).collect();
        let snap = AdamSnapshot {
            time: vec![1, 2, 3],
            shapes: shapes.to_vec(),
            m: m.clone(),
            v: v.clone(),
        };
        adam.restore(&snap).unwrap();
        // per parameter: agent k's first parameter is its values 0..4, the second 4..6
        assert_eq!(adam.m[0][4..8], [100.0, 101.0, 102.0, 103.0]);
        assert_eq!(adam.m[1][2..4], [104.0, 105.0]);
        assert_eq!(adam.snapshot(), snap);

        let part = adam.select(&[2, 0]);
        let picked = part.snapshot();
        assert_eq!(picked.time, [3, 1]);
        assert_eq!(picked.m[..6], m[12..18]);
        assert_eq!(picked.m[6..], m[..6]);
        assert_eq!(picked.v[..6], v[12..18]);

        // back in with agent 2's moments changed: only agent 2 changes
        let mut changed = picked.clone();
        changed.m[0] = 0.5;
        changed.v[5] = 0.25;
        let mut part = part;
        part.restore(&changed).unwrap();
        adam.absorb(&part, &[2, 0]);
        let after = adam.snapshot();
        let (mut want_m, mut want_v) = (m.clone(), v.clone());
        want_m[12] = 0.5;
        want_v[17] = 0.25;
        assert_eq!((after.m, after.v), (want_m, want_v));

        let mut wrong = snap.clone();
        wrong.m.pop();
        assert!(adam.restore(&wrong).is_err());
    }

    /// Found by `experiment all`: a diverging critic's g² overflowed f32, serde_json wrote the
    /// second moment as `null`, and the checkpoint could not be read back.
    #[test]
    fn an_overflowed_second_moment_survives_a_json_round_trip() {
        let snap = AdamSnapshot {
            time: vec![7],
            shapes: vec![[1, 1, 3]],
            m: vec![0.5, -1.0, 2.0],
            v: vec![1.0, f32::INFINITY, 0.25],
        };
        let text = serde_json::to_string(&snap).unwrap();
        assert!(text.contains("null"), "{text}");
        let back: AdamSnapshot = serde_json::from_str(&text).unwrap();
        assert_eq!(back, snap);
        // A null first moment is not a state a finite run can reach: refused.
        let bad = text.replacen("0.5", "null", 1);
        assert!(serde_json::from_str::<AdamSnapshot>(&bad).is_err());
    }
}
