//! Training a population on any [`Env`]: the loop, its per-episode records, cancellation and
//! checkpoints, with nothing printed.
//!
//! ```no_run
//! # use rs_agent::burn::backend::{Autodiff, NdArray};
//! # use rs_agent::{ActorCriticConfig, AgentSpec, EnvSpec, trainer::{Trainer, Outcome}};
//! let env = EnvSpec::paper_cartpole();
//! let agents: Vec<AgentSpec> = (0..4).map(|s| AgentSpec::new(s, -0.01, 7e-4)).collect();
//! let learner = ActorCriticConfig::new().init_for::<Autodiff<NdArray>>(
//!     &agents, &*env.make(), &Default::default());
//! let envs = agents.iter().map(|_| env.make()).collect();
//! let mut trainer = Trainer::new(learner.into(), envs, 100);
//! let stop = trainer.cancel_token(); // hand it to another thread, a signal handler, a UI…
//! let outcome = trainer.run_episodes(|e| {
//!     if e.episode_return > 150.0 { stop.cancel() }
//! })?;
//! if outcome == Outcome::Cancelled {
//!     trainer.save("ckpt".as_ref())?; // continue later with Trainer::resume
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! A cancelled run stops between two steps, so saving it and resuming continues bit for bit:
//! the records of a run cancelled, saved, resumed and finished are those of the run left
//! alone, and so are its final parameters.

use crate::any_learner::Learner;
use crate::checkpoint::{self, CheckpointError, CheckpointFile, FORMAT_VERSION};
use crate::learner::PopulationLearner;
use crate::runner::driver::{AgentProgress, PopulationDriver};
use crate::runner::stopping::AuthorsStopping;
use crate::spec::{AgentError, EpisodeRecord};
use burn::tensor::backend::AutodiffBackend;
use rs_envs::Env;
use std::collections::VecDeque;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Asks a run to stop at its next step; cloned to wherever the request comes from (another
/// thread, a signal handler through [`CancelToken::flag`], the run's own callback).
#[derive(Debug, Clone, Default)]
pub struct CancelToken(Arc<AtomicBool>);

impl CancelToken {
    /// A token not cancelled yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Ask the runs holding this token to stop.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    /// True once [`Self::cancel`] was called (or the flag set).
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }

    /// The flag itself, for APIs that set an `Arc<AtomicBool>` (`signal_hook::flag::register`).
    pub fn flag(&self) -> &Arc<AtomicBool> {
        &self.0
    }
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Every agent spent its episode budget.
    Finished,
    /// The cancellation token fired first; the run can be saved and resumed.
    Cancelled,
}

/// How long a [`Trainer`] trains.
#[derive(burn::config::Config, Debug)]
pub struct TrainerConfig {
    /// Training episodes per agent (default: the paper's 2,000; per-agent budgets with
    /// [`Trainer::with_episode_budgets`]).
    #[config(default = 2000)]
    pub episodes: u64,
}

impl TrainerConfig {
    /// A trainer of `learner`'s agents, agent k in `envs[k]` (reset with its seed now).
    pub fn init<B: AutodiffBackend, L: PopulationLearner<B>>(
        &self,
        learner: L,
        envs: Vec<Box<dyn Env + Send>>,
    ) -> Trainer<B, L> {
        Trainer::new(learner, envs, self.episodes)
    }
}

/// A population learner and one environment per agent, trained together.
pub struct Trainer<B: AutodiffBackend, L: PopulationLearner<B> = Learner<B>> {
    driver: PopulationDriver<B, L>,
    cancel: CancelToken,
}

impl<B: AutodiffBackend, L: PopulationLearner<B>> Trainer<B, L> {
    /// Train `learner`'s agents for `episodes` episodes each, agent k in `envs[k]` (reset with
    /// its seed now).
    pub fn new(learner: L, envs: Vec<Box<dyn Env + Send>>, episodes: u64) -> Self {
        Self::from_driver(PopulationDriver::new(learner, envs, episodes))
    }

    /// A trainer around a driver (fresh or restored).
    pub fn from_driver(driver: PopulationDriver<B, L>) -> Self {
        Trainer {
            driver,
            cancel: CancelToken::new(),
        }
    }

    /// Use `token` (shared with other trainers, or with a signal handler) to cancel.
    pub fn with_cancel_token(mut self, token: CancelToken) -> Self {
        self.cancel = token;
        self
    }

    /// A clone of the token that cancels this run.
    pub fn cancel_token(&self) -> CancelToken {
        self.cancel.clone()
    }

    /// Give each agent its own episode budget (a resumed run may extend its budgets).
    pub fn with_episode_budgets(mut self, budgets: &[u64]) -> Self {
        self.driver.set_episode_budgets(budgets);
        self
    }

    /// Give each agent the published stopping rule it follows, if any (see
    /// [`PopulationDriver::set_stop_rules`]).
    pub fn with_stop_rules(mut self, rules: Vec<Option<AuthorsStopping>>) -> Self {
        self.driver.set_stop_rules(rules);
        self
    }

    /// Per-agent progress: episodes done, steps, streams.
    pub fn progress(&self) -> &[AgentProgress] {
        self.driver.progress()
    }

    /// True once every agent has spent its budget.
    pub fn is_done(&self) -> bool {
        self.driver.is_done()
    }

    /// Episodes completed by the slowest agent still training (every agent's count once all
    /// are done): the count a checkpoint is named after.
    pub fn checkpoint_episodes(&self) -> u64 {
        checkpoint::checkpoint_episodes(self.progress())
    }

    /// Environment steps taken by all agents together.
    pub fn total_steps(&self) -> u64 {
        self.progress().iter().map(|q| q.total_steps).sum()
    }

    /// The learner, up to date.
    pub fn learner(&mut self) -> &L {
        self.driver.learner()
    }

    /// The learner, by value.
    pub fn into_learner(self) -> L {
        self.driver.into_learner()
    }

    /// The driver underneath, for what this type does not offer.
    pub fn driver_mut(&mut self) -> &mut PopulationDriver<B, L> {
        &mut self.driver
    }

    /// One environment step of every agent still training, and its updates; the episodes that
    /// ended in it. (Ignores the cancellation token: [`Self::run`] checks it.)
    pub fn step(&mut self) -> Result<Vec<EpisodeRecord>, AgentError> {
        Ok(self.driver.step()?.0)
    }

    /// Step until every agent is done or the token is cancelled, calling `on_step` after
    /// every step with the trainer (to save it, read its progress, cancel it) and the episodes
    /// that ended in that step (often none). An error of `on_step` ends the run with it.
    pub fn run<E: From<AgentError>>(
        &mut self,
        mut on_step: impl FnMut(&mut Self, &[EpisodeRecord]) -> Result<(), E>,
    ) -> Result<Outcome, E> {
        loop {
            if self.cancel.is_cancelled() {
                return Ok(Outcome::Cancelled);
            }
            if self.is_done() {
                return Ok(Outcome::Finished);
            }
            let finished = self.step()?;
            on_step(self, &finished)?;
        }
    }

    /// [`Self::run`] with a callback for each finished episode.
    pub fn run_episodes(
        &mut self,
        mut on_episode: impl FnMut(&EpisodeRecord),
    ) -> Result<Outcome, AgentError> {
        self.run(|_, finished| {
            finished.iter().for_each(&mut on_episode);
            Ok::<(), AgentError>(())
        })
    }

    /// The finished episodes as an iterator, stepping as it is pulled; it ends when every
    /// agent is done or the token is cancelled (then the trainer can be saved), and yields an
    /// error once if a step fails.
    pub fn episodes(&mut self) -> Episodes<'_, B, L> {
        Episodes {
            trainer: self,
            ready: VecDeque::new(),
            failed: false,
        }
    }
}

/// The iterator of [`Trainer::episodes`].
pub struct Episodes<'a, B: AutodiffBackend, L: PopulationLearner<B>> {
    trainer: &'a mut Trainer<B, L>,
    ready: VecDeque<EpisodeRecord>,
    failed: bool,
}

impl<B: AutodiffBackend, L: PopulationLearner<B>> Iterator for Episodes<'_, B, L> {
    type Item = Result<EpisodeRecord, AgentError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(e) = self.ready.pop_front() {
                return Some(Ok(e));
            }
            if self.failed || self.trainer.cancel.is_cancelled() || self.trainer.is_done() {
                return None;
            }
            match self.trainer.step() {
                Ok(finished) => self.ready.extend(finished),
                Err(e) => {
                    self.failed = true;
                    return Some(Err(e));
                }
            }
        }
    }
}

impl<B: AutodiffBackend> Trainer<B, Learner<B>> {
    /// Save the run into the new directory `dir` (created; an existing non-empty one is
    /// refused): the files are written into a temporary directory beside it, synced, and
    /// renamed into place, so `dir` either holds a complete checkpoint or does not exist.
    /// The environments must be able to save themselves (the built-in ones can).
    pub fn save(&mut self, dir: &Path) -> Result<(), CheckpointError> {
        if std::fs::read_dir(dir).is_ok_and(|mut d| d.next().is_some()) {
            return Err(CheckpointError::Exists {
                path: dir.to_path_buf(),
            });
        }
        let driver = self.snapshot()?;
        let (parent, name) = checkpoint::parent_and_name(dir, "checkpoint");
        let tmp = parent.join(format!(".tmp-{name}.{}", std::process::id()));
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp).map_err(checkpoint::io(&tmp))?;
        }
        std::fs::create_dir_all(&tmp).map_err(checkpoint::io(&tmp))?;
        let learner = checkpoint::write_learner(&tmp, self.driver.learner(), driver)?;
        let file = CheckpointFile {
            format: FORMAT_VERSION,
            learner,
        };
        let state = tmp.join("state.json");
        let bytes = serde_json::to_vec(&file).expect("the state serializes");
        std::fs::write(&state, bytes).map_err(checkpoint::io(&state))?;
        checkpoint::sync_file(&state)?;
        checkpoint::sync_dir(&tmp)?;
        if dir.exists() {
            // empty (checked above): rename cannot replace a directory on every platform
            std::fs::remove_dir(dir).map_err(checkpoint::io(dir))?;
        }
        std::fs::rename(&tmp, dir).map_err(checkpoint::io(dir))?;
        checkpoint::sync_dir(parent)
    }

    /// The driver's state (environments, streams, counters), or why it cannot be saved.
    pub fn snapshot(&self) -> Result<crate::runner::driver::DriverState, CheckpointError> {
        self.driver.snapshot().ok_or_else(|| {
            let agent = self.driver.first_unsaveable().unwrap_or(0);
            CheckpointError::Unsaveable { agent }
        })
    }

    /// Continue a run saved by [`Self::save`] (or by `rs-train`, whose checkpoints are of
    /// the same format) with `learner`: a fresh learner of the saved population's settings
    /// (the same agents and networks), which gets the saved parameters and optimizer state.
    /// Episode budgets are those saved; stopping rules are set again with
    /// [`Self::with_stop_rules`], as on a fresh trainer.
    pub fn resume(
        dir: &Path,
        learner: Learner<B>,
        device: &B::Device,
    ) -> Result<Self, CheckpointError> {
        let file: CheckpointFile = checkpoint::read_state_file(dir)?;
        Self::resume_from(dir, file.format, file.learner, learner, device)
    }

    /// [`Self::resume`] with a state already read (a program that keeps its own
    /// `state.json`, of which a [`crate::checkpoint::LearnerState`] is a part).
    pub fn resume_from(
        dir: &Path,
        format: u32,
        state: checkpoint::LearnerState,
        learner: Learner<B>,
        device: &B::Device,
    ) -> Result<Self, CheckpointError> {
        let learner = checkpoint::read_learner(dir, format, &state, learner, device)?;
        Ok(Self::from_driver(PopulationDriver::from_state(
            learner,
            state.driver,
        )))
    }
}
