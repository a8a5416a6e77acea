//! A library checkpoint (one `rs_agent::Trainer::save` wrote, without a run's `config.json`)
//! as a run: the configuration its learner's settings and environment give.

use super::*;

/// The run config of a library checkpoint, for `info` and `eval`: its learner's settings and
/// its environment, which must be a built-in one (a user's own environment is evaluated with
/// `rs_agent::evaluate_policy`).
pub fn library_config(
    settings: &LearnerSettings,
    driver: &DriverState,
) -> Result<RunConfig, String> {
    use rs_envs::{Acrobot, CartPole, EnvSpec};
    let saved = driver
        .envs
        .first()
        .ok_or("the checkpoint holds no environments")?;
    let env = match saved.env.as_str() {
        "cartpole" => EnvSpec::Cartpole(
            saved
                .clone()
                .into_env::<CartPole>("cartpole")
                .map_err(|e| format!("driver.envs[0]: {e}"))?
                .config()
                .clone(),
        ),
        "acrobot" => EnvSpec::Acrobot(
            saved
                .clone()
                .into_env::<Acrobot>("acrobot")
                .map_err(|e| format!("driver.envs[0]: {e}"))?
                .config()
                .clone(),
        ),
        other => {
            return Err(format!(
                "its environment `{other}` is not one of rs-train's (cartpole, acrobot); \
                 evaluate it with rs_agent::evaluate_policy"
            ));
        }
    };
    let mut c = RunConfig::paper(env.kind(), settings.agents.clone());
    c.env = env;
    c.episodes = driver
        .progress
        .iter()
        .map(|q| q.episode_budget)
        .max()
        .unwrap_or(0);
    let same_nets = |a: &rs_agent::MlpConfig, b: &rs_agent::MlpConfig| {
        if a.hidden == b.hidden {
            Ok(a.hidden.clone())
        } else {
            Err("its actor and critic have different hidden layers, which rs-train does not run")
        }
    };
    match &settings.config {
        LearnerConfig::ActorCritic(a) => {
            c.algo = Algo::Ac;
            c.hidden = same_nets(&a.actor, &a.critic)?;
            c.gamma = a.gamma;
            c.reward_scale = a.reward_scale;
            c.critic_loss = a.critic_loss;
            c.variant = a.variant;
            c.terminal_value = a.terminal_value;
        }
        LearnerConfig::Reinforce(r) => {
            c.algo = Algo::Reinforce;
            c.hidden = same_nets(&r.actor, &r.critic)?;
            c.gamma = r.gamma;
            c.reward_scale = r.reward_scale;
            c.baseline = r.baseline;
        }
    }
    c.checkpoint_every = 0;
    Ok(c)
}
