//! A checkpoint's `state.json` checked against what its run can be: the format, the driver's
//! counters and agents, the networks' shapes and the learner's settings.

use super::*;

pub(super) fn validate_state(s: &CheckpointState, library: bool) -> Result<(), String> {
    if !(1..=FORMAT_VERSION).contains(&s.format) {
        return Err(format!(
            "checkpoint format version {} (this rs-train reads versions 1 to {FORMAT_VERSION})",
            s.format
        ));
    }
    let c = &s.payload.config;
    crate::config::check_version(&c.exptd_version)?;
    c.validate()
        .map_err(|e| format!("its config is invalid: {e}"))?;
    validate_driver(s, c)?;
    validate_networks(s, c)?;
    validate_learner_state(s, c)?;
    if let (Some(saved), false) = (&s.settings, library) {
        let own = run_settings(c);
        let differs = saved.differences(&own);
        if !differs.is_empty() {
            return Err(format!(
                "its learner settings differ from its config in {}",
                differs.join(", ")
            ));
        }
    }
    Ok(())
}

/// `what`, a part of a checkpoint of `p` agents, must hold `want` entries.
fn entries(what: &str, got: usize, want: usize, p: usize) -> Result<(), String> {
    if got == want {
        Ok(())
    } else {
        Err(format!(
            "{what} has {got} entries, the run's {p} agents need {want}"
        ))
    }
}

/// The driver's part of a checkpoint: one entry per agent, environments of the run's kind that
/// restore, finite observations and returns, episodes within each budget.
fn validate_driver(s: &CheckpointState, c: &RunConfig) -> Result<(), String> {
    let min_episodes = s.payload.min_episodes;
    let p = c.agents.len();
    let obs = c.env.observation_size();
    let sized = |what: &str, got: usize, want: usize| entries(what, got, want, p);
    sized("driver.progress", s.learner.driver.progress.len(), p)?;
    sized("driver.envs", s.learner.driver.envs.len(), p)?;
    sized("driver.obs", s.learner.driver.obs.len(), p * obs)?;
    if let Some(e) = s.learner.driver.envs.iter().find(|e| e.env != c.env.name()) {
        return Err(format!(
            "driver.envs holds a {} environment in a {} run",
            e.env,
            c.env.name()
        ));
    }
    for (k, e) in s.learner.driver.envs.iter().enumerate() {
        // restored into a fresh environment of the run's: the same checks as on resume
        c.env.make().restore(e.clone()).map_err(|why| match why {
            rs_envs::EnvError::Restore { reason, .. } => format!("driver.envs[{k}]: {reason}"),
            other => format!("driver.envs[{k}]: {other}"),
        })?;
    }
    if let Some(k) = s.learner.driver.obs.iter().position(|v| !v.is_finite()) {
        return Err(format!("driver.obs[{k}] is not finite"));
    }
    let budgets = c.budgets();
    for (k, (q, budget)) in s.learner.driver.progress.iter().zip(&budgets).enumerate() {
        if q.episodes_done > *budget {
            return Err(format!(
                "driver.progress[{k}].episodes_done is {}, beyond the agent's {budget} episodes",
                q.episodes_done
            ));
        }
        if !q.episode_return.is_finite() {
            return Err(format!("driver.progress[{k}].episode_return is not finite"));
        }
    }
    s.learner.driver.check_counters()?;
    let min_done = s
        .learner
        .driver
        .progress
        .iter()
        .map(|q| q.episodes_done)
        .min();
    if min_done != Some(min_episodes) {
        return Err(format!(
            "min_episodes is {}, but the agents' least episodes_done is {}",
            min_episodes,
            min_done.unwrap_or(0)
        ));
    }
    Ok(())
}

/// The networks' parameter shapes and Adam's state, against the config's networks.
fn validate_networks(s: &CheckpointState, c: &RunConfig) -> Result<(), String> {
    let p = c.agents.len();
    let (obs, actions) = (c.env.observation_size(), c.env.num_actions());
    let actor = expected_shapes(p, obs, &c.hidden, actions);
    let critic = expected_shapes(p, obs, &c.hidden, 1);
    if s.learner.shapes.0 != actor || s.learner.shapes.1 != critic {
        return Err(format!(
            "parameter shapes {:?} / {:?} are not those of the config's networks {:?} / {:?}",
            s.learner.shapes.0, s.learner.shapes.1, actor, critic
        ));
    }
    for (what, adam, net) in [
        ("actor_adam", &s.learner.actor_adam, &actor),
        ("critic_adam", &s.learner.critic_adam, &critic),
    ] {
        let n: usize = net.iter().map(|d| d[1] * d[2]).sum();
        // format 1: the moments are here; from 2 on they are in optimizer.mpk
        let moments = if s.format == 1 { p * n } else { 0 };
        if adam.shapes != *net
            || adam.time.len() != p
            || adam.m.len() != moments
            || adam.v.len() != moments
        {
            return Err(format!("{what} does not match the networks"));
        }
    }
    Ok(())
}

/// The algorithm's own state: none for the TD actor-critic, REINFORCE's episodes in progress.
fn validate_learner_state(s: &CheckpointState, c: &RunConfig) -> Result<(), String> {
    let p = c.agents.len();
    let sized = |what: &str, got: usize, want: usize| entries(what, got, want, p);
    match (&s.learner.learner_state, c.algo) {
        (None, Algo::Ac) => {}
        (Some(v), Algo::Reinforce) => {
            let (eps, idx): (Vec<rs_agent::reinforce::Episode>, Vec<u64>) =
                serde_json::from_value(v.clone())
                    .map_err(|e| format!("REINFORCE's episodes in progress do not parse: {e}"))?;
            sized("reinforce episodes", eps.len(), p)?;
            sized("reinforce counters", idx.len(), p)?;
        }
        (_, algo) => {
            return Err(format!(
                "the state is not that of the config's algorithm ({algo:?})"
            ));
        }
    }
    Ok(())
}

/// The learner settings a run's config gives (what its checkpoints record).
pub(super) fn run_settings(c: &RunConfig) -> LearnerSettings {
    let (observation_size, num_actions) = (c.env.observation_size(), c.env.num_actions());
    let (config, negative_rewards) = match c.algo {
        Algo::Ac => (
            LearnerConfig::ActorCritic(c.actor_critic()),
            rs_agent::variant::rewards_are_negative(c.env.reward_bounds()),
        ),
        Algo::Reinforce => (LearnerConfig::Reinforce(c.reinforce()), false),
    };
    LearnerSettings {
        config,
        agents: c.agents.clone(),
        observation_size,
        num_actions,
        negative_rewards,
    }
}
