//! Networks with a leading population dimension: P independent MLPs evaluated as one batched
//! matmul per layer.
//!
//! A layer holds weights `[P, in, out]` and biases `[P, 1, out]`; the input is `[P, N, in]`
//! (N states per agent) and the output `[P, N, out]`. Agent k only ever touches slice k, so the
//! agents are independent: the gradient of a loss summed over agents, restricted to slice k, is
//! the gradient of agent k's own loss.

use crate::fused::{population_linear, population_log_softmax};
use crate::ops::PopulationOps;
use crate::seeding::{Stream, stream};
use crate::spec::float_tensor;
use burn::config::Config;
use burn::module::{Module, Param};
use burn::tensor::backend::Backend;
use burn::tensor::{Int, Tensor, TensorData};

/// Shape of one network (actor or critic): hidden layers with ReLU between them.
#[derive(Config, Debug, PartialEq)]
pub struct MlpConfig {
    /// Sizes of the hidden layers. Default: one layer of 64 units (the paper's Acrobot
    /// network; Cart-Pole uses 16).
    #[config(default = "vec![64]")]
    pub hidden: Vec<usize>,
}

impl MlpConfig {
    /// Layer widths from input to output.
    fn widths(&self, input: usize, output: usize) -> Vec<usize> {
        let mut w = Vec::with_capacity(self.hidden.len() + 2);
        w.push(input);
        w.extend_from_slice(&self.hidden);
        w.push(output);
        w
    }

    /// A population of MLPs `input → hidden… → output`, agent k initialised from `seeds[k]`.
    ///
    /// Each agent's layers are drawn as Burn's `Linear` default (Kaiming-uniform with gain
    /// 1/√3, i.e. weights and biases uniform in ±1/√fan_in, PyTorch's default), from the agent's
    /// own stream, so an agent's initial weights do not depend on P or on the backend.
    pub fn init<B: Backend>(
        &self,
        input: usize,
        output: usize,
        seeds: &[u64],
        purpose: Stream,
        device: &B::Device,
    ) -> PopulationMlp<B> {
        let widths = self.widths(input, output);
        let mut rngs: Vec<_> = seeds.iter().map(|&s| stream(s, purpose)).collect();
        let p = seeds.len();
        let layers = widths
            .windows(2)
            .map(|w| {
                let (fan_in, fan_out) = (w[0], w[1]);
                let bound = 3.0f64.sqrt() * (1.0 / 3.0f64.sqrt()) * (1.0 / (fan_in as f64).sqrt());
                let mut weight = Vec::with_capacity(p * fan_in * fan_out);
                let mut bias = Vec::with_capacity(p * fan_out);
                for rng in rngs.iter_mut() {
                    weight.extend((0..fan_in * fan_out).map(|_| rng.uniform(-bound, bound) as f32));
                    bias.extend((0..fan_out).map(|_| rng.uniform(-bound, bound) as f32));
                }
                PopulationLinear {
                    weight: Param::from_tensor(float_tensor(weight, [p, fan_in, fan_out], device)),
                    bias: Param::from_tensor(float_tensor(bias, [p, 1, fan_out], device)),
                }
            })
            .collect();
        PopulationMlp { layers }
    }
}

/// An actor and a critic for `agents`, each agent's networks initialised from its own seed.
pub fn init_actor_critic<B: Backend>(
    actor: &MlpConfig,
    critic: &MlpConfig,
    agents: &[crate::spec::AgentSpec],
    obs_size: usize,
    num_actions: usize,
    device: &B::Device,
) -> (Actor<B>, Critic<B>) {
    let seeds: Vec<u64> = agents.iter().map(|a| a.seed).collect();
    (
        Actor {
            net: actor.init(obs_size, num_actions, &seeds, Stream::ActorInit, device),
        },
        Critic {
            net: critic.init(obs_size, 1, &seeds, Stream::CriticInit, device),
        },
    )
}

/// One affine layer for P agents: `y = x · W + b`.
#[derive(Module, Debug)]
pub struct PopulationLinear<B: Backend> {
    /// Weights, `[P, in, out]`.
    pub weight: Param<Tensor<B, 3>>,
    /// Biases, `[P, 1, out]`.
    pub bias: Param<Tensor<B, 3>>,
}

impl<B: PopulationOps> PopulationLinear<B> {
    /// `[P, N, in] → [P, N, out]` (one fused kernel and autodiff node on the CPU backends,
    /// with the bits of `x.matmul(W) + b`: [`crate::fused::linear`]).
    pub fn forward(&self, x: Tensor<B, 3>) -> Tensor<B, 3> {
        population_linear(x, self.weight.val(), self.bias.val())
    }
}

/// P independent MLPs with ReLU between layers and a linear output.
#[derive(Module, Debug)]
pub struct PopulationMlp<B: Backend> {
    /// The layers, input first.
    pub layers: Vec<PopulationLinear<B>>,
}

impl<B: PopulationOps> PopulationMlp<B> {
    /// `[P, N, in] → [P, N, out]`.
    pub fn forward(&self, x: Tensor<B, 3>) -> Tensor<B, 3> {
        self.forward_with(x, |p| p.val())
    }

    /// The forward pass of the agents `idx` only, through their slices of every parameter
    /// (so gradients reach this population's parameters): `[K, N, in] → [K, N, out]`.
    pub fn forward_agents(&self, idx: &Tensor<B, 1, Int>, x: Tensor<B, 3>) -> Tensor<B, 3> {
        self.forward_with(x, |p| p.val().select(0, idx.clone()))
    }

    /// x ↦ relu(x·W₁ + b₁) … ·W_L + b_L with each W, b taken by `param`.
    fn forward_with(
        &self,
        mut x: Tensor<B, 3>,
        param: impl Fn(&Param<Tensor<B, 3>>) -> Tensor<B, 3>,
    ) -> Tensor<B, 3> {
        if let [hidden, output] = &self.layers[..] {
            // one hidden layer (the paper's networks): one fused node where the backend has it
            let params = [&hidden.weight, &hidden.bias, &output.weight, &output.bias].map(param);
            return B::population_mlp(x, params);
        }
        let last = self.layers.len() - 1;
        for (i, layer) in self.layers.iter().enumerate() {
            x = population_linear(x, param(&layer.weight), param(&layer.bias));
            if i < last {
                x = B::population_relu(x);
            }
        }
        x
    }
}

impl<B: Backend> PopulationMlp<B> {
    /// Population size P.
    pub fn population(&self) -> usize {
        self.layers[0].weight.dims()[0]
    }

    /// Every parameter, in a fixed order (layer by layer, weight then bias).
    pub fn params(&self) -> Vec<&Param<Tensor<B, 3>>> {
        self.layers
            .iter()
            .flat_map(|l| [&l.weight, &l.bias])
            .collect()
    }

    /// Every parameter, mutably, in the order of [`Self::params`].
    pub fn params_mut(&mut self) -> Vec<&mut Param<Tensor<B, 3>>> {
        self.layers
            .iter_mut()
            .flat_map(|l| [&mut l.weight, &mut l.bias])
            .collect()
    }

    /// A population of the agents `agents` (indices into this one; repeats allowed), in that
    /// order: agent i of the result has exactly the parameters of agent `agents[i]`.
    pub fn select(&self, agents: &[usize]) -> Self {
        let device = self.layers[0].weight.device();
        let idx = Tensor::<B, 1, Int>::from_data(
            TensorData::new(agents.iter().map(|&k| k as i64).collect(), [agents.len()]),
            &device,
        );
        // New leaves (detached from the source's graph) so they receive gradients.
        let pick = |p: &Param<Tensor<B, 3>>| {
            Param::from_tensor(p.val().select(0, idx.clone()).detach().require_grad())
        };
        PopulationMlp {
            layers: self
                .layers
                .iter()
                .map(|l| PopulationLinear {
                    weight: pick(&l.weight),
                    bias: pick(&l.bias),
                })
                .collect(),
        }
    }

    /// Write the agents of `part` (made by `self.select(rows)`, rows distinct) back into
    /// rows `rows`; every other row keeps its bits.
    pub fn absorb(&mut self, part: &Self, rows: &[usize]) {
        let p = self.population();
        let device = self.layers[0].weight.device();
        // row k of [self; part]: k itself, or p + i where rows[i] = k
        let mut gather: Vec<i64> = (0..p as i64).collect();
        for (i, &k) in rows.iter().enumerate() {
            gather[k] = (p + i) as i64;
        }
        let idx = Tensor::<B, 1, Int>::from_data(TensorData::new(gather, [p]), &device);
        let merge = |full: &mut Param<Tensor<B, 3>>, sub: &Param<Tensor<B, 3>>| {
            let value = Tensor::cat(vec![full.val(), sub.val()], 0)
                .select(0, idx.clone())
                .detach()
                .require_grad();
            *full = Param::initialized(full.id, value);
        };
        for (l, s) in self.layers.iter_mut().zip(&part.layers) {
            merge(&mut l.weight, &s.weight);
            merge(&mut l.bias, &s.bias);
        }
    }

    /// Agent k's parameters flattened (in the order of [`Self::params`]), for tests and
    /// inspection.
    pub fn agent_parameters(&self, k: usize) -> Vec<f32> {
        self.params()
            .into_iter()
            .flat_map(|p| {
                let t = p.val();
                let [_, a, b] = t.dims();
                t.narrow(0, k, 1)
                    .into_data()
                    .iter::<f32>()
                    .take(a * b)
                    .collect::<Vec<_>>()
            })
            .collect()
    }
}

/// The policy π_θ(a|s) of P agents: an MLP whose outputs are the logits of a categorical
/// distribution over the environment's actions.
#[derive(Module, Debug)]
pub struct Actor<B: Backend> {
    /// Logits network, `[P, N, obs] → [P, N, actions]`.
    pub net: PopulationMlp<B>,
}

impl<B: Backend> Actor<B> {
    /// The observation size and the number of actions of the network.
    pub fn spaces(&self) -> (usize, usize) {
        let layers = &self.net.layers;
        let first = layers.first().map_or(0, |l| l.weight.dims()[1]);
        let last = layers.last().map_or(0, |l| l.weight.dims()[2]);
        (first, last)
    }

    /// The actors of `agents` (see [`PopulationMlp::select`]).
    pub fn select(&self, agents: &[usize]) -> Self {
        Actor {
            net: self.net.select(agents),
        }
    }
}

impl<B: PopulationOps> Actor<B> {
    /// log π(·|s): `[P, N, obs] → [P, N, actions]`.
    pub fn log_probs(&self, obs: Tensor<B, 3>) -> Tensor<B, 3> {
        population_log_softmax(self.net.forward(obs))
    }

    /// π(·|s) of every agent for its own observation: `obs` holds agent k's observation at
    /// `k·d..(k+1)·d` (d = the observation size); the result agent k's action probabilities
    /// at `k·n..(k+1)·n`.
    pub fn action_probs(&self, obs: &[f32]) -> Vec<f32> {
        let (d, _) = self.spaces();
        let p = self.net.layers[0].weight.dims()[0];
        assert_eq!(obs.len(), p * d, "one observation of {d} values per agent");
        let device = self.net.layers[0].weight.device();
        let x: Tensor<B, 3> = crate::spec::float_tensor(obs.to_vec(), [p, 1, d], &device);
        self.log_probs(x).exp().into_data().iter::<f32>().collect()
    }

    /// Every agent's action for its own observation (laid out as in [`Self::action_probs`]):
    /// the most probable one (the lowest on ties) for [`Prediction::Greedy`], or one drawn
    /// from π(·|s) with agent k's generator `rngs[k]` for [`Prediction::Sampled`] (as the
    /// training and the evaluation draw them).
    pub fn predict(&self, obs: &[f32], how: Prediction<'_>) -> Vec<usize> {
        let (_, n) = self.spaces();
        let probs = self.action_probs(obs);
        let rows = probs.chunks(n.max(1));
        match how {
            Prediction::Greedy => rows
                .map(|r| {
                    r.iter()
                        .enumerate()
                        .fold((0, f32::NEG_INFINITY), |best, (i, &p)| {
                            if p > best.1 { (i, p) } else { best }
                        })
                        .0
                })
                .collect(),
            Prediction::Sampled(rngs) => {
                assert_eq!(
                    rngs.len(),
                    probs.len() / n.max(1),
                    "one generator per agent"
                );
                rows.zip(rngs.iter_mut())
                    .map(|(r, rng)| crate::seeding::sample_categorical(r, rng))
                    .collect()
            }
        }
    }
}

/// How [`Actor::predict`] chooses actions.
pub enum Prediction<'a> {
    /// The most probable action.
    Greedy,
    /// An action drawn from π(·|s) with each agent's own generator.
    Sampled(&'a mut [rs_envs::NumpyRng]),
}

/// The critic of P agents: an MLP with one output, `[P, N, obs] → [P, N, 1]`.
///
/// What the output means depends on the learner: V(s) for the neutral learner, u(s) ≈ ln V̄(s)
/// for the exponential one (log-space critic), V̄(s) itself in the `authors` variant.
#[derive(Module, Debug)]
pub struct Critic<B: Backend> {
    /// Value network.
    pub net: PopulationMlp<B>,
}

impl<B: PopulationOps> Critic<B> {
    /// `[P, N, obs] → [P, N, 1]`.
    pub fn forward(&self, obs: Tensor<B, 3>) -> Tensor<B, 3> {
        self.net.forward(obs)
    }
}
