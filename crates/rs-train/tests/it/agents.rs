//! Agents that carry their own variant, reward scale and episodes (as the experiment's
//! merged populations do) train as one run, each for its own episodes.

use rs_agent::{AgentSpec, CriticLoss, EnvSpec, Variant};
use rs_train::run_dir::{Output, train_on};
use rs_train::{Algo, BackendKind, RunConfig};

#[test]
fn agents_carry_their_own_setup() {
    let dir = tempfile::tempdir().unwrap();
    let config = RunConfig {
        exptd_version: "test".into(),
        env: EnvSpec::paper_cartpole(),
        algo: Algo::Ac,
        agents: vec![
            AgentSpec::new(0, 0.001, 1e-3),
            AgentSpec {
                episodes: Some(5),
                variant: Some(Variant::authors()),
                ..AgentSpec::new(1, -0.001, 1e-3)
            },
            AgentSpec {
                reward_scale: Some(0.001),
                ..AgentSpec::new(2, 0.0, 1e-3)
            },
        ],
        hidden: vec![8],
        gamma: 0.99,
        episodes: 3,
        reward_scale: 1.0,
        critic_loss: CriticLoss::Paper,
        variant: Variant::default(),
        baseline: false,
        backend: BackendKind::Ndarray,
        checkpoint_every: 0,
        eval_episodes: 2,
        eval_seed: 1,
        keep_checkpoints: 0,
        keep_every: None,
        terminal_value: 0.0,
        final_test: true,
    };
    config.validate().unwrap();
    assert_eq!(config.budgets(), [3, 5, 3]);
    assert_eq!(config.variant_of(1), Variant::authors());
    assert_eq!(config.reward_scale_of(2), 0.001);
    // config.json keeps the agents' own settings (and only those they have).
    let json = serde_json::to_string(&config).unwrap();
    assert_eq!(json.matches("\"episodes\":").count(), 2, "{json}");
    assert_eq!(serde_json::from_str::<RunConfig>(&json).unwrap(), config);
    let quiet = Output {
        quiet: true,
        ..Output::default()
    };
    train_on(dir.path(), &config, None, quiet).unwrap();
    let metrics = std::fs::read_to_string(dir.path().join("metrics.csv")).unwrap();
    let rows = |k: &str| {
        metrics
            .lines()
            .skip(1)
            .filter(|l| l.split(',').next() == Some(k))
            .count()
    };
    assert_eq!((rows("0"), rows("1"), rows("2")), (3, 5, 3));
    // An agent's own settings are validated like the run's.
    let mut bad = config.clone();
    bad.agents[2].reward_scale = Some(0.0);
    assert!(bad.validate().is_err());
    bad.agents[2].reward_scale = None;
    bad.agents[1].episodes = Some(0);
    assert!(bad.validate().is_err());
}
