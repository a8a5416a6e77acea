//! A population is P independent agents: agent k's actions and parameters are bit-identical
//! to those of agent k trained alone.

use burn::backend::{Autodiff, NdArray};
use rs_agent::{ActorCriticConfig, AgentSpec, EnvSpec, MlpConfig, PopulationDriver};

type B = Autodiff<NdArray<f32>>;

fn config() -> ActorCriticConfig {
    ActorCriticConfig::new()
        .with_actor(MlpConfig::new().with_hidden(vec![16]))
        .with_critic(MlpConfig::new().with_hidden(vec![16]))
}

/// What [`train`] returns: per agent, its actions and final parameters (actor then critic),
/// and how many agents the driver trained at the last step.
type Trained = (Vec<(Vec<usize>, Vec<f32>)>, usize);

/// Train `agents` together for `steps` environment steps.
fn train(
    config: &ActorCriticConfig,
    agents: &[AgentSpec],
    budgets: &[u64],
    steps: usize,
) -> Trained {
    let env = EnvSpec::paper_cartpole();
    let learner = config.init::<B>(agents, 4, 2, false, &Default::default());
    let envs = agents.iter().map(|_| env.make()).collect();
    let mut driver = PopulationDriver::new(learner, envs, 0).unwrap();
    // Per-agent budgets: an agent freezes once it has completed its own episodes.
    driver.set_episode_budgets(budgets);
    let mut actions = vec![Vec::new(); agents.len()];
    let mut in_training = agents.len();
    for _ in 0..steps {
        in_training = driver.agents_in_training();
        let (_, acts) = driver.step().unwrap();
        for (k, a) in acts.into_iter().enumerate() {
            if let Some(a) = a {
                actions[k].push(a);
            }
        }
    }
    let agents = (0..agents.len())
        .map(|k| {
            let mut params = driver.learner().actor.net.agent_parameters(k);
            params.extend(driver.learner().critic.net.agent_parameters(k));
            (actions[k].clone(), params)
        })
        .collect();
    (agents, in_training)
}

fn assert_same(together: &(Vec<usize>, Vec<f32>), alone: &(Vec<usize>, Vec<f32>), k: usize) {
    assert!(together.0.len() >= 100, "agent {k} took too few steps");
    assert_eq!(together.0, alone.0, "agent {k}: actions differ");
    let same_bits = together
        .1
        .iter()
        .zip(&alone.1)
        .all(|(a, b)| a.to_bits() == b.to_bits());
    assert!(same_bits, "agent {k}: parameters differ");
}

#[test]
fn population_agents_match_agents_trained_alone() {
    let betas = [0.001, -0.001, 0.0, 0.01, -0.01, 0.005, 0.1, -0.05];
    let lrs = [7e-4, 1e-3, 3e-4, 5e-4, 1e-4, 7e-4, 1e-3, 3e-4];
    let agents: Vec<AgentSpec> = (0..8)
        .map(|k| AgentSpec::new(100 + k as u64, betas[k], lrs[k]))
        .collect();
    // Agents 1, 2, 4, 5 and 7 spend their budgets early and must stay frozen exactly as they
    // would alone; as they do, the driver trains the other agents as parts of their own,
    // which must not change their bits either.
    let mut budgets = vec![u64::MAX; 8];
    for (k, b) in [(1, 5), (2, 12), (4, 20), (5, 10), (7, 30)] {
        budgets[k] = b;
    }
    let steps = 2_500;
    let (together, in_training) = train(&config(), &agents, &budgets, steps);
    // a split at each freeze (at most seven eighths active: 7 of 8, 6 of 7, 5 of 6, 4 of 5),
    // and once agent 7 froze inside that part, at 3 of 4
    assert_eq!(in_training, 3, "the active agents train alone");
    for (k, agent) in agents.iter().enumerate() {
        let (alone, _) = train(&config(), &[*agent], &budgets[k..=k], steps);
        assert_same(&together[k], &alone[0], k);
    }
    assert!(together[0].0.len() == steps && together[5].0.len() < steps);
    assert!(together[7].0.len() < steps && together[3].0.len() == steps);
}

/// Agents of different variants and reward scales in one population (each set on the agent)
/// match agents trained alone by a learner configured with that variant and scale.
#[test]
fn agents_of_every_variant_match_their_own_learners() {
    use rs_agent::{CriticSpace, SignRule, TerminalValue, Variant};
    let d = Variant::default();
    let setups = [
        (0.001, d, 1.0),
        (-0.001, Variant::authors(), 1.0),
        (
            0.01,
            Variant {
                terminal: TerminalValue::Zero,
                ..d
            },
            1.0,
        ),
        (
            -0.01,
            Variant {
                sign: SignRule::AbsBeta,
                ..d
            },
            1.0,
        ),
        (
            0.005,
            Variant {
                discount_weighting: true,
                ..d
            },
            1.0,
        ),
        (
            0.001,
            Variant {
                critic_space: CriticSpace::Linear,
                ..d
            },
            1.0,
        ),
        (0.0, d, 0.001), // the value-scale control
        (0.0, Variant::authors(), 1.0),
    ];
    let agents: Vec<AgentSpec> = setups
        .iter()
        .enumerate()
        .map(|(k, &(beta, variant, scale))| AgentSpec {
            variant: Some(variant),
            reward_scale: Some(scale),
            ..AgentSpec::new(200 + k as u64, beta, 1e-3)
        })
        .collect();
    // Four agents freeze early, so the other four (of four variants) train as a part.
    let mut budgets = vec![u64::MAX; 8];
    for k in [0, 2, 5, 6] {
        budgets[k] = 8;
    }
    let steps = 1_500;
    let (together, in_training) = train(&config(), &agents, &budgets, steps);
    assert_eq!(in_training, 4, "the active agents train alone");
    for (k, &(beta, variant, scale)) in setups.iter().enumerate() {
        let own = config().with_variant(variant).with_reward_scale(scale);
        let agent = AgentSpec::new(200 + k as u64, beta, 1e-3);
        let (alone, _) = train(&own, &[agent], &budgets[k..=k], steps);
        assert_same(&together[k], &alone[0], k);
    }
}

/// Evaluation is per agent too: a selection of agents, each under its own physics, plays
/// exactly the episodes it plays in its own population.
#[test]
fn evaluation_of_selected_agents_under_their_own_physics() {
    use burn::module::AutodiffModule;
    use rs_agent::runner::evaluation::{evaluate, evaluate_each};
    let agents: Vec<AgentSpec> = (0..3).map(|s| AgentSpec::new(s, 0.001, 1e-3)).collect();
    let learner = config().init::<B>(&agents, 4, 2, false, &Default::default());
    let envs = agents
        .iter()
        .map(|_| EnvSpec::paper_cartpole().make())
        .collect();
    let mut driver = PopulationDriver::new(learner, envs, 0).unwrap();
    driver.set_episode_budgets(&[5, 5, 5]);
    for _ in 0..400 {
        driver.step().unwrap();
    }
    let actor = driver.learner().actor.valid();
    let nominal = EnvSpec::paper_cartpole();
    let mut long = nominal.clone();
    long.set_param("length", 0.8).unwrap();
    let seeds = [0, 1, 2];
    let base = evaluate(&actor, &nominal, &seeds, 20, 7).unwrap();
    let base_long = evaluate(&actor, &long, &seeds, 20, 7).unwrap();
    let picked = evaluate_each(
        &actor.select(&[2, 0, 2]),
        &[nominal.clone(), long.clone(), long],
        &[2, 0, 2],
        20,
        7,
    )
    .unwrap();
    assert_eq!(picked[0], base[2]);
    assert_eq!(picked[1], base_long[0]);
    assert_eq!(picked[2], base_long[2]);
    assert_ne!(
        base[2], base_long[2],
        "the perturbation changes the episodes"
    );
}

/// Evaluation drops the agents that have played all their episodes from the batch (here the
/// four whose episodes are truncated after 3 steps finish first): every agent still plays
/// exactly the episodes it plays alone.
#[test]
fn evaluation_batch_shrinks_without_changing_any_agent() {
    use burn::module::AutodiffModule;
    use rs_agent::runner::evaluation::evaluate_each;
    let agents: Vec<AgentSpec> = (0..8).map(|s| AgentSpec::new(s, 0.001, 1e-3)).collect();
    let learner = config().init::<B>(&agents, 4, 2, false, &Default::default());
    let actor = learner.actor.valid();
    let mut short = EnvSpec::paper_cartpole();
    short.set_param("max_episode_steps", 3.0).unwrap();
    let envs: Vec<EnvSpec> = (0..8)
        .map(|k| {
            if k % 2 == 0 {
                short.clone()
            } else {
                EnvSpec::paper_cartpole()
            }
        })
        .collect();
    let seeds: Vec<u64> = (0..8).collect();
    let together = evaluate_each(&actor, &envs, &seeds, 40, 3).unwrap();
    for k in 0..8 {
        let alone = evaluate_each(&actor.select(&[k]), &envs[k..=k], &[k as u64], 40, 3).unwrap();
        assert_eq!(together[k], alone[0], "agent {k}");
    }
    assert!(together[0].iter().all(|&r| r <= 3.0));
    assert!(together[1].iter().sum::<f64>() > 40.0 * 3.0);
}
