//! The `Trainer` API: records through a callback and an iterator, a cancellation that fires
//! mid-run, a save, a resume that finishes exactly as a straight run does, and checkpoints
//! that are refused when they are not the population's.

use burn::backend::{Autodiff, NdArray};
use rs_agent::checkpoint::CheckpointError;
use rs_agent::{
    ActorCriticConfig, AgentSpec, AnyLearner, EnvSpec, EpisodeRecord, MlpConfig, Outcome,
    ReinforceConfig, Trainer, TrainerConfig,
};
use rs_envs::Env;

type B = Autodiff<NdArray>;

const EPISODES: u64 = 12;

fn agents() -> Vec<AgentSpec> {
    vec![
        AgentSpec::new(0, -0.01, 1e-3),
        AgentSpec::new(1, 0.0, 1e-3),
        AgentSpec::new(2, 0.01, 3e-3),
    ]
}

fn learner(hidden: usize, reinforce: bool) -> AnyLearner<B> {
    let env = EnvSpec::paper_cartpole().make();
    let mlp = MlpConfig::new().with_hidden(vec![hidden]);
    if reinforce {
        ReinforceConfig::new()
            .with_actor(mlp.clone())
            .with_critic(mlp)
            .init_for::<B>(&agents(), &*env, &Default::default())
            .into()
    } else {
        ActorCriticConfig::new()
            .with_actor(mlp.clone())
            .with_critic(mlp)
            .init_for::<B>(&agents(), &*env, &Default::default())
            .into()
    }
}

fn envs() -> Vec<Box<dyn Env + Send>> {
    rs_envs::boxed_envs(agents().iter().map(|_| EnvSpec::paper_cartpole().make()))
}

fn trainer(reinforce: bool) -> Trainer<B> {
    let envs = agents()
        .iter()
        .map(|_| EnvSpec::paper_cartpole().make())
        .collect();
    TrainerConfig::new()
        .with_episodes(EPISODES)
        .init(learner(8, reinforce), envs)
        .unwrap()
}

/// Records as bits (REINFORCE's certainty equivalents are NaN, which `==` never matches).
fn bits(records: &[EpisodeRecord]) -> Vec<[u64; 9]> {
    records.iter().map(EpisodeRecord::bits).collect()
}

/// Every parameter of the actors and critics, as bits.
fn parameters(t: &mut Trainer<B>) -> Vec<u32> {
    let (actor, critic) = t.learner_mut().parts();
    actor
        .net
        .params()
        .into_iter()
        .chain(critic.net.params())
        .flat_map(|p| p.val().into_data().into_vec::<f32>().unwrap())
        .map(f32::to_bits)
        .collect()
}

fn straight(reinforce: bool) -> (Vec<EpisodeRecord>, Vec<u32>) {
    let mut t = trainer(reinforce);
    let mut records = Vec::new();
    assert_eq!(
        t.run_episodes(|e| records.push(*e)).unwrap(),
        Outcome::Finished
    );
    (records, parameters(&mut t))
}

/// Cancelled from its own callback after `after` episodes, saved, resumed with a fresh learner,
/// finished: the same records and parameters as the straight run.
fn cancelled_and_resumed(reinforce: bool, after: usize) {
    let (want, want_params) = straight(reinforce);
    assert_eq!(want.len() as u64, 3 * EPISODES);
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("ckpt");
    let mut t = trainer(reinforce);
    let token = t.cancel_token();
    let mut got = Vec::new();
    let mut steps_after_cancel = 0;
    let outcome = t
        .run(|_, finished| {
            if token.is_cancelled() {
                steps_after_cancel += 1;
            }
            got.extend_from_slice(finished);
            if got.len() >= after {
                token.cancel();
            }
        })
        .unwrap();
    assert_eq!(outcome, Outcome::Cancelled);
    assert_eq!(steps_after_cancel, 0, "the run stops at the next step");
    assert!(
        got.len() >= after && got.len() < want.len(),
        "stopped mid-run"
    );
    assert!(!t.is_done());
    t.save(&ckpt).unwrap();
    for f in ["actor.mpk", "critic.mpk", "optimizer.mpk", "state.json"] {
        assert!(ckpt.join(f).is_file(), "{f} saved");
    }
    drop(t);

    let mut resumed =
        Trainer::resume(&ckpt, learner(8, reinforce), envs(), &Default::default()).unwrap();
    assert_eq!(
        resumed.run_episodes(|e| got.push(*e)).unwrap(),
        Outcome::Finished
    );
    assert_eq!(
        bits(&got),
        bits(&want),
        "the records of the straight run, bit for bit"
    );
    assert_eq!(parameters(&mut resumed), want_params, "and its parameters");
}

#[test]
fn a_cancelled_run_resumes_to_the_straight_run() {
    cancelled_and_resumed(false, 7);
}

#[test]
fn a_cancelled_reinforce_run_resumes_to_the_straight_run() {
    // REINFORCE keeps its episodes in progress in the checkpoint.
    cancelled_and_resumed(true, 5);
}

#[test]
fn the_iterator_yields_the_callbacks_records_and_stops_on_cancel() {
    let (want, _) = straight(false);
    let mut t = trainer(false);
    let got: Vec<EpisodeRecord> = t.episodes().map(Result::unwrap).collect();
    assert_eq!(bits(&got), bits(&want));

    let mut t = trainer(false);
    let token = t.cancel_token();
    let mut n = 0;
    for e in t.episodes() {
        e.unwrap();
        n += 1;
        if n == 4 {
            token.cancel(); // from outside the trainer's own callback
        }
    }
    // the episodes of the step in progress are still delivered, then nothing more
    assert!((4..10).contains(&n), "{n} episodes");
}

#[test]
fn checkpoints_that_are_not_the_populations_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("ckpt");
    let mut t = trainer(false);
    for _ in 0..30 {
        t.step().unwrap();
    }
    t.save(&ckpt).unwrap();
    // saving never replaces a checkpoint
    assert!(matches!(t.save(&ckpt), Err(CheckpointError::Exists { .. })));
    // another architecture: refused by the saved settings, and, with the change allowed, by
    // the network file's shapes
    let err = Trainer::resume(&ckpt, learner(16, false), envs(), &Default::default())
        .err()
        .unwrap();
    assert!(
        matches!(&err, CheckpointError::Settings { fields, .. }
            if fields == &["config.actor.hidden", "config.critic.hidden"]),
        "{err}"
    );
    let err = Trainer::resume_changing(
        &ckpt,
        learner(16, false),
        envs(),
        &Default::default(),
        &["hidden"],
    )
    .err()
    .unwrap();
    assert!(
        matches!(&err, CheckpointError::Invalid { path, .. } if path.ends_with("actor.mpk")),
        "{err}"
    );
    // another algorithm
    let err = Trainer::resume(&ckpt, learner(8, true), envs(), &Default::default())
        .err()
        .unwrap();
    assert!(err.to_string().contains("config.algorithm"), "{err}");
    // environments of another kind
    let acrobots = rs_envs::boxed_envs((0..3).map(|_| EnvSpec::paper_acrobot().make()));
    let err = Trainer::resume(&ckpt, learner(8, false), acrobots, &Default::default())
        .err()
        .unwrap();
    assert!(
        matches!(&err, CheckpointError::Env { agent: 0, .. }),
        "{err}"
    );
    assert!(
        err.to_string().contains("a `cartpole` environment"),
        "{err}"
    );
    // another version
    let state = ckpt.join("state.json");
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&state).unwrap()).unwrap();
    json["format"] = 99.into();
    std::fs::write(&state, serde_json::to_vec(&json).unwrap()).unwrap();
    let err = Trainer::resume(&ckpt, learner(8, false), envs(), &Default::default())
        .err()
        .unwrap();
    assert!(
        matches!(err, CheckpointError::Version { found: 99, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("version 99"), "{err}");
    // a truncated network file
    json["format"] = 2.into();
    std::fs::write(&state, serde_json::to_vec(&json).unwrap()).unwrap();
    let actor = ckpt.join("actor.mpk");
    let bytes = std::fs::read(&actor).unwrap();
    std::fs::write(&actor, &bytes[..bytes.len() - 7]).unwrap();
    let err = Trainer::resume(&ckpt, learner(8, false), envs(), &Default::default())
        .err()
        .unwrap();
    assert!(
        err.to_string().contains("not a complete network record"),
        "{err}"
    );
}

/// The learner's settings are in the checkpoint: a learner rebuilt with β flipped, the rate
/// ×10 or γ = 0.5 is refused, naming the field; a change the caller asks for is allowed;
/// `Trainer::load` needs no learner at all and finishes as the straight run.
#[test]
fn the_checkpoint_knows_its_learner() {
    let (want, want_params) = straight(false);
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("ckpt");
    let mut t = trainer(false);
    for _ in 0..40 {
        t.step().unwrap();
    }
    let mut got = straight_prefix(40);
    t.save(&ckpt).unwrap();
    let saved = rs_agent::checkpoint::saved_settings(&ckpt)
        .unwrap()
        .unwrap();
    assert_eq!(saved.agents, agents());
    let rebuilt = |f: &dyn Fn(&mut Vec<AgentSpec>, &mut ActorCriticConfig)| -> AnyLearner<B> {
        let mut a = agents();
        let mlp = MlpConfig::new().with_hidden(vec![8]);
        let mut c = ActorCriticConfig::new()
            .with_actor(mlp.clone())
            .with_critic(mlp);
        f(&mut a, &mut c);
        c.init_for::<B>(&a, &*EnvSpec::paper_cartpole().make(), &Default::default())
            .into()
    };
    for (change, field) in [
        (
            &(|a: &mut Vec<AgentSpec>, _: &mut ActorCriticConfig| a[0].beta = -a[0].beta)
                as &dyn Fn(&mut Vec<AgentSpec>, &mut ActorCriticConfig),
            "agents[0].beta",
        ),
        (
            &|a: &mut Vec<AgentSpec>, _: &mut ActorCriticConfig| a[2].lr_actor *= 10.0,
            "agents[2].lr_actor",
        ),
        (
            &|_: &mut Vec<AgentSpec>, c: &mut ActorCriticConfig| c.gamma = 0.5,
            "config.gamma",
        ),
    ] {
        let err = Trainer::resume(&ckpt, rebuilt(change), envs(), &Default::default())
            .err()
            .unwrap();
        assert!(
            matches!(&err, CheckpointError::Settings { fields, .. } if fields == &[field]),
            "{field}: {err}"
        );
        assert!(err.to_string().contains(field), "{err}");
    }
    // a new rate, asked for
    let faster = rebuilt(&|a, _| a[2].lr_actor *= 10.0);
    assert!(
        Trainer::resume_changing(&ckpt, faster, envs(), &Default::default(), &["lr_actor"]).is_ok()
    );
    // from the file alone: the straight run's records and parameters
    let mut loaded = Trainer::<B>::load(&ckpt, envs(), &Default::default()).unwrap();
    loaded.run_episodes(|e| got.push(*e)).unwrap();
    assert_eq!(bits(&got), bits(&want));
    assert_eq!(parameters(&mut loaded), want_params);
    // a checkpoint of format 2 records no settings: load says so, resume still works
    let state = ckpt.join("state.json");
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&state).unwrap()).unwrap();
    json.as_object_mut().unwrap().remove("settings");
    json["format"] = 2.into();
    std::fs::write(&state, serde_json::to_vec(&json).unwrap()).unwrap();
    let err = Trainer::<B>::load(&ckpt, envs(), &Default::default())
        .err()
        .unwrap();
    assert!(
        matches!(err, CheckpointError::NoSettings { format: 2, .. }),
        "{err}"
    );
    assert!(Trainer::resume(&ckpt, learner(8, false), envs(), &Default::default()).is_ok());
}

/// The records of the first `steps` steps of the straight run.
fn straight_prefix(steps: usize) -> Vec<EpisodeRecord> {
    let mut t = trainer(false);
    let mut out = Vec::new();
    for _ in 0..steps {
        out.extend(t.step().unwrap());
    }
    out
}

/// A store keeps the newest checkpoints by its retention, `latest` names the newest, and a
/// run loaded from it continues.
#[test]
fn a_store_keeps_its_newest_checkpoints() {
    let dir = tempfile::tempdir().unwrap();
    let store = rs_agent::CheckpointStore::new(dir.path().join("ckpts"))
        .with_retention(rs_agent::Retention::keep_last(2));
    let mut t = trainer(false);
    let mut saved = Vec::new();
    for _ in 0..4 {
        for _ in 0..15 {
            t.step().unwrap();
        }
        saved.push(t.save_to(&store).unwrap());
    }
    assert_eq!(store.checkpoints(), saved[2..].to_vec());
    assert_eq!(store.latest(), Some(saved[3].clone()));
    let (least, most) = t.episodes_range();
    assert!(least <= most && most > 0);
    assert!(saved[3].ends_with(format!("ep-{:06}", t.checkpoint_episodes())));
    let mut loaded = Trainer::<B>::load(&saved[3], envs(), &Default::default()).unwrap();
    assert_eq!(loaded.episodes_range(), (least, most));
    assert_eq!(loaded.run_episodes(|_| {}).unwrap(), Outcome::Finished);
}

#[test]
fn a_user_environment_trains_but_cannot_be_saved() {
    let agents = [AgentSpec::new(0, -0.5, 1e-2)];
    let env = crate::common::Bandit::new(0.0);
    let learner: AnyLearner<B> = ActorCriticConfig::new()
        .init_for::<B>(&agents, &env, &Default::default())
        .into();
    let envs: Vec<Box<dyn Env + Send>> = vec![Box::new(crate::common::Bandit::new(0.0))];
    let mut t = Trainer::new(learner, envs, 5).unwrap();
    let mut n = 0;
    assert_eq!(t.run_episodes(|_| n += 1).unwrap(), Outcome::Finished);
    assert_eq!(n, 5);
    let dir = tempfile::tempdir().unwrap();
    let err = t.save(&dir.path().join("ckpt")).err().unwrap();
    assert!(
        matches!(err, CheckpointError::Unsaveable { agent: 0 }),
        "{err}"
    );
    assert!(!dir.path().join("ckpt").exists(), "nothing half-written");
}

/// A user's environment that saves itself: ten cells, four actions (left, right, a jump of
/// two that falls into a hazard with probability 0.3, stay), −1 a step, +10 at the last cell,
/// −10 in the hazard, truncated after 30 steps.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
struct Hazard {
    cell: usize,
    steps: u32,
    rng: Option<rs_envs::NumpyRng>,
}

impl Hazard {
    fn new() -> Self {
        Hazard {
            cell: 0,
            steps: 0,
            rng: None,
        }
    }
}

impl Env for Hazard {
    fn observation_size(&self) -> usize {
        10
    }
    fn num_actions(&self) -> usize {
        4
    }
    fn reset(&mut self, seed: Option<u64>) -> rs_envs::Observation {
        if let Some(s) = seed {
            self.rng = Some(rs_envs::NumpyRng::from_seed(s));
        }
        let rng = self
            .rng
            .get_or_insert_with(|| rs_envs::NumpyRng::from_seed(0));
        self.cell = (rng.next_double() * 3.0) as usize;
        self.steps = 0;
        self.observation()
    }
    fn step(&mut self, action: usize) -> Result<rs_envs::Step, rs_envs::EnvError> {
        let rng = self.rng.as_mut().ok_or(rs_envs::EnvError::ResetNeeded)?;
        let (mut reward, mut terminated) = (-1.0, false);
        match action {
            0 => self.cell = self.cell.saturating_sub(1),
            1 => self.cell = (self.cell + 1).min(9),
            2 if rng.next_double() < 0.3 => (reward, terminated) = (-10.0, true),
            2 => self.cell = (self.cell + 2).min(9),
            3 => {}
            _ => {
                return Err(rs_envs::EnvError::InvalidAction {
                    action,
                    num_actions: 4,
                });
            }
        }
        if self.cell == 9 && !terminated {
            (reward, terminated) = (10.0, true);
        }
        self.steps += 1;
        Ok(rs_envs::Step {
            observation: self.observation(),
            reward,
            terminated,
            truncated: self.steps >= 30,
        })
    }
    fn state(&self) -> Vec<f64> {
        vec![self.cell as f64]
    }
    fn set_state(&mut self, state: &[f64]) -> Result<(), rs_envs::EnvError> {
        self.cell = state.first().map_or(0, |&c| c as usize).min(9);
        Ok(())
    }
    fn observation(&self) -> rs_envs::Observation {
        let mut o = [0.0; 10];
        o[self.cell] = 1.0;
        rs_envs::Observation::from_slice(&o)
    }
    fn save(&self) -> Option<rs_envs::SavedEnv> {
        rs_envs::SavedEnv::of("hazard", self).ok()
    }
    fn restore(&mut self, saved: rs_envs::SavedEnv) -> Result<(), rs_envs::EnvError> {
        *self = saved.into_env("hazard")?;
        Ok(())
    }
}

/// Trained on the user's environment, cancelled, saved, loaded from the file alone in fresh
/// environments: the records and parameters of the straight run; then evaluated and asked
/// for actions.
#[test]
fn a_user_environment_saves_itself_and_is_evaluated() {
    let agents: Vec<AgentSpec> = (0..4).map(|s| AgentSpec::new(s, -0.05, 5e-3)).collect();
    let make = || {
        let learner: AnyLearner<B> = ActorCriticConfig::new()
            .with_actor(MlpConfig::new().with_hidden(vec![16]))
            .with_critic(MlpConfig::new().with_hidden(vec![16]))
            .init_for::<B>(&agents, &Hazard::new(), &Default::default())
            .into();
        Trainer::new(
            learner,
            rs_envs::boxed_envs((0..4).map(|_| Hazard::new())),
            30,
        )
        .unwrap()
    };
    let mut straight_run = make();
    let mut want = Vec::new();
    straight_run.run_episodes(|e| want.push(*e)).unwrap();
    assert!(want.iter().any(|e| e.terminated) && want.iter().any(|e| e.truncated));

    let mut t = make();
    let token = t.cancel_token();
    let mut got = Vec::new();
    t.run(|_, finished| {
        got.extend_from_slice(finished);
        if got.len() >= 50 {
            token.cancel();
        }
    })
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("ckpt");
    t.save(&ckpt).unwrap();
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ckpt.join("state.json")).unwrap()).unwrap();
    assert_eq!(saved["driver"]["envs"][0]["env"], "hazard");
    drop(t);
    let mut loaded = Trainer::<B>::load(
        &ckpt,
        rs_envs::boxed_envs((0..4).map(|_| Hazard::new())),
        &Default::default(),
    )
    .unwrap();
    loaded.run_episodes(|e| got.push(*e)).unwrap();
    assert_eq!(bits(&got), bits(&want));
    assert_eq!(parameters(&mut loaded), parameters(&mut straight_run));
    // restoring into an environment of another kind is refused
    let err = Trainer::<B>::load(
        &ckpt,
        envs().into_iter().chain(envs()).take(4).collect(),
        &Default::default(),
    )
    .err()
    .unwrap();
    assert!(
        err.to_string()
            .contains("a `hazard` environment, not `cartpole`"),
        "{err}"
    );

    // evaluation: the same returns as the loop written by hand would give, per agent
    let policy = loaded.policy();
    let eval = rs_agent::evaluate_policy(
        &policy,
        rs_envs::boxed_envs((0..4).map(|_| Hazard::new())),
        &[0, 1, 2, 3],
        20,
        99,
    )
    .unwrap();
    assert_eq!(eval.returns.len(), 4);
    for (r, s) in eval.returns.iter().zip(&eval.per_agent) {
        assert_eq!(r.len(), 20);
        assert_eq!(*s, rs_agent::stats::summarize(r));
        assert!(r.iter().all(|&x| (-40.0..=10.0).contains(&x)), "{r:?}");
    }
    assert_eq!(eval.pooled.n, 80);
    let again = rs_agent::evaluate_policy(
        &policy,
        rs_envs::boxed_envs((0..4).map(|_| Hazard::new())),
        &[0, 1, 2, 3],
        20,
        99,
    )
    .unwrap();
    assert_eq!(again, eval, "the same seed gives the same returns");
    // predict: greedy is the most probable action; sampled draws from each agent's stream
    let mut obs = Vec::new();
    for cell in [0, 3, 8, 5] {
        let mut h = Hazard::new();
        h.reset(Some(1));
        h.set_state(&[cell as f64]).unwrap();
        obs.extend_from_slice(&h.observation());
    }
    let probs = policy.action_probs(&obs);
    let greedy = policy.predict(&obs, rs_agent::nn::Prediction::Greedy);
    for (k, &a) in greedy.iter().enumerate() {
        let row = &probs[k * 4..(k + 1) * 4];
        assert!(row.iter().all(|&p| p <= row[a]), "{row:?} {a}");
    }
    let mut rngs: Vec<_> = (0..4).map(rs_envs::NumpyRng::from_seed).collect();
    let sampled = policy.predict(&obs, rs_agent::nn::Prediction::Sampled(&mut rngs));
    let mut rngs: Vec<_> = (0..4).map(rs_envs::NumpyRng::from_seed).collect();
    assert_eq!(
        policy.predict(&obs, rs_agent::nn::Prediction::Sampled(&mut rngs)),
        sampled
    );
    assert!(sampled.iter().all(|&a| a < 4));
}
