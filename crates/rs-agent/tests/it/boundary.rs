//! The library's boundary: what a user's environment or learner gets wrong is a typed error
//! naming the agent, the environment's output and the cause, never a panic and never a run
//! that "finishes" corrupted; the published stopping rules are part of the learner's settings,
//! applied by `Trainer::new` and restored by `Trainer::load`, on a user's environment too.

use burn::backend::{Autodiff, NdArray};
use rs_agent::prelude::*;
use rs_agent::runner::stopping::AuthorsStopping;
use rs_agent::variant::Variant;
use rs_agent::{AgentError, Evaluation, evaluate_policy};
use rs_envs::{EnvError, Observation, SavedEnv, Step};

type B = Autodiff<NdArray<f32>>;

/// What a [`Faulty`] environment gets wrong, from step `at` of every episode on.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
enum Fault {
    None,
    Observation(f32),
    Reward(f64),
    Length(usize),
    ResetLength(usize),
}

/// Four observations, two actions, one-step episodes of a fixed reward, unless its fault
/// strikes.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
struct Faulty {
    fault: Fault,
    at: u64,
    steps: u64,
    reward: f64,
}

impl Faulty {
    fn new(fault: Fault, at: u64) -> Self {
        Faulty {
            fault,
            at,
            steps: 0,
            reward: 1.0,
        }
    }
    fn obs(&self, len: usize, value: f32) -> Observation {
        let mut v = vec![0.1f32; len];
        v[0] = value;
        Observation::from_slice(&v)
    }
}

impl Env for Faulty {
    fn observation_size(&self) -> usize {
        4
    }
    fn num_actions(&self) -> usize {
        2
    }
    fn reset(&mut self, _seed: Option<u64>) -> Observation {
        match self.fault {
            Fault::ResetLength(n) if self.steps >= self.at => self.obs(n, 0.1),
            _ => self.obs(4, 0.1),
        }
    }
    fn step(&mut self, action: usize) -> Result<Step, EnvError> {
        if action >= 2 {
            return Err(EnvError::InvalidAction {
                action,
                num_actions: 2,
            });
        }
        self.steps += 1;
        let strikes = self.steps > self.at;
        let (observation, reward) = match self.fault {
            Fault::Observation(v) if strikes => (self.obs(4, v), self.reward),
            Fault::Reward(r) if strikes => (self.obs(4, 0.1), r),
            Fault::Length(n) if strikes => (self.obs(n, 0.1), self.reward),
            _ => (self.obs(4, 0.1), self.reward),
        };
        Ok(Step {
            observation,
            reward,
            terminated: true,
            truncated: false,
        })
    }
    fn state(&self) -> Vec<f64> {
        Vec::new()
    }
    fn set_state(&mut self, _state: &[f64]) -> Result<(), EnvError> {
        Ok(())
    }
    fn observation(&self) -> Observation {
        self.obs(4, 0.1)
    }
    fn save(&self) -> Option<SavedEnv> {
        SavedEnv::of("faulty", self).ok()
    }
    fn restore(&mut self, saved: SavedEnv) -> Result<(), EnvError> {
        *self = saved.into_env("faulty")?;
        Ok(())
    }
}

fn config() -> ActorCriticConfig {
    ActorCriticConfig::new()
        .with_actor(MlpConfig::new().with_hidden(vec![8]))
        .with_critic(MlpConfig::new().with_hidden(vec![8]))
}

fn agents(n: u64, beta: f64) -> Vec<AgentSpec> {
    (0..n).map(|s| AgentSpec::new(s, beta, 1e-3)).collect()
}

/// Two agents, agent 1's environment at fault from its step `at`.
fn faulty_trainer(fault: Fault, at: u64, beta: f64) -> Trainer<B, ActorCritic<B>> {
    let agents = agents(2, beta);
    let learner =
        config().init_for::<B>(&agents, &Faulty::new(Fault::None, 0), &Default::default());
    let envs = boxed_envs([Faulty::new(Fault::None, 0), Faulty::new(fault, at)]);
    Trainer::new(learner, envs, 20).unwrap()
}

/// The error of running `trainer` to its end.
fn run_error(mut trainer: Trainer<B, ActorCritic<B>>) -> (AgentError, Trainer<B, ActorCritic<B>>) {
    let err = trainer.run(|_, _| {}).unwrap_err();
    (err, trainer)
}

#[test]
fn a_nan_observation_stops_the_run_before_it_reaches_a_weight() {
    let (err, mut trainer) = run_error(faulty_trainer(Fault::Observation(f32::NAN), 3, 0.0));
    let text = err.to_string();
    assert!(
        matches!(err, AgentError::BadEnvironment { agent: 1, .. }),
        "{err:?}"
    );
    assert!(
        text.contains("observation[0] = NaN at step 0 of episode 3"),
        "{text}"
    );
    // every parameter is still finite: the NaN never reached an update
    for p in trainer.learner().actor.net.params() {
        let v: Vec<f32> = p.val().into_data().iter::<f32>().collect();
        assert!(v.iter().all(|x| x.is_finite()));
    }
    let (err, _) = run_error(faulty_trainer(Fault::Observation(f32::INFINITY), 0, 0.0));
    assert!(err.to_string().contains("observation[0] = inf"), "{err}");
}

#[test]
fn a_reward_that_is_not_finite_is_an_error_for_either_sign_of_beta() {
    for beta in [-0.5, 0.5] {
        for r in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN] {
            let (err, _) = run_error(faulty_trainer(Fault::Reward(r), 2, beta));
            let text = err.to_string();
            assert!(
                text.contains(&format!("the reward {r}")),
                "β {beta}: {text}"
            );
            // the hint is about the environment, not the critic loss
            assert!(!text.contains("relative critic loss"), "{text}");
        }
    }
}

#[test]
fn an_observation_of_another_length_is_an_error_not_a_panic() {
    for n in [3, 5] {
        let (err, _) = run_error(faulty_trainer(Fault::Length(n), 1, 0.0));
        assert!(
            err.to_string().contains(&format!(
                "an observation of {n} values, the learner takes 4"
            )),
            "{err}"
        );
        let (err, _) = run_error(faulty_trainer(Fault::ResetLength(n), 1, 0.0));
        assert!(err.to_string().contains("from reset()"), "{err}");
    }
    // at the first reset, Trainer::new refuses
    let agents = agents(1, 0.0);
    let learner =
        config().init_for::<B>(&agents, &Faulty::new(Fault::None, 0), &Default::default());
    let err = Trainer::new(
        learner,
        boxed_envs([Faulty::new(Fault::ResetLength(2), 0)]),
        5,
    )
    .err()
    .unwrap();
    assert!(err.to_string().contains("from reset(seed = 0)"), "{err}");
}

#[test]
fn a_learner_of_other_spaces_or_no_agents_is_refused_by_trainer_new() {
    let device = Default::default();
    let two = agents(2, 0.0);
    // a learner of 5 actions, or of 12 observations, on 4-action, 4-observation environments
    for (obs, actions, what) in [(4, 5, "4 and 5"), (12, 2, "12 and 2")] {
        let learner = config().init::<B>(&two, obs, actions, false, &device);
        let envs = boxed_envs((0..2).map(|_| Faulty::new(Fault::None, 0)));
        let err = Trainer::new(learner, envs, 5).err().unwrap();
        assert!(
            err.to_string().contains(&format!("the learner {what}")),
            "{err}"
        );
    }
    // one environment too few
    let learner = config().init_for::<B>(&two, &Faulty::new(Fault::None, 0), &device);
    let err = Trainer::new(learner, boxed_envs([Faulty::new(Fault::None, 0)]), 5)
        .err()
        .unwrap();
    assert!(
        err.to_string().contains("1 environments for 2 agents"),
        "{err}"
    );
    // no agents at all
    let learner = config().init_for::<B>(&[], &Faulty::new(Fault::None, 0), &device);
    let err = Trainer::new(learner, Vec::new(), 5).err().unwrap();
    assert!(err.to_string().contains("no agents"), "{err}");
}

#[test]
fn empty_evaluations_are_errors_that_say_what_is_empty() {
    let agents = agents(2, 0.0);
    let learner =
        config().init_for::<B>(&agents, &Faulty::new(Fault::None, 0), &Default::default());
    let trainer = Trainer::new(
        learner,
        boxed_envs((0..2).map(|_| Faulty::new(Fault::None, 0))),
        1,
    )
    .unwrap();
    let policy = trainer.policy();
    let err = evaluate_policy(&policy, Vec::new(), &[], 5, 1).unwrap_err();
    assert!(err.to_string().contains("no agents"), "{err}");
    let envs = boxed_envs((0..2).map(|_| Faulty::new(Fault::None, 0)));
    let err = evaluate_policy(&policy, envs, &[0, 1], 0, 1).unwrap_err();
    assert!(err.to_string().contains("0 episodes"), "{err}");
    assert!(Evaluation::of(Vec::new()).is_err());
    assert!(
        Evaluation::of(vec![vec![1.0], Vec::new()])
            .unwrap_err()
            .to_string()
            .contains("agent 1 has no test returns")
    );
    // and an environment at fault during the test is an error too
    let envs = boxed_envs([
        Faulty::new(Fault::None, 0),
        Faulty::new(Fault::Reward(f64::NAN), 1),
    ]);
    let err = evaluate_policy(&policy, envs, &[0, 1], 5, 1).unwrap_err();
    assert!(
        err.to_string()
            .contains("agent 1's environment returned the reward NaN"),
        "{err}"
    );
}

/// Agents of the published code's variant on a user environment: one-step episodes whose
/// return is always 200, so rule 1 (flat loop means) fires after episode 610.
fn authors_trainer(
    stopping: Option<AuthorsStopping>,
) -> Result<Trainer<B, ActorCritic<B>>, AgentError> {
    let mut agents = agents(2, 0.0);
    agents[0].variant = Some(Variant::authors());
    let learner = config().with_stopping(stopping).init_for::<B>(
        &agents,
        &Faulty::new(Fault::None, 0),
        &Default::default(),
    );
    let envs = boxed_envs((0..2).map(|_| {
        let mut e = Faulty::new(Fault::None, 0);
        e.reward = 200.0;
        e
    }));
    Trainer::new(learner, envs, 700)
}

#[test]
fn the_published_stopping_rules_are_settings_applied_and_restored() {
    // on an environment with no rules of its own, they must be given
    let err = authors_trainer(None).err().unwrap();
    assert!(
        err.to_string().contains("AuthorsStopping::for_returns"),
        "{err}"
    );
    let rules = Some(AuthorsStopping::for_returns(200.0, None));
    assert_eq!(rules, Some(AuthorsStopping::flat()));
    // given, Trainer::new applies them: agent 0 stops, agent 1 (the mathematics) does not
    let mut straight = authors_trainer(rules).unwrap();
    straight.run(|_, _| {}).unwrap();
    let stopped: Vec<bool> = straight.progress().iter().map(|q| q.stop.stopped).collect();
    assert_eq!(stopped, [true, false]);
    // cancelled after 300 episodes, saved, loaded from the checkpoint alone: the rules come
    // back with the settings, and the run finishes bit for bit
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("ckpt");
    let mut first = authors_trainer(rules).unwrap();
    first
        .run(|t, _| {
            if t.episodes_range().0 >= 300 {
                t.cancel_token().cancel();
            }
        })
        .unwrap();
    first.save(&ckpt).unwrap();
    let envs = boxed_envs((0..2).map(|_| Faulty::new(Fault::None, 0)));
    let mut loaded = Trainer::<B>::load(&ckpt, envs, &Default::default()).unwrap();
    loaded.run(|_, _| {}).unwrap();
    let again: Vec<bool> = loaded.progress().iter().map(|q| q.stop.stopped).collect();
    assert_eq!(again, [true, false]);
    let bits = |l: &Actor<B>| -> Vec<u32> {
        l.net
            .params()
            .into_iter()
            .flat_map(|p| p.val().into_data().iter::<f32>().collect::<Vec<_>>())
            .map(f32::to_bits)
            .collect()
    };
    // a plain reference: the parts outlive the statement (with a `Cow` this was E0716)
    let (loaded_actor, _) = loaded.learner().parts();
    assert_eq!(bits(loaded_actor), bits(&straight.learner().actor));
}

#[test]
fn the_history_travels_with_the_checkpoint_and_loads_by_the_obvious_paths() {
    let dir = tempfile::tempdir().unwrap();
    let agents = agents(2, -0.1);
    let make = || {
        let learner =
            config().init_for::<B>(&agents, &Faulty::new(Fault::None, 0), &Default::default());
        Trainer::new(
            learner,
            boxed_envs((0..2).map(|_| Faulty::new(Fault::None, 0))),
            30,
        )
        .unwrap()
        .with_history()
    };
    let mut straight = make();
    straight.run(|_, _| {}).unwrap();
    assert_eq!(straight.history().unwrap().len(), 60);
    // saved mid-run into a store: loaded by the store's directory, by its `latest`, by the
    // directory above it (an rs-train run's layout)
    let mut t = make();
    t.run(|t, _| {
        if t.episodes_range().0 >= 12 {
            t.cancel_token().cancel();
        }
    })
    .unwrap();
    let run = dir.path().join("run");
    let store = CheckpointStore::new(run.join("checkpoints"));
    let saved = t.save_to(&store).unwrap();
    for path in [
        saved.clone(),
        run.join("checkpoints"),
        run.join("checkpoints/latest"),
        run.clone(),
    ] {
        let envs = boxed_envs((0..2).map(|_| Faulty::new(Fault::None, 0)));
        let mut loaded = DefaultTrainer::load(&path, envs, &Default::default())
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(loaded.history().unwrap().len(), 24, "{}", path.display());
        loaded.run(|_, _| {}).unwrap();
        // the whole learning curve, bit for bit the straight run's
        assert_eq!(loaded.history(), straight.history(), "{}", path.display());
    }
    // loaded as the type Trainer::new gave the run, and compared bit for bit
    let envs = boxed_envs((0..2).map(|_| Faulty::new(Fault::None, 0)));
    let mut same: Trainer<B, ActorCritic<B>> =
        Trainer::load(&saved, envs, &Default::default()).unwrap();
    same.run(|_, _| {}).unwrap();
    assert_eq!(same.parameter_bits(), straight.parameter_bits());
    let bits = |h: Option<&[EpisodeRecord]>| {
        h.unwrap()
            .iter()
            .map(EpisodeRecord::bits)
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(same.history()), bits(straight.history()));
    let err = Trainer::<B, rs_agent::Reinforce<B>>::load(
        &saved,
        boxed_envs((0..2).map(|_| Faulty::new(Fault::None, 0))),
        &Default::default(),
    )
    .err()
    .unwrap();
    assert!(err.to_string().contains("not REINFORCE"), "{err}");
    let err = DefaultTrainer::load(
        dir.path(),
        boxed_envs((0..2).map(|_| Faulty::new(Fault::None, 0))),
        &Default::default(),
    )
    .err()
    .unwrap();
    assert!(err.to_string().contains("holds no checkpoint"), "{err}");
}

#[test]
fn eval_config_borrows_the_environments_and_plays_greedy_or_sampled() {
    let agents = agents(2, 0.0);
    let learner =
        config().init_for::<B>(&agents, &Faulty::new(Fault::None, 0), &Default::default());
    let trainer = Trainer::new(
        learner,
        boxed_envs((0..2).map(|_| Faulty::new(Fault::None, 0))),
        1,
    )
    .unwrap();
    let policy = trainer.policy();
    let mut envs = boxed_envs((0..2).map(|_| Faulty::new(Fault::None, 0)));
    let sampled = EvalConfig::new()
        .with_episodes(7)
        .evaluate(&policy, &mut envs, &[0, 1])
        .unwrap();
    let greedy = EvalConfig::new()
        .with_episodes(7)
        .with_deterministic(true)
        .evaluate(&policy, &mut envs, &[0, 1])
        .unwrap();
    assert_eq!((sampled.pooled.n, greedy.pooled.n), (14, 14));
    // the environments are still the caller's: each saves its count of steps taken
    let steps = |e: &(dyn Env + Send)| e.save().unwrap().fields["steps"].as_u64().unwrap();
    assert!(
        envs.iter().all(|e| steps(e.as_ref()) >= 14),
        "each played both tests"
    );
    // the same as evaluate_policy for the sampled test
    let again = evaluate_policy(
        &policy,
        boxed_envs((0..2).map(|_| Faulty::new(Fault::None, 0))),
        &[0, 1],
        7,
        12345,
    )
    .unwrap();
    assert_eq!(again.returns, sampled.returns);
    assert!(check_env(&mut Faulty::new(Fault::None, 0)).unwrap().saves);
    assert!(check_env(&mut Faulty::new(Fault::Observation(f32::NAN), 0)).is_err());
}
