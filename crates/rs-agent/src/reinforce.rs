//! Risk-sensitive REINFORCE (paper eq. 14; the predecessor method, reference \[16\]).
//!
//! Monte Carlo: one update of an agent at the end of each of its episodes, with
//! R_t = Σ_{t'≥t} γ^{t'−t} r_{t'}:
//!
//! ```text
//! weight      w_t = β · e^{β R_t}                 (β = 0: w_t = R_t, plain REINFORCE)
//! actor loss      = −Σ_t sg(w_t) · log π_θ(a_t|s_t)
//! ```
//!
//! With the optional baseline, a log-space critic u(s) ≈ ln E[e^{βR} | s] is fitted with the
//! exponential critic's loss (e^{βR_t} − e^{u(s_t)})² and the weight becomes
//! w_t = β·(e^{βR_t} − e^{u(s_t)}) (β = 0: a value critic fitted by (R_t − V(s_t))², and
//! w_t = R_t − V(s_t)).
//!
//! The weights are computed in f64 on the CPU; one that overflows is an error naming the agent,
//! episode and step, never trained through. Acting uses the actor's inner module (no autodiff
//! graph); at an episode's end the episode's log-probabilities are recomputed with autodiff for
//! the agents that finished, as one padded batch `[K, T_max, ·]` over their slices of the
//! population's parameters.

use crate::learner::{PopulationLearner, Transitions, UpdateStats};
use crate::nn::{Actor, Critic, MlpConfig, init_actor_critic};
use crate::ops::PopulationBackend;
use crate::optim::{self, PopulationAdam, PopulationAdamConfig};
use crate::spec::{AgentError, AgentSpec, float_tensor};
use crate::td::exponential::exponential_difference;
use burn::config::Config;
use burn::module::AutodiffModule;
use burn::tensor::activation::log_softmax;
use burn::tensor::{Bool, Int, Tensor, TensorData};

/// Everything that defines a REINFORCE learner except the agents.
#[derive(Config, Debug, PartialEq)]
pub struct ReinforceConfig {
    /// The actor's network. Default: one hidden layer of 64 units.
    #[config(default = "MlpConfig::new()")]
    pub actor: MlpConfig,
    /// The baseline critic's network (used only with `baseline`). Default: 64 units.
    #[config(default = "MlpConfig::new()")]
    pub critic: MlpConfig,
    /// Discount factor γ. Default 0.99.
    #[config(default = 0.99)]
    pub gamma: f64,
    /// Factor applied to rewards before learning (never to reported returns). Default 1.
    #[config(default = 1.0)]
    pub reward_scale: f64,
    /// Subtract a learned critic baseline. Default false (the paper's eq. 14).
    #[config(default = false)]
    pub baseline: bool,
    /// Adam's hyper-parameters. Default PyTorch's.
    #[config(default = "PopulationAdamConfig::new()")]
    pub adam: PopulationAdamConfig,
}

impl ReinforceConfig {
    /// A learner for `agents` on `env`'s observation size and action count.
    pub fn init_for<B: PopulationBackend>(
        &self,
        agents: &[AgentSpec],
        env: &dyn rs_envs::Env,
        device: &B::Device,
    ) -> Reinforce<B> {
        self.init(agents, env.observation_size(), env.num_actions(), device)
    }

    /// A learner for `agents` on an environment with `obs_size` observations and
    /// `num_actions` actions.
    pub fn init<B: PopulationBackend>(
        &self,
        agents: &[AgentSpec],
        obs_size: usize,
        num_actions: usize,
        device: &B::Device,
    ) -> Reinforce<B> {
        let (actor, critic) = init_actor_critic(
            &self.actor,
            &self.critic,
            agents,
            obs_size,
            num_actions,
            device,
        );
        let (actor_opt, critic_opt) =
            optim::init_pair(&self.adam, agents, &actor.net, &critic.net, device);
        Reinforce {
            actor_opt,
            critic_opt,
            actor,
            critic,
            config: self.clone(),
            agents: agents.to_vec(),
            episodes: vec![Episode::default(); agents.len()],
            episode_index: vec![0; agents.len()],
            device: device.clone(),
        }
    }
}

/// One agent's episode in progress (what an update at its end will use).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Episode {
    /// Observations, `T × obs_size`.
    pub obs: Vec<f32>,
    /// Actions.
    pub actions: Vec<i64>,
    /// Scaled rewards.
    pub rewards: Vec<f32>,
}

/// A population of risk-sensitive REINFORCE agents.
#[derive(Debug, Clone)]
pub struct Reinforce<B: PopulationBackend> {
    /// The actors of all agents.
    pub actor: Actor<B>,
    /// The baseline critics (trained only with `baseline`).
    pub critic: Critic<B>,
    /// Adam for the actors.
    pub actor_opt: PopulationAdam<B::InnerBackend>,
    /// Adam for the critics.
    pub critic_opt: PopulationAdam<B::InnerBackend>,
    config: ReinforceConfig,
    agents: Vec<AgentSpec>,
    episodes: Vec<Episode>,
    episode_index: Vec<u64>,
    device: B::Device,
}

/// The finished agents' episodes, padded to the longest (T = `t_max` steps), row-major
/// [K, T, ·].
struct EpisodeBatch {
    t_max: usize,
    obs: Vec<f32>,
    actions: Vec<i64>,
    /// 1 on a real step, 0 on padding.
    valid: Vec<f32>,
    returns: Vec<f64>,
}

impl<B: PopulationBackend> Reinforce<B> {
    /// The learner's configuration.
    pub fn config(&self) -> &ReinforceConfig {
        &self.config
    }

    /// The episodes in progress and the per-agent episode counters, for checkpoints.
    pub fn pending(&self) -> (Vec<Episode>, Vec<u64>) {
        (self.episodes.clone(), self.episode_index.clone())
    }

    /// Restore what [`Self::pending`] returned.
    pub fn set_pending(&mut self, episodes: Vec<Episode>, index: Vec<u64>) {
        assert_eq!(episodes.len(), self.agents.len(), "one episode per agent");
        self.episodes = episodes;
        self.episode_index = index;
    }

    /// The finished agents' episodes as a batch padded to the longest, [K, T, ·], with the
    /// discounted returns R_t = Σ_{i≥t} γ^{i−t} r_i in f64.
    fn episode_batch(&self, finished: &[usize], obs_size: usize) -> EpisodeBatch {
        let k_n = finished.len();
        let t_max = finished
            .iter()
            .map(|&k| self.episodes[k].rewards.len())
            .max()
            .unwrap_or(0);
        let gamma = self.config.gamma;
        let mut obs = vec![0f32; k_n * t_max * obs_size];
        let mut actions = vec![0i64; k_n * t_max];
        let mut valid = vec![0f32; k_n * t_max];
        let mut returns = vec![0f64; k_n * t_max];
        for (j, &k) in finished.iter().enumerate() {
            let ep = &self.episodes[k];
            let n = ep.rewards.len();
            obs[j * t_max * obs_size..(j * t_max + n) * obs_size].copy_from_slice(&ep.obs);
            actions[j * t_max..j * t_max + n].copy_from_slice(&ep.actions);
            let mut r = 0.0;
            for t in (0..n).rev() {
                r = f64::from(ep.rewards[t]) + gamma * r;
                returns[j * t_max + t] = r;
                valid[j * t_max + t] = 1.0;
            }
        }
        EpisodeBatch {
            t_max,
            obs,
            actions,
            valid,
            returns,
        }
    }

    /// The actor's weights w_t (R_t − b_t for β = 0, β (e^{βR_t} − e^{b_t}) otherwise, b the
    /// baseline or 0) and the critic's targets (R_t, or βR_t), per padded step; an error where a
    /// weight leaves f32.
    fn weights(
        &self,
        finished: &[usize],
        t_max: usize,
        returns: &[f64],
        base_values: Option<&[f64]>,
    ) -> Result<(Vec<f32>, Vec<f32>), AgentError> {
        let k_n = finished.len();
        let mut weights = vec![0f32; k_n * t_max];
        let mut targets = vec![0f32; k_n * t_max];
        for (j, &k) in finished.iter().enumerate() {
            let beta = self.agents[k].beta;
            for t in 0..self.episodes[k].rewards.len() {
                let i = j * t_max + t;
                let r = returns[i];
                let b = base_values.map(|v| v[i]);
                let (w, y) = if beta == 0.0 {
                    (r - b.unwrap_or(0.0), r)
                } else {
                    let e = (beta * r).exp();
                    (beta * (e - b.map_or(0.0, f64::exp)), beta * r)
                };
                if !w.is_finite() || w.abs() > f64::from(f32::MAX) {
                    return Err(AgentError::NonFinite {
                        agent: k,
                        episode: self.episode_index[k],
                        step: t as u64,
                        critic_loss: f32::NAN,
                        actor_loss: w as f32,
                    });
                }
                weights[i] = w as f32;
                targets[i] = y as f32;
            }
        }
        Ok((weights, targets))
    }

    /// Per agent, the means over its episode of the losses and of the certainty equivalent.
    fn update_stats(
        &self,
        finished: &[usize],
        t_max: usize,
        actor_sums: &[f32],
        critic_sums: Option<Vec<f32>>,
        base_values: Option<Vec<f64>>,
    ) -> Vec<UpdateStats> {
        let ce_sums = base_values.map(|v| {
            finished
                .iter()
                .enumerate()
                .map(|(j, &k)| {
                    let beta = self.agents[k].beta;
                    let n = self.episodes[k].rewards.len();
                    let s: f64 = v[j * t_max..j * t_max + n].iter().sum();
                    (if beta == 0.0 { s } else { s / beta }) as f32
                })
                .collect::<Vec<_>>()
        });
        finished
            .iter()
            .enumerate()
            .map(|(j, &k)| {
                let n = self.episodes[k].rewards.len() as f32;
                UpdateStats {
                    critic_loss: critic_sums.as_ref().map_or(0.0, |c| c[j] / n),
                    actor_loss: actor_sums[j] / n,
                    certainty_equivalent: ce_sums.as_ref().map_or(f32::NAN, |c| c[j] / n),
                }
            })
            .collect()
    }

    /// Update the agents in `finished` on their completed episodes.
    fn update(
        &mut self,
        finished: &[usize],
        obs_size: usize,
    ) -> Result<Vec<UpdateStats>, AgentError> {
        let p = self.agents.len();
        let k_n = finished.len();
        let device = self.device.clone();

        // Padded batch [K, T, ·] and the discounted returns R_t (f64).
        let EpisodeBatch {
            t_max,
            obs,
            actions,
            valid,
            returns,
        } = self.episode_batch(finished, obs_size);
        let idx = Tensor::<B, 1, Int>::from_data(
            TensorData::new(
                finished.iter().map(|&k| k as i64).collect::<Vec<_>>(),
                [k_n],
            ),
            &device,
        );
        let x: Tensor<B, 3> = float_tensor(obs, [k_n, t_max, obs_size], &device);
        let valid_t: Tensor<B, 3> = float_tensor(valid.clone(), [k_n, t_max, 1], &device);

        // Baseline values u(s_t) (or V(s_t)), with gradient for the critic's loss.
        let baseline = self
            .config
            .baseline
            .then(|| self.critic.net.forward_agents(&idx, x.clone()));
        let base_values: Option<Vec<f64>> = baseline
            .as_ref()
            .map(|b| b.clone().inner().into_data().iter::<f64>().collect());

        // Weights w_t in f64 on the CPU.
        let (weights, targets) = self.weights(finished, t_max, &returns, base_values.as_deref())?;
        // actor loss = −Σ_t sg(w_t) log π(a_t|s_t), per agent [K, T, 1]
        let log_probs = log_softmax(self.actor.net.forward_agents(&idx, x), 2);
        let a = Tensor::<B, 3, Int>::from_data(TensorData::new(actions, [k_n, t_max, 1]), &device);
        let w: Tensor<B, 3> = float_tensor(weights, [k_n, t_max, 1], &device);
        let actor_loss = (log_probs.gather(2, a) * w).neg();
        let mut loss = actor_loss.clone().sum();

        // critic loss: (e^{βR} − e^u)² = (e^u (e^{βR−u} − 1))² for β ≠ 0, (R − V)² for β = 0
        let critic_loss = baseline.map(|u| {
            let y: Tensor<B, 3> = float_tensor(targets, [k_n, t_max, 1], &device);
            let neutral: Vec<bool> = finished
                .iter()
                .map(|&k| self.agents[k].beta == 0.0)
                .collect();
            let neutral =
                Tensor::<B, 3, Bool>::from_data(TensorData::new(neutral, [k_n, 1, 1]), &device)
                    .expand([k_n, t_max, 1]);
            let u_x = u.clone().mask_fill(neutral.clone(), 0.0);
            let y_x = y.clone().mask_fill(neutral.clone(), 0.0);
            let exp_loss = exponential_difference(y_x, u_x).square();
            let neutral_loss = (y - u).square();
            exp_loss.mask_where(neutral, neutral_loss) * valid_t.clone()
        });
        if let Some(c) = &critic_loss {
            loss = loss + c.clone().sum();
        }
        // backward, then Adam for the agents that finished an episode
        let mut grads = loss.backward();
        let mut active = vec![false; p];
        finished.iter().for_each(|&k| active[k] = true);
        self.actor_opt
            .step(&mut self.actor.net, &mut grads, &active);
        if critic_loss.is_some() {
            self.critic_opt
                .step(&mut self.critic.net, &mut grads, &active);
        }

        // Per-agent means over the episode.
        let per_agent = |t: Tensor<B, 3>| -> Vec<f32> {
            t.inner().sum_dim(1).into_data().iter::<f32>().collect()
        };
        let actor_sums = per_agent(actor_loss * valid_t.clone());
        let critic_sums = critic_loss.map(per_agent);
        Ok(self.update_stats(finished, t_max, &actor_sums, critic_sums, base_values))
    }
}

impl<B: PopulationBackend> PopulationLearner<B> for Reinforce<B> {
    /// Nothing: acting builds no graph.
    type Pending = ();

    fn agents(&self) -> &[AgentSpec] {
        &self.agents
    }

    fn set_rate_factor(&mut self, agent: usize, factor: f64) {
        let a = self.agents[agent];
        self.actor_opt.set_learning_rate(agent, a.lr_actor * factor);
        self.critic_opt
            .set_learning_rate(agent, a.lr_critic * factor);
    }

    fn actor(&self) -> &Actor<B> {
        &self.actor
    }

    /// The agent's own reward scale, else the learner's (REINFORCE has no variants: an
    /// agent's `variant` is not read).
    fn reward_scale(&self, agent: usize) -> f64 {
        self.agents[agent]
            .reward_scale
            .unwrap_or(self.config.reward_scale)
    }

    fn device(&self) -> &B::Device {
        &self.device
    }

    fn act(&mut self, obs: Tensor<B, 3>) -> (Vec<f32>, ()) {
        // The inner module: no autodiff graph for a pass that is never back-propagated.
        let actor = self.actor.valid();
        let probs = actor
            .log_probs(obs.inner())
            .exp()
            .into_data()
            .iter::<f32>()
            .collect();
        (probs, ())
    }

    fn learn(
        &mut self,
        _: (),
        _obs: Tensor<B, 3>,
        t: &Transitions<'_>,
    ) -> Result<Vec<Option<UpdateStats>>, AgentError> {
        let d = t.obs_size;
        let mut finished = Vec::new();
        for k in 0..self.agents.len() {
            if !t.active[k] {
                continue;
            }
            let ep = &mut self.episodes[k];
            ep.obs.extend_from_slice(&t.obs[k * d..(k + 1) * d]);
            ep.actions.push(t.actions[k] as i64);
            ep.rewards.push(t.rewards[k]);
            if t.done[k] {
                finished.push(k);
            }
        }
        let mut out = vec![None; self.agents.len()];
        if finished.is_empty() {
            return Ok(out);
        }
        let stats = self.update(&finished, d)?;
        for (&k, s) in finished.iter().zip(stats) {
            out[k] = Some(s);
            self.episodes[k] = Episode::default();
            self.episode_index[k] += 1;
        }
        Ok(out)
    }
}
