//! A checkpoint's learner state checked against the population it must restore into, before
//! anything is loaded: the driver's agents, environments, observations and counters, the
//! networks' parameter shapes and Adam's state, and the learner's own state. The one validator
//! of [`LearnerState`]; a program that adds a payload of its own checks only that.

use super::LearnerState;
use crate::reinforce::Episode;

/// What a checkpoint's [`LearnerState`] must be to restore into a population.
#[derive(Debug, Clone)]
pub struct Expected<'a> {
    /// The checkpoint's layout version (format 1 keeps Adam's moments in `state.json`).
    pub format: u32,
    /// The environment every agent plays (its name, its observation size; each saved
    /// environment restores into a fresh one of it).
    pub env: &'a rs_envs::EnvSpec,
    /// Each agent's episode budget (one per agent).
    pub budgets: &'a [u64],
    /// Hidden widths of the actor and the critic.
    pub hidden: &'a [usize],
    /// Whether the learner is REINFORCE (its episodes in progress are its own state), not the
    /// TD actor-critic (none).
    pub reinforce: bool,
}

/// The parameter shapes a population network `input → hidden… → output` of `agents` agents
/// has: per layer the weight `[P, in, out]` and the bias `[P, 1, out]`.
pub fn expected_shapes(
    agents: usize,
    input: usize,
    hidden: &[usize],
    output: usize,
) -> Vec<[usize; 3]> {
    let mut widths = vec![input];
    widths.extend_from_slice(hidden);
    widths.push(output);
    widths
        .windows(2)
        .flat_map(|w| [[agents, w[0], w[1]], [agents, 1, w[1]]])
        .collect()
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

impl LearnerState {
    /// Check the state against `want`; `Err` names the field (`driver.progress[3].…`).
    pub fn validate(&self, want: &Expected) -> Result<(), String> {
        self.validate_driver(want)?;
        self.validate_networks(want)?;
        self.validate_own_state(want)
    }

    /// The driver: one entry per agent, environments of the run's kind that restore, finite
    /// observations and returns, episodes within each budget, counters a run can reach.
    fn validate_driver(&self, want: &Expected) -> Result<(), String> {
        let (d, p) = (&self.driver, want.budgets.len());
        let obs = want.env.observation_size();
        let sized = |what: &str, got: usize, n: usize| entries(what, got, n, p);
        sized("driver.progress", d.progress.len(), p)?;
        sized("driver.envs", d.envs.len(), p)?;
        sized("driver.obs", d.obs.len(), p * obs)?;
        let name = want.env.name();
        if let Some(e) = d.envs.iter().find(|e| e.env != name) {
            return Err(format!(
                "driver.envs holds a {} environment in a {name} run",
                e.env
            ));
        }
        for (k, e) in d.envs.iter().enumerate() {
            // restored into a fresh environment of the run's: the same checks as on resume
            want.env
                .make()
                .restore(e.clone())
                .map_err(|why| match why {
                    rs_envs::EnvError::Restore { reason, .. } => {
                        format!("driver.envs[{k}]: {reason}")
                    }
                    other => format!("driver.envs[{k}]: {other}"),
                })?;
        }
        if let Some(k) = d.obs.iter().position(|v| !v.is_finite()) {
            return Err(format!("driver.obs[{k}] is not finite"));
        }
        for (k, (q, budget)) in d.progress.iter().zip(want.budgets).enumerate() {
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
        d.check_counters()
    }

    /// The networks' parameter shapes and Adam's state, against the population's networks.
    fn validate_networks(&self, want: &Expected) -> Result<(), String> {
        let p = want.budgets.len();
        let (obs, actions) = (want.env.observation_size(), want.env.num_actions());
        let actor = expected_shapes(p, obs, want.hidden, actions);
        let critic = expected_shapes(p, obs, want.hidden, 1);
        if self.shapes.0 != actor || self.shapes.1 != critic {
            return Err(format!(
                "parameter shapes {:?} / {:?} are not those of the config's networks {:?} / {:?}",
                self.shapes.0, self.shapes.1, actor, critic
            ));
        }
        for (what, adam, net) in [
            ("actor_adam", &self.actor_adam, &actor),
            ("critic_adam", &self.critic_adam, &critic),
        ] {
            let n: usize = net.iter().map(|d| d[1] * d[2]).sum();
            // format 1: the moments are here; from 2 on they are in optimizer.mpk
            let moments = if want.format == 1 { p * n } else { 0 };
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

    /// The algorithm's own state: none for the TD actor-critic, REINFORCE's episodes in
    /// progress and episode counters, one per agent.
    fn validate_own_state(&self, want: &Expected) -> Result<(), String> {
        let p = want.budgets.len();
        let sized = |what: &str, got: usize, n: usize| entries(what, got, n, p);
        match (&self.learner_state, want.reinforce) {
            (None, false) => Ok(()),
            (Some(v), true) => {
                let (eps, idx): (Vec<Episode>, Vec<u64>) = serde_json::from_value(v.clone())
                    .map_err(|e| format!("REINFORCE's episodes in progress do not parse: {e}"))?;
                sized("reinforce episodes", eps.len(), p)?;
                sized("reinforce counters", idx.len(), p)
            }
            (_, reinforce) => Err(format!(
                "the state is not that of the config's algorithm ({})",
                if reinforce { "Reinforce" } else { "Ac" }
            )),
        }
    }
}
