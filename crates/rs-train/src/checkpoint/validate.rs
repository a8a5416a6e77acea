//! A checkpoint's `state.json` checked against what its run can be: the format, the config,
//! the learner's state (by rs-agent's one validator), rs-train's payload and the learner's
//! settings.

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
    // the learner's state is rs-agent's to check; the payload's is ours
    s.learner.validate(&rs_agent::checkpoint::Expected {
        format: s.format,
        env: &c.env,
        budgets: &c.budgets(),
        hidden: &c.hidden,
        reinforce: c.algo == Algo::Reinforce,
    })?;
    validate_payload(s)?;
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

/// The payload's own part: `min_episodes` is the agents' least `episodes_done` (the driver
/// itself is rs-agent's to check: [`LearnerState::validate`](rs_agent::checkpoint::LearnerState::validate)).
fn validate_payload(s: &CheckpointState) -> Result<(), String> {
    let min_done = (s.learner.driver.progress.iter())
        .map(|q| q.episodes_done)
        .min();
    if min_done != Some(s.payload.min_episodes) {
        return Err(format!(
            "min_episodes is {}, but the agents' least episodes_done is {}",
            s.payload.min_episodes,
            min_done.unwrap_or(0)
        ));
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
