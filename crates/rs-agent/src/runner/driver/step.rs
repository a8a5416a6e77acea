//! One environment step of the driver's agents: observations gathered, actions drawn from the
//! policy, environments stepped, transitions handed to the learner, finished episodes recorded.

use super::*;

/// The driver's agents as one step sees them, and what the step gathers.
pub(super) struct Agents<'a> {
    pub(super) envs: &'a mut [Box<dyn Env + Send>],
    pub(super) obs: &'a mut [f32],
    pub(super) progress: &'a mut [AgentProgress],
    pub(super) stop_rules: &'a [Option<AuthorsStopping>],
    pub(super) obs_size: usize,
    pub(super) num_actions: usize,
    /// The actions taken, by agent (`None`: the agent did not play).
    pub(super) actions: Vec<Option<usize>>,
    /// The episodes that ended.
    pub(super) finished: Vec<EpisodeRecord>,
}

/// One environment step of some agents (`rows`), row by row; inactive rows keep zeros and s.
pub(super) struct Played {
    pub(super) active: Vec<bool>,
    /// s, `rows × obs_size`.
    pub(super) obs: Vec<f32>,
    /// s' (the episode's last observation when it ended).
    pub(super) next_obs: Vec<f32>,
    pub(super) actions: Vec<usize>,
    /// Rewards as the environment gave them.
    pub(super) rewards: Vec<f64>,
    pub(super) terminated: Vec<bool>,
    pub(super) truncated: Vec<bool>,
    pub(super) done: Vec<bool>,
    /// Each agent's step within its episode before this step.
    pub(super) steps_in_episode: Vec<u64>,
}

impl Agents<'_> {
    /// One environment step and the update of the agents at `rows` with `learner` (a part of
    /// the population or the whole).
    pub(super) fn learn<B: PopulationBackend, L: PopulationLearner<B>>(
        &mut self,
        learner: &mut L,
        rows: &[usize],
    ) -> Result<(), AgentError> {
        let d = self.obs_size;
        let obs_rows = self.observations(rows);
        let obs: Tensor<B, 3> =
            float_tensor(obs_rows.clone(), [rows.len(), 1, d], learner.device());
        // Act: each agent samples from its own π(·|s) with its own stream.
        let (probs, pending) = learner.act(obs.clone());
        let played = self.play(rows, obs_rows, &probs)?;
        // Learn.
        let scales: Vec<f64> = (0..rows.len()).map(|i| learner.reward_scale(i)).collect();
        // scaled where the agent played (a row that did not keeps 0)
        let rewards: Vec<f32> = (0..rows.len())
            .map(|i| match played.active[i] {
                true => (played.rewards[i] * scales[i]) as f32,
                false => 0.0,
            })
            .collect();
        let learning: Vec<bool> = rows.iter().map(|&k| self.progress[k].learning()).collect();
        let transitions = Transitions {
            obs: &played.obs,
            next_obs: &played.next_obs,
            actions: &played.actions,
            rewards: &rewards,
            terminated: &played.terminated,
            done: &played.done,
            step_in_episode: &played.steps_in_episode,
            active: &learning,
            obs_size: d,
        };
        let stats = learner.learn(pending, obs, &transitions)?;
        self.record(rows, &played, &stats, &scales)
    }

    /// One environment step of the agents at `rows`, which only act (with `actor`, the actors
    /// of those agents alone, on the inner backend: no graph is recorded).
    pub(super) fn act<B: PopulationOps>(
        &mut self,
        actor: &Actor<B>,
        rows: &[usize],
    ) -> Result<(), AgentError> {
        let obs_rows = self.observations(rows);
        let probs = actor.action_probs(&obs_rows);
        let played = self.play(rows, obs_rows, &probs)?;
        self.record(
            rows,
            &played,
            &vec![None; rows.len()],
            &vec![1.0; rows.len()],
        )
    }

    /// The current observations of the agents at `rows`, `rows × obs_size`.
    fn observations(&self, rows: &[usize]) -> Vec<f32> {
        let d = self.obs_size;
        rows.iter()
            .flat_map(|&k| self.obs[k * d..(k + 1) * d].iter().copied())
            .collect()
    }

    /// Each active agent at `rows` draws its action from `probs` (its row of π(·|s)) with its
    /// own stream and steps its environment.
    fn play(&mut self, rows: &[usize], obs: Vec<f32>, probs: &[f32]) -> Result<Played, AgentError> {
        let (d, n_act, q) = (self.obs_size, self.num_actions, rows.len());
        let mut played = Played {
            active: rows.iter().map(|&k| self.progress[k].active()).collect(),
            next_obs: obs.clone(),
            obs,
            actions: vec![0; q],
            rewards: vec![0.0; q],
            terminated: vec![false; q],
            truncated: vec![false; q],
            done: vec![false; q],
            steps_in_episode: rows
                .iter()
                .map(|&k| self.progress[k].step_in_episode)
                .collect(),
        };
        for (i, &k) in rows.iter().enumerate() {
            if !played.active[i] {
                continue;
            }
            let prog = &mut self.progress[k];
            let a = sample_categorical(&probs[i * n_act..(i + 1) * n_act], &mut prog.action_rng);
            let step = self.envs[k].step(a)?;
            if let Some(why) = crate::runner::step_fault(&step, d) {
                return Err(AgentError::BadEnvironment {
                    agent: k,
                    what: format!(
                        "returned {why} at step {} of episode {}",
                        prog.step_in_episode, prog.episodes_done
                    ),
                });
            }
            self.actions[k] = Some(a);
            played.actions[i] = a;
            played.rewards[i] = step.reward;
            played.terminated[i] = step.terminated;
            played.truncated[i] = step.truncated;
            played.next_obs[i * d..(i + 1) * d].copy_from_slice(&step.observation);
            played.done[i] = step.terminated || step.truncated;
            prog.episode_return += step.reward;
        }
        Ok(played)
    }

    /// Each active agent at `rows` counts its step and its update's numbers (`stats`, in
    /// rewards scaled by `scales`), ends its episode where it ended (the stopping rule
    /// decides then) and moves on to its next observation.
    fn record(
        &mut self,
        rows: &[usize],
        played: &Played,
        stats: &[Option<UpdateStats>],
        scales: &[f64],
    ) -> Result<(), AgentError> {
        let d = self.obs_size;
        for (i, &k) in rows.iter().enumerate() {
            if !played.active[i] {
                continue;
            }
            let prog = &mut self.progress[k];
            if let Some(s) = stats[i] {
                if !(s.critic_loss.is_finite() && s.actor_loss.is_finite()) {
                    return Err(AgentError::NonFinite {
                        agent: k,
                        episode: prog.episodes_done,
                        step: prog.step_in_episode,
                        critic_loss: s.critic_loss,
                        actor_loss: s.actor_loss,
                    });
                }
                prog.sums[0] += f64::from(s.certainty_equivalent) / scales[i];
                prog.sums[1] += f64::from(s.critic_loss);
                prog.sums[2] += f64::from(s.actor_loss);
                prog.updates += 1;
            }
            prog.step_in_episode += 1;
            prog.total_steps += 1;
            if played.done[i] {
                let n = prog.updates.max(1) as f64;
                self.finished.push(EpisodeRecord {
                    agent: k,
                    episode: prog.episodes_done,
                    episode_return: prog.episode_return,
                    length: prog.step_in_episode,
                    mean_certainty_equivalent: prog.sums[0] / n,
                    mean_critic_loss: prog.sums[1] / n,
                    mean_actor_loss: prog.sums[2] / n,
                    terminated: played.terminated[i],
                    truncated: played.truncated[i],
                });
                if let Some(rule) = self.stop_rules[k] {
                    // sets `stopped`: the agent learns no more from its next step on
                    let _: Option<StopEvent> = prog.stop.after_episode(rule, prog.episode_return);
                }
                prog.episodes_done += 1;
                prog.step_in_episode = 0;
                prog.episode_return = 0.0;
                prog.sums = [0.0; 3];
                prog.updates = 0;
            }
            crate::runner::next_observation(
                self.envs[k].as_mut(),
                &played.next_obs[i * d..(i + 1) * d],
                played.done[i],
                &mut self.obs[k * d..(k + 1) * d],
            )
            .map_err(|what| AgentError::BadEnvironment { agent: k, what })?;
        }
        Ok(())
    }
}
