//! A population's policy whatever backend it lives on, for a host of rs-train's commands (the
//! Python package): loaded from a checkpoint or trained on environments the host supplies,
//! behind [`Acts`]. The backend is picked by name ([`BackendKind`]) here, so that a host links
//! this crate's build of the learners instead of compiling its own.

use crate::checkpoint::{self, Checked};
use crate::config::{RunConfig, RunLearners};
use burn::module::AutodiffModule;
use rs_agent::nn::Prediction;
use rs_agent::runner::evaluation;
use rs_agent::{
    Actor, AgentError, EpisodeRecord, PopulationLearner, PopulationOps, RunOn, Trainer, WithBackend,
};
use rs_envs::{Env, EnvError, NumpyRng};

/// What a population's policy does, whatever backend its actor lives on.
pub trait Acts {
    /// Each agent's action for its own observation (`obs`: agent k's at `k·d..(k+1)·d`): the
    /// most probable one, or drawn with agent k's generator `rngs[k]`.
    fn act(&self, obs: &[f32], rngs: Option<&mut [NumpyRng]>) -> Vec<usize>;

    /// The test returns of each agent in its own environment, `episodes` each from the test
    /// seed `seed` (`None`: stopped by the process's stop request, [`crate::signals`]).
    fn test(
        &self,
        envs: Vec<Box<dyn Env + Send>>,
        agent_seeds: &[u64],
        episodes: usize,
        seed: u64,
    ) -> Result<Option<Vec<Vec<f64>>>, EnvError>;
}

impl<B: PopulationOps> Acts for Actor<B> {
    fn act(&self, obs: &[f32], rngs: Option<&mut [NumpyRng]>) -> Vec<usize> {
        match rngs {
            Some(r) => self.predict(obs, Prediction::Sampled(r)),
            None => self.predict(obs, Prediction::Greedy),
        }
    }

    fn test(
        &self,
        envs: Vec<Box<dyn Env + Send>>,
        agent_seeds: &[u64],
        episodes: usize,
        seed: u64,
    ) -> Result<Option<Vec<Vec<f64>>>, EnvError> {
        let stop = || crate::signals::token().is_cancelled();
        evaluation::evaluate_envs_until(self, envs, agent_seeds, episodes, seed, &stop)
    }
}

/// A policy that can move to another thread.
pub type BoxedPolicy = Box<dyn Acts + Send>;

/// The actor of a checked checkpoint, on its run's backend.
pub fn load(checked: &Checked) -> anyhow::Result<BoxedPolicy> {
    checked.run.backend.run(Load { checked })
}

/// [`load`] on the backend a name picks.
struct Load<'a> {
    checked: &'a Checked,
}

impl WithBackend for Load<'_> {
    type Output = anyhow::Result<BoxedPolicy>;

    fn run<B: PopulationOps>(self) -> Self::Output {
        let device = B::Device::default();
        let Checked { ckpt, state, .. } = self.checked;
        Ok(Box::new(checkpoint::load_actor::<B>(ckpt, state, &device)?))
    }
}

/// Train `config`'s learners on `envs` (one per agent, observations of `spaces.0` values,
/// `spaces.1` actions) on its backend, `config.episodes` each, until the process's stop
/// request ([`crate::signals::token`]); `on_episode` sees every finished episode. Returns the
/// trained policy (where stopped, as far as it got).
pub fn train(
    config: &RunConfig,
    envs: Vec<Box<dyn Env + Send>>,
    spaces: (usize, usize),
    on_episode: &mut dyn FnMut(&EpisodeRecord),
) -> Result<BoxedPolicy, AgentError> {
    config.backend.run(Train {
        config,
        envs,
        spaces,
        on_episode,
    })
}

/// [`train`] on the backend a name picks, with autodiff.
struct Train<'a> {
    config: &'a RunConfig,
    envs: Vec<Box<dyn Env + Send>>,
    spaces: (usize, usize),
    on_episode: &'a mut dyn FnMut(&EpisodeRecord),
}

impl WithBackend for Train<'_> {
    type Output = Result<BoxedPolicy, AgentError>;

    fn run<B: PopulationOps>(self) -> Self::Output {
        let device = Default::default();
        let (d, a) = self.spaces;
        let learner = (self.config).learner_for::<burn::backend::Autodiff<B>>(d, a, false, &device);
        let mut trainer = Trainer::new(learner, self.envs, self.config.episodes)?
            .with_cancel_token(crate::signals::token());
        for e in trainer.episodes() {
            (self.on_episode)(&e?);
        }
        // A run stopped by the stop request ends here early.
        Ok(Box::new(trainer.into_learner().actor().valid()))
    }
}
