//! Evaluation rollouts: the learned stochastic policies of a population played for a number
//! of test episodes, through the actor's inner (non-autodiff) module, so no graph is built.
//!
//! [`evaluate_envs`] plays any environments (a user's own too) and [`evaluate_policy`] adds the
//! statistics the command line prints (mean, 90% interval, CVaR10, VaR10, per agent and
//! pooled); [`evaluate`] and its relatives take built-in environments by their [`EnvSpec`].
//!
//! ```
//! use rs_agent::prelude::*;
//! use rs_agent::runner::evaluation::evaluate_policy;
//!
//! let env = EnvSpec::paper_cartpole();
//! let agents: Vec<AgentSpec> = (0..2).map(|s| AgentSpec::new(s, -0.01, 7e-4)).collect();
//! let learner = ActorCriticConfig::new()
//!     .init_for::<Autodiff<DefaultBackend>>(&agents, &*env.make(), &Default::default());
//! let trainer = Trainer::new(learner, agents.iter().map(|_| env.make()).collect(), 1)?;
//! let policy = trainer.policy(); // the actors without autodiff
//! let envs = agents.iter().map(|_| env.make()).collect();
//! let eval = evaluate_policy(&policy, envs, &[0, 1], 5, 123).unwrap();
//! assert_eq!(eval.returns[1].len(), 5);
//! assert!(eval.per_agent[0].mean >= 1.0 && eval.pooled.n == 10);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::nn::Actor;
use crate::ops::PopulationOps;
use crate::seeding::{Stream, sample_categorical, stream};
use crate::spec::float_tensor;
use crate::stats::{Summary, summarize};
use burn::tensor::Tensor;
use rs_envs::{Env, EnvError, EnvSpec};

/// Play `episodes` test episodes for each agent of `actor` (a `valid()` module). Every
/// agent's environment is first reset with `seed`, so all agents face the same sequence of
/// start states; agent k's actions come from a stream of its own seed `agent_seeds[k]` mixed
/// with `seed`. Returns the undiscounted returns, per agent.
pub fn evaluate<B: PopulationOps>(
    actor: &Actor<B>,
    env: &EnvSpec,
    agent_seeds: &[u64],
    episodes: usize,
    seed: u64,
) -> Result<Vec<Vec<f64>>, EnvError> {
    let envs = vec![env.clone(); agent_seeds.len()];
    evaluate_each(actor, &envs, agent_seeds, episodes, seed)
}

/// [`evaluate`] with one environment per agent (`envs[k]` for agent k), e.g. one copy of an
/// actor per perturbed physical constant, all played as one batch. Agent k's returns depend
/// only on its parameters, `envs[k]`, `agent_seeds[k]` and `seed`.
pub fn evaluate_each<B: PopulationOps>(
    actor: &Actor<B>,
    envs: &[EnvSpec],
    agent_seeds: &[u64],
    episodes: usize,
    seed: u64,
) -> Result<Vec<Vec<f64>>, EnvError> {
    let returns = evaluate_each_until(actor, envs, agent_seeds, episodes, seed, &|| false)?;
    Ok(returns.unwrap_or_default())
}

/// [`evaluate`], stopped early when `stop()` turns true (it is asked before every batch step,
/// e.g. a cancellation token's `is_cancelled`): `Ok(None)` then, and no partial returns.
pub fn evaluate_until<B: PopulationOps>(
    actor: &Actor<B>,
    env: &EnvSpec,
    agent_seeds: &[u64],
    episodes: usize,
    seed: u64,
    stop: &dyn Fn() -> bool,
) -> Result<Option<Vec<Vec<f64>>>, EnvError> {
    let envs = vec![env.clone(); agent_seeds.len()];
    evaluate_each_until(actor, &envs, agent_seeds, episodes, seed, stop)
}

/// [`evaluate_each`], stopped early when `stop()` turns true (see [`evaluate_until`]).
pub fn evaluate_each_until<B: PopulationOps>(
    actor: &Actor<B>,
    envs: &[EnvSpec],
    agent_seeds: &[u64],
    episodes: usize,
    seed: u64,
    stop: &dyn Fn() -> bool,
) -> Result<Option<Vec<Vec<f64>>>, EnvError> {
    let envs = envs.iter().map(EnvSpec::make).collect();
    evaluate_envs_until(actor, envs, agent_seeds, episodes, seed, stop)
}

/// The test returns of [`evaluate`] in any environments, agent k's in `envs[k]` (fresh or
/// not: each is reset with `seed` first). Agent k's returns depend only on its parameters,
/// `envs[k]`, `agent_seeds[k]` and `seed`. Environments whose spaces differ from each other
/// or from the actor's are an error.
pub fn evaluate_envs<B: PopulationOps>(
    actor: &Actor<B>,
    envs: Vec<Box<dyn Env + Send>>,
    agent_seeds: &[u64],
    episodes: usize,
    seed: u64,
) -> Result<Vec<Vec<f64>>, EnvError> {
    let returns = evaluate_envs_until(actor, envs, agent_seeds, episodes, seed, &|| false)?;
    Ok(returns.unwrap_or_default())
}

/// One agent's test returns and their statistics, and all agents' pooled.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Evaluation {
    /// The returns, per agent, in episode order.
    pub returns: Vec<Vec<f64>>,
    /// The statistics of each agent's returns.
    pub per_agent: Vec<Summary>,
    /// The statistics of all agents' returns together.
    pub pooled: Summary,
}

impl Evaluation {
    /// The statistics of `returns` (per agent); refused ([`EnvError::Invalid`]) without an
    /// agent, or with an agent without a return: there is nothing to summarise.
    pub fn of(returns: Vec<Vec<f64>>) -> Result<Self, EnvError> {
        if returns.is_empty() {
            return Err(EnvError::Invalid(
                "an evaluation of no agents: give at least one".into(),
            ));
        }
        if let Some(k) = returns.iter().position(Vec::is_empty) {
            return Err(EnvError::Invalid(format!(
                "agent {k} has no test returns: an evaluation needs at least one episode"
            )));
        }
        let per_agent = returns.iter().map(|r| summarize(r)).collect();
        let all: Vec<f64> = returns.iter().flatten().copied().collect();
        Ok(Evaluation {
            pooled: summarize(&all),
            per_agent,
            returns,
        })
    }
}

/// The error of agent `k`'s environment giving what cannot be used.
fn bad_output(k: usize, why: String) -> EnvError {
    EnvError::BadOutput(format!(
        "agent {k}'s environment {why}: an environment must give observations of the \
         policy's length with finite values, and finite rewards"
    ))
}

/// [`evaluate_envs`] and the statistics the command line reports: per agent and pooled, the
/// mean, its 90% interval, CVaR10 and VaR10 ([`crate::stats`]). `episodes` must be at least 1.
pub fn evaluate_policy<B: PopulationOps>(
    actor: &Actor<B>,
    envs: Vec<Box<dyn Env + Send>>,
    agent_seeds: &[u64],
    episodes: usize,
    seed: u64,
) -> Result<Evaluation, EnvError> {
    check_request(agent_seeds, episodes)?;
    Evaluation::of(evaluate_envs(actor, envs, agent_seeds, episodes, seed)?)
}

/// An evaluation needs an agent and an episode.
fn check_request(agent_seeds: &[u64], episodes: usize) -> Result<(), EnvError> {
    if agent_seeds.is_empty() {
        return Err(EnvError::Invalid(
            "an evaluation of no agents: give one seed (and one environment) per agent".into(),
        ));
    }
    if episodes == 0 {
        return Err(EnvError::Invalid(
            "an evaluation of 0 episodes: give at least one".into(),
        ));
    }
    Ok(())
}

/// How [`EvalConfig::evaluate`] tests a population's policies.
#[derive(burn::config::Config, Debug, PartialEq)]
pub struct EvalConfig {
    /// Test episodes per agent. Default 1,000 (`rs-train eval`'s).
    #[config(default = 1000)]
    pub episodes: usize,
    /// Seed of the test episodes' resets and action streams. Default 12345 (`rs-train
    /// eval`'s).
    #[config(default = 12345)]
    pub seed: u64,
    /// Play each state's most probable action instead of sampling from the policy. Default
    /// false: the paper tests the stochastic policies.
    #[config(default = false)]
    pub deterministic: bool,
}

impl EvalConfig {
    /// Test `actor`'s agents (agent k with seed `agent_seeds[k]` in `envs[k]`) and summarise
    /// their returns as [`evaluate_policy`] does. The environments are borrowed: their own
    /// counters are still there to read afterwards.
    pub fn evaluate<B: PopulationOps>(
        &self,
        actor: &Actor<B>,
        envs: &mut [Box<dyn Env + Send>],
        agent_seeds: &[u64],
    ) -> Result<Evaluation, EnvError> {
        check_request(agent_seeds, self.episodes)?;
        let returns = play_tests(
            actor,
            envs,
            agent_seeds,
            self.episodes,
            self.seed,
            self.deterministic,
            &|| false,
        )?;
        Evaluation::of(returns.unwrap_or_default())
    }
}

/// [`evaluate_envs`], stopped early when `stop()` turns true (see [`evaluate_until`]).
pub fn evaluate_envs_until<B: PopulationOps>(
    actor: &Actor<B>,
    mut envs: Vec<Box<dyn Env + Send>>,
    agent_seeds: &[u64],
    episodes: usize,
    seed: u64,
    stop: &dyn Fn() -> bool,
) -> Result<Option<Vec<Vec<f64>>>, EnvError> {
    play_tests(actor, &mut envs, agent_seeds, episodes, seed, false, stop)
}

/// The index of the largest probability (the first of equal ones).
fn most_probable(probs: &[f32]) -> usize {
    let mut best = 0;
    for (i, &p) in probs.iter().enumerate() {
        if p > probs[best] {
            best = i;
        }
    }
    best
}

/// A test of `actor`'s `p` agents needs one environment per agent, each with the actor's spaces.
fn check_test<B: PopulationOps>(
    actor: &Actor<B>,
    envs: &[Box<dyn Env + Send>],
    p: usize,
) -> Result<(), EnvError> {
    let (d, n_act) = actor.spaces();
    if envs.len() != p || actor.net.layers[0].weight.dims()[0] != p {
        return Err(EnvError::InvalidParameter {
            name: "agents".into(),
            value: envs.len() as f64,
            reason: "one environment and one seed per agent of the actor are needed",
        });
    }
    if let Some(e) = envs
        .iter()
        .find(|e| e.observation_size() != d || e.num_actions() != n_act)
    {
        return Err(EnvError::InvalidParameter {
            name: "observation_size".into(),
            value: e.observation_size() as f64,
            reason: "the environments' spaces must be the actor's",
        });
    }
    Ok(())
}

/// The test rollouts of [`evaluate_envs_until`] on borrowed environments; `greedy` plays the
/// most probable action (the action streams are drawn from all the same, so a greedy and a
/// sampled test reset the same episodes).
fn play_tests<B: PopulationOps>(
    actor: &Actor<B>,
    envs: &mut [Box<dyn Env + Send>],
    agent_seeds: &[u64],
    episodes: usize,
    seed: u64,
    greedy: bool,
    stop: &dyn Fn() -> bool,
) -> Result<Option<Vec<Vec<f64>>>, EnvError> {
    let p = agent_seeds.len();
    if p == 0 && envs.is_empty() {
        return Ok(Some(Vec::new()));
    }
    check_test(actor, envs, p)?;
    let (d, n_act) = actor.spaces();
    let device = actor.net.layers[0].weight.device();
    let mut rngs: Vec<_> = agent_seeds
        .iter()
        .map(|&s| stream(s ^ seed.rotate_left(32), Stream::Evaluation))
        .collect();
    let mut obs = Vec::with_capacity(p * d);
    for (k, e) in envs.iter_mut().enumerate() {
        let first = e.reset(Some(seed));
        if let Some(why) = super::observation_fault(&first, d) {
            return Err(bad_output(
                k,
                format!("returned {why} from reset(seed = {seed})"),
            ));
        }
        obs.extend_from_slice(&first);
    }
    let mut returns = vec![Vec::with_capacity(episodes); p];
    let mut current = vec![0.0f64; p];
    // The agents in the batch: all, then, once at most three quarters of them are still
    // playing, the actors of those alone (a batch costs in proportion to its size; agents
    // whose episodes are long finish last). Each agent's forward pass is its own, whatever
    // the batch.
    let mut live: Vec<usize> = (0..p).collect();
    let mut part: Option<Actor<B>> = None;
    loop {
        let playing: Vec<usize> = live
            .iter()
            .copied()
            .filter(|&k| returns[k].len() < episodes)
            .collect();
        if playing.is_empty() {
            break;
        }
        if stop() {
            return Ok(None);
        }
        if playing.len() < live.len() && super::should_shrink(playing.len(), live.len()) {
            part = Some(actor.select(&playing));
            live = playing;
        }
        let q = live.len();
        let x: Vec<f32> = live
            .iter()
            .flat_map(|&k| obs[k * d..(k + 1) * d].iter().copied())
            .collect();
        let x: Tensor<B, 3> = float_tensor(x, [q, 1, d], &device);
        let batch = part.as_ref().unwrap_or(actor);
        let probs: Vec<f32> = batch.log_probs(x).exp().into_data().iter::<f32>().collect();
        for (i, &k) in live.iter().enumerate() {
            if returns[k].len() >= episodes {
                continue;
            }
            let row = &probs[i * n_act..(i + 1) * n_act];
            let sampled = sample_categorical(row, &mut rngs[k]);
            let a = if greedy { most_probable(row) } else { sampled };
            let step = envs[k].step(a)?;
            if let Some(why) = super::step_fault(&step, d) {
                return Err(bad_output(k, format!("returned {why}")));
            }
            current[k] += step.reward;
            let done = step.terminated || step.truncated;
            if done {
                returns[k].push(current[k]);
                current[k] = 0.0;
            }
            super::next_observation(
                envs[k].as_mut(),
                &step.observation,
                done,
                &mut obs[k * d..(k + 1) * d],
            )
            .map_err(|why| bad_output(k, why))?;
        }
    }
    Ok(Some(returns))
}
