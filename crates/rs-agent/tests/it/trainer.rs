//! The `Trainer` API: records through a callback and an iterator, a cancellation that fires
//! mid-run, a save, a resume that finishes exactly as a straight run does, and checkpoints
//! that are refused when they are not the population's.

use burn::backend::{Autodiff, NdArray};
use rs_agent::checkpoint::CheckpointError;
use rs_agent::{
    ActorCriticConfig, AgentSpec, EnvSpec, EpisodeRecord, Learner, MlpConfig, Outcome,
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

fn learner(hidden: usize, reinforce: bool) -> Learner<B> {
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

fn trainer(reinforce: bool) -> Trainer<B> {
    let envs = agents()
        .iter()
        .map(|_| EnvSpec::paper_cartpole().make())
        .collect();
    TrainerConfig::new()
        .with_episodes(EPISODES)
        .init(learner(8, reinforce), envs)
}

/// Records as bits (REINFORCE's certainty equivalents are NaN, which `==` never matches).
fn bits(records: &[EpisodeRecord]) -> Vec<[u64; 7]> {
    records
        .iter()
        .map(|e| {
            [
                e.agent as u64,
                e.episode,
                e.episode_return.to_bits(),
                e.length,
                e.mean_certainty_equivalent.to_bits(),
                e.mean_critic_loss.to_bits(),
                e.mean_actor_loss.to_bits(),
            ]
        })
        .collect()
}

/// Every parameter of the actors and critics, as bits.
fn parameters(t: &mut Trainer<B>) -> Vec<u32> {
    let (actor, critic) = t.learner().parts();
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
            Ok::<(), rs_agent::AgentError>(())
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

    let mut resumed = Trainer::resume(&ckpt, learner(8, reinforce), &Default::default()).unwrap();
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
    // another architecture
    let err = Trainer::resume(&ckpt, learner(16, false), &Default::default())
        .err()
        .unwrap();
    assert!(
        matches!(&err, CheckpointError::Invalid { path, .. } if path.ends_with("actor.mpk")),
        "{err}"
    );
    // another algorithm
    let err = Trainer::resume(&ckpt, learner(8, true), &Default::default())
        .err()
        .unwrap();
    assert!(err.to_string().contains("algorithm"), "{err}");
    // another version
    let state = ckpt.join("state.json");
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&state).unwrap()).unwrap();
    json["format"] = 99.into();
    std::fs::write(&state, serde_json::to_vec(&json).unwrap()).unwrap();
    let err = Trainer::resume(&ckpt, learner(8, false), &Default::default())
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
    let err = Trainer::resume(&ckpt, learner(8, false), &Default::default())
        .err()
        .unwrap();
    assert!(
        err.to_string().contains("not a complete network record"),
        "{err}"
    );
}

#[test]
fn a_user_environment_trains_but_cannot_be_saved() {
    let agents = [AgentSpec::new(0, -0.5, 1e-2)];
    let env = crate::common::Bandit::new(0.0);
    let learner: Learner<B> = ActorCriticConfig::new()
        .init_for::<B>(&agents, &env, &Default::default())
        .into();
    let envs: Vec<Box<dyn Env + Send>> = vec![Box::new(crate::common::Bandit::new(0.0))];
    let mut t = Trainer::new(learner, envs, 5);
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
