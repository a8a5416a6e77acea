//! Running a population: P environments stepped together, each with its own agent, for
//! training ([`driver`]) and for testing ([`evaluation`]). Both share what follows: the
//! autoreset of an environment whose episode ended, and the smallest batch worth shrinking;
//! the tests shrink their batch to the agents still playing by [`should_shrink`] (training
//! splits its population by a rule of its own, `PopulationDriver::step`).

pub mod driver;
pub mod evaluation;
pub mod stopping;

use rs_envs::Env;

/// The smallest batch worth shrinking.
pub const MIN_SHRINK: usize = 4;

/// Whether a batch of `in_batch` agents of which `active` still play should shrink to those
/// `active` alone: once at most three quarters play (and the batch has at least
/// [`MIN_SHRINK`] agents). A step costs in proportion to its batch, and late in a run most
/// agents have finished while a few slow ones go on; each agent's arithmetic is its own
/// whatever the batch, so shrinking changes no result.
pub fn should_shrink(active: usize, in_batch: usize) -> bool {
    active > 0 && in_batch >= MIN_SHRINK && active * 4 <= in_batch * 3
}

/// Gymnasium's autoreset: the observation agent k acts on next — the first of a new episode
/// (the environment reset without a seed) when its episode ended, else s'. `Err` says what is
/// wrong with the reset's observation ([`observation_fault`]).
pub fn next_observation(
    env: &mut (dyn Env + Send),
    next_obs: &[f32],
    done: bool,
    obs: &mut [f32],
) -> Result<(), String> {
    if done {
        let first = env.reset(None);
        if let Some(why) = observation_fault(&first, obs.len()) {
            return Err(format!("returned {why} from reset()"));
        }
        obs.copy_from_slice(&first);
    } else {
        obs.copy_from_slice(next_obs);
    }
    Ok(())
}

/// What is wrong with an observation a learner of observation length `size` is to see, if
/// anything: another length, or a value that is not finite (`an observation of 5 values, the
/// learner takes 4`, `observation[2] = NaN`).
pub fn observation_fault(obs: &[f32], size: usize) -> Option<String> {
    if obs.len() != size {
        return Some(format!(
            "an observation of {} values, the learner takes {size}",
            obs.len()
        ));
    }
    obs.iter()
        .position(|v| !v.is_finite())
        .map(|i| format!("observation[{i}] = {}", obs[i]))
}

/// What is wrong with a step's output (`obs_size` the learner's), if anything.
pub fn step_fault(step: &rs_envs::Step, obs_size: usize) -> Option<String> {
    if let Some(why) = observation_fault(&step.observation, obs_size) {
        return Some(why);
    }
    (!step.reward.is_finite()).then(|| format!("the reward {}", step.reward))
}
