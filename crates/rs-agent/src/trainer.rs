//! Training a population on any [`Env`]: the loop, its per-episode records, cancellation and
//! checkpoints, with nothing printed.
//!
//! ```no_run
//! use rs_agent::prelude::*;
//! let env = EnvSpec::paper_cartpole();
//! let agents: Vec<AgentSpec> = (0..4).map(|s| AgentSpec::new(s, -0.01, 7e-4)).collect();
//! let learner = ActorCriticConfig::new().init_for::<Autodiff<DefaultBackend>>(
//!     &agents, &*env.make(), &Default::default());
//! let envs = boxed_envs(agents.iter().map(|_| env.make()));
//! let mut trainer = Trainer::new(learner, envs, 100)?;
//! let stop = trainer.cancel_token(); // hand it to another thread, a signal handler, a UI…
//! let outcome = trainer.run_episodes(|e| {
//!     if e.episode_return > 150.0 { stop.cancel() }
//! })?;
//! if outcome == Outcome::Cancelled {
//!     trainer.save("ckpt".as_ref())?; // continue later with Trainer::load
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! A cancelled run stops between two steps, so saving it and resuming continues bit for bit:
//! the records of a run cancelled, saved, resumed and finished are those of the run left
//! alone, and so are its final parameters.

use crate::any_learner::AnyLearner;
use crate::checkpoint::{
    self, CheckpointError, CheckpointFile, CheckpointLearner, CheckpointStore, LearnerState,
    NoPayload, atomic, settings,
};
use crate::learner::PopulationLearner;
use crate::ops::PopulationBackend;
use crate::runner::driver::{AgentProgress, DriverState, PopulationDriver};
use crate::runner::stopping::AuthorsStopping;
use crate::spec::{AgentError, EpisodeRecord};
use rs_envs::Env;
use std::borrow::Cow;
use std::collections::VecDeque;
use std::path::{Path, PathBuf};

pub use rs_settings::CancelToken;

/// What a [`Trainer::run`] callback returns: `()` (it cannot fail; the run's errors are
/// [`AgentError`]s), or `Result<(), E>` for any `E: From<AgentError>`.
pub trait StepControl {
    /// The run's error type.
    type Error: From<AgentError>;
    /// The callback's outcome as a result.
    fn into_result(self) -> Result<(), Self::Error>;
}

impl StepControl for () {
    type Error = AgentError;
    fn into_result(self) -> Result<(), AgentError> {
        Ok(())
    }
}

impl<E: From<AgentError>> StepControl for Result<(), E> {
    type Error = E;
    fn into_result(self) -> Result<(), E> {
        self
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
    /// A trainer of `learner`'s agents, agent k in `envs[k]` (reset with its seed now); see
    /// [`Trainer::new`] for what is refused.
    pub fn init<B: PopulationBackend, L: PopulationLearner<B>>(
        &self,
        learner: L,
        envs: Vec<Box<dyn Env + Send>>,
    ) -> Result<Trainer<B, L>, AgentError> {
        Trainer::new(learner, envs, self.episodes)
    }
}

/// A population learner and one environment per agent, trained together.
pub struct Trainer<B: PopulationBackend, L: PopulationLearner<B> = AnyLearner<B>> {
    driver: PopulationDriver<B, L>,
    cancel: CancelToken,
    history: Option<Vec<EpisodeRecord>>,
}

impl<B: PopulationBackend, L: PopulationLearner<B>> Trainer<B, L> {
    /// Train `learner`'s agents for `episodes` episodes each, agent k in `envs[k]` (reset with
    /// its seed now), each agent stopping by the published rules where its variant asks
    /// ([`PopulationLearner::stop_rules`]). Refused with an [`AgentError`]: a learner with no
    /// agents, not one environment per agent, an environment whose observation size or action
    /// count is not the learner's, a first observation of another length or not finite, rules
    /// asked for that the environment does not give.
    pub fn new(
        learner: L,
        envs: Vec<Box<dyn Env + Send>>,
        episodes: u64,
    ) -> Result<Self, AgentError> {
        let kind = envs.first().and_then(|e| e.kind());
        let mut driver = PopulationDriver::new(learner, envs, episodes)?;
        let rules = driver
            .learner()
            .stop_rules(kind)
            .map_err(AgentError::Mismatch)?;
        driver.set_stop_rules(rules);
        Ok(Self::from_driver(driver))
    }

    /// A trainer around a driver (fresh or restored).
    pub fn from_driver(driver: PopulationDriver<B, L>) -> Self {
        Trainer {
            driver,
            cancel: CancelToken::new(),
            history: None,
        }
    }

    /// Keep every finished episode's record ([`Self::history`]), and save them with the
    /// checkpoints ([`Self::save`], [`Self::save_to`]): a run loaded from one has its whole
    /// learning curve. A loaded run whose checkpoint holds records keeps them on.
    pub fn with_history(mut self) -> Self {
        self.history.get_or_insert_with(Vec::new);
        self
    }

    /// The records of every episode finished so far, in the order they finished, where
    /// [`Self::with_history`] asked for them (`None` otherwise).
    pub fn history(&self) -> Option<&[EpisodeRecord]> {
        self.history.as_deref()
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

    /// The fewest and the most episodes any agent has completed: how far the run is.
    pub fn episodes_range(&self) -> (u64, u64) {
        let done = self.progress().iter().map(|q| q.episodes_done);
        (done.clone().min().unwrap_or(0), done.max().unwrap_or(0))
    }

    /// Environment steps taken by all agents together.
    pub fn total_steps(&self) -> u64 {
        self.progress().iter().map(|q| q.total_steps).sum()
    }

    /// The learner, up to date (a part of the population training alone, late in a run, is
    /// written back first; the next step splits it off again, bit for bit the same).
    pub fn learner(&mut self) -> &L {
        self.driver.learner()
    }

    /// The learner without `&mut self`: borrowed, or (while part of the population trains
    /// alone) a copy with that part written in.
    pub fn learner_view(&self) -> Cow<'_, L>
    where
        L: Clone,
    {
        self.driver.learner_view()
    }

    /// The learner, up to date and mutable.
    pub fn learner_mut(&mut self) -> &mut L {
        self.driver.learner_mut()
    }

    /// The trained policies without autodiff, for [`crate::evaluate_policy`] and
    /// [`crate::Actor::predict`].
    pub fn policy(&self) -> crate::nn::Actor<B::InnerBackend>
    where
        L: Clone,
    {
        use burn::module::AutodiffModule;
        self.learner_view().actor().valid()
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
        let finished = self.driver.step()?.0;
        if let Some(h) = &mut self.history {
            h.extend_from_slice(&finished);
        }
        Ok(finished)
    }

    /// Step until every agent is done or the token is cancelled, calling `on_step` after
    /// every step with the trainer (to save it, read its progress, cancel it) and the episodes
    /// that ended in that step (often none). `on_step` returns `()`, or a `Result` whose
    /// error ends the run with it (any error type that an [`AgentError`] converts into).
    pub fn run<R: StepControl>(
        &mut self,
        mut on_step: impl FnMut(&mut Self, &[EpisodeRecord]) -> R,
    ) -> Result<Outcome, R::Error> {
        loop {
            if self.cancel.is_cancelled() {
                return Ok(Outcome::Cancelled);
            }
            if self.is_done() {
                return Ok(Outcome::Finished);
            }
            let finished = self.step()?;
            on_step(self, &finished).into_result()?;
        }
    }

    /// [`Self::run`] with a callback for each finished episode.
    pub fn run_episodes(
        &mut self,
        mut on_episode: impl FnMut(&EpisodeRecord),
    ) -> Result<Outcome, AgentError> {
        self.run(|_, finished| finished.iter().for_each(&mut on_episode))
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
pub struct Episodes<'a, B: PopulationBackend, L: PopulationLearner<B>> {
    trainer: &'a mut Trainer<B, L>,
    ready: VecDeque<EpisodeRecord>,
    failed: bool,
}

impl<B: PopulationBackend, L: PopulationLearner<B>> Iterator for Episodes<'_, B, L> {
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

impl<B: PopulationBackend, L: CheckpointLearner<B>> Trainer<B, L> {
    /// Save the run into the new directory `dir` (created; an existing non-empty one is
    /// refused): the files are written into a temporary directory beside it, synced, and
    /// renamed into place, so `dir` either holds a complete checkpoint or does not exist.
    /// The environments must be able to save themselves ([`rs_envs::Env::save`]; the
    /// built-in ones can).
    pub fn save(&mut self, dir: &Path) -> Result<(), CheckpointError> {
        if std::fs::read_dir(dir).is_ok_and(|mut d| d.next().is_some()) {
            return Err(CheckpointError::Exists {
                path: dir.to_path_buf(),
            });
        }
        let driver = self.snapshot()?;
        let tmp = atomic::temp_dir_for(dir, &format!(".{}", std::process::id()))?;
        checkpoint::write_checkpoint_with_history(
            &tmp,
            self.driver.learner(),
            driver,
            &NoPayload {},
            &[],
            self.history.as_deref().unwrap_or_default(),
        )?;
        atomic::rename_dir_into_place(&tmp, dir)
    }

    /// Save the run as a new checkpoint of `store` (named after
    /// [`Self::episodes_range`]'s slowest agent still training), switch the store's `latest`
    /// to it and prune by the store's retention; returns its directory.
    pub fn save_to(&mut self, store: &CheckpointStore) -> Result<PathBuf, CheckpointError> {
        self.save_to_with(store, &NoPayload {}, &[])
    }

    /// [`Self::save_to`] with the caller's `payload` (its fields in `state.json`, read back
    /// with [`checkpoint::read_state_file`]) and files of its own (name, contents; name them
    /// in [`CheckpointStore::with_extra_files`]).
    pub fn save_to_with<P: serde::Serialize>(
        &mut self,
        store: &CheckpointStore,
        payload: &P,
        extra_files: &[(&str, Vec<u8>)],
    ) -> Result<PathBuf, CheckpointError> {
        let driver = self.snapshot()?;
        let episodes = checkpoint::checkpoint_episodes(&driver.progress);
        let history = self.history.as_deref().unwrap_or_default();
        let learner = self.driver.learner();
        store.save_with(episodes, |tmp| {
            checkpoint::write_checkpoint_with_history(
                tmp,
                learner,
                driver,
                payload,
                extra_files,
                history,
            )
        })
    }

    /// Every parameter of the actors and then the critics, as bits, agent after agent within
    /// each layer: what two runs are compared by when they should agree bit for bit (a
    /// straight run and one cancelled, saved and loaded).
    pub fn parameter_bits(&mut self) -> Vec<u32> {
        let (actor, critic, _, _) = self.driver.learner().networks();
        actor
            .net
            .params()
            .into_iter()
            .chain(critic.net.params())
            .flat_map(|p| p.val().into_data().iter::<f32>().collect::<Vec<f32>>())
            .map(f32::to_bits)
            .collect()
    }

    /// The driver's state (environments, streams, counters), or why it cannot be saved.
    pub fn snapshot(&self) -> Result<DriverState, CheckpointError> {
        self.driver.snapshot().ok_or_else(|| {
            let agent = self.driver.first_unsaveable().unwrap_or(0);
            CheckpointError::Unsaveable { agent }
        })
    }

    /// Continue a run saved by [`Self::save`] or [`Self::save_to`] (or by `rs-train`, whose
    /// checkpoints are of the same format) with `learner`, a fresh learner of the saved
    /// settings, and `envs`, fresh environments of the run's (each restored to its saved
    /// state; one of another kind or other constants is refused). A learner whose settings
    /// differ from the checkpoint's (β, a rate, γ, the variant, a seed, the architecture) is
    /// refused with [`CheckpointError::Settings`], naming the fields; see
    /// [`Self::resume_changing`]. Episode budgets are those saved; the stopping rules are
    /// those the learner's settings ask for, as on a fresh trainer ([`Self::new`]).
    pub fn resume(
        dir: &Path,
        learner: L,
        envs: Vec<Box<dyn Env + Send>>,
        device: &B::Device,
    ) -> Result<Self, CheckpointError> {
        Self::resume_changing(dir, learner, envs, device, &[])
    }

    /// [`Self::resume`], allowing the settings named in `allowed` to differ (e.g.
    /// `&["lr_actor", "lr_critic"]` to continue with new rates): an entry names a field's
    /// full path (`agents[3].lr_actor`), its path without indices (`agents.lr_actor`) or its
    /// last name (`lr_actor`). The networks and optimizer state are the checkpoint's.
    pub fn resume_changing(
        dir: &Path,
        learner: L,
        envs: Vec<Box<dyn Env + Send>>,
        device: &B::Device,
        allowed: &[&str],
    ) -> Result<Self, CheckpointError> {
        let dir = &checkpoint::find_checkpoint(dir)?;
        let file: CheckpointFile = checkpoint::read_state_file(dir)?;
        if let Some(saved) = &file.settings {
            let fields: Vec<String> = saved
                .differences(&learner.settings())
                .into_iter()
                .filter(|f| !settings::is_allowed(f, allowed))
                .collect();
            if !fields.is_empty() {
                return Err(CheckpointError::Settings {
                    path: dir.join(checkpoint::STATE_FILE),
                    fields,
                });
            }
        }
        Self::resume_from(dir, file.format, file.learner, learner, envs, device)
    }

    /// [`Self::resume`] with a state already read and checked by the caller (a program that
    /// keeps a payload of its own in `state.json`).
    pub fn resume_from(
        dir: &Path,
        format: u32,
        state: LearnerState,
        learner: L,
        mut envs: Vec<Box<dyn Env + Send>>,
        device: &B::Device,
    ) -> Result<Self, CheckpointError> {
        let learner = checkpoint::read_learner(dir, format, &state, learner, device)?;
        let refuse = |reason: String| CheckpointError::Invalid {
            path: dir.join(checkpoint::STATE_FILE),
            reason,
        };
        // the saved environments first: one of another kind is named as such
        checkpoint::restore_envs(dir, &state.driver, &mut envs)?;
        crate::runner::driver::check_spaces(&learner, &envs).map_err(|e| refuse(e.to_string()))?;
        let kind = envs.first().and_then(|e| e.kind());
        let rules = learner.stop_rules(kind).map_err(refuse)?;
        let history = state.history;
        let mut driver = PopulationDriver::from_state(learner, state.driver, envs);
        // the stopping rules the learner's settings ask for, as on a fresh trainer (and the
        // rate factors saved under an earlier reading of them)
        driver.set_stop_rules(rules);
        let mut trainer = Self::from_driver(driver);
        if !history.is_empty() {
            trainer.history = Some(history);
        }
        Ok(trainer)
    }
}

impl<B: PopulationBackend, L: checkpoint::FromSettings<B>> Trainer<B, L> {
    /// Continue a run from its checkpoint `dir` alone (a checkpoint directory, a store or its
    /// `latest`, or an `rs-train` run directory: [`checkpoint::find_checkpoint`]): the learner
    /// is rebuilt from the settings saved in it ([`crate::checkpoint::LearnerSettings::init`]),
    /// stopping rules included, then given the saved parameters and optimizer state; `envs`
    /// are fresh environments of the run's (as for [`Self::resume`]). A checkpoint loads on any
    /// backend `B`: on another than it was trained on, the run continues, but not bit for bit
    /// with the run left on its own (the backends' kernels round differently). Checkpoints of
    /// formats 1 and 2 do not record their settings ([`CheckpointError::NoSettings`]): resume
    /// those with a learner. The learner is the type asked for: `Trainer::<B>::load` (and
    /// [`crate::DefaultTrainer::load`]) give [`AnyLearner`], `Trainer::<B, ActorCritic<B>>::load`
    /// the type [`Self::new`] gave the run ([`checkpoint::FromSettings`]).
    pub fn load(
        dir: &Path,
        envs: Vec<Box<dyn Env + Send>>,
        device: &B::Device,
    ) -> Result<Self, CheckpointError> {
        let dir = &checkpoint::find_checkpoint(dir)?;
        let file: CheckpointFile = checkpoint::read_state_file(dir)?;
        let settings = file.settings.ok_or(CheckpointError::NoSettings {
            path: dir.join(checkpoint::STATE_FILE),
            format: file.format,
        })?;
        let learner =
            L::from_settings(&settings, device).map_err(|reason| CheckpointError::Invalid {
                path: dir.join(checkpoint::STATE_FILE),
                reason,
            })?;
        Self::resume_from(dir, file.format, file.learner, learner, envs, device)
    }
}
