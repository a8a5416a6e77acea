//! Evaluation rollouts: the learned stochastic policies of a population played for a number
//! of test episodes, through the actor's inner (non-autodiff) module, so no graph is built.

use crate::nn::Actor;
use crate::seeding::{Stream, sample_categorical, stream};
use crate::spec::float_tensor;
use burn::tensor::Tensor;
use burn::tensor::backend::Backend;
use rs_envs::EnvError;
use rs_envs::EnvSpec;

/// Play `episodes` test episodes for each agent of `actor` (a `valid()` module). Every
/// agent's environment is first reset with `seed`, so all agents face the same sequence of
/// start states; agent k's actions come from a stream of its own seed `agent_seeds[k]` mixed
/// with `seed`. Returns the undiscounted returns, per agent.
pub fn evaluate<B: Backend>(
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
pub fn evaluate_each<B: Backend>(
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
pub fn evaluate_until<B: Backend>(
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
pub fn evaluate_each_until<B: Backend>(
    actor: &Actor<B>,
    envs: &[EnvSpec],
    agent_seeds: &[u64],
    episodes: usize,
    seed: u64,
    stop: &dyn Fn() -> bool,
) -> Result<Option<Vec<Vec<f64>>>, EnvError> {
    let p = agent_seeds.len();
    assert_eq!(envs.len(), p, "one environment per agent");
    let Some(first) = envs.first() else {
        return Ok(Some(Vec::new()));
    };
    let d = first.observation_size();
    let n_act = first.num_actions();
    assert!(
        envs.iter()
            .all(|e| e.observation_size() == d && e.num_actions() == n_act),
        "the agents' environments must have the same spaces"
    );
    let device = actor.net.layers[0].weight.device();
    let mut envs: Vec<_> = envs.iter().map(EnvSpec::make).collect();
    let mut rngs: Vec<_> = agent_seeds
        .iter()
        .map(|&s| stream(s ^ seed.rotate_left(32), Stream::Evaluation))
        .collect();
    let mut obs = Vec::with_capacity(p * d);
    for e in envs.iter_mut() {
        obs.extend_from_slice(&e.reset(Some(seed)));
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
            let a = sample_categorical(&probs[i * n_act..(i + 1) * n_act], &mut rngs[k]);
            let step = envs[k].step(a)?;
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
            );
        }
    }
    Ok(Some(returns))
}
