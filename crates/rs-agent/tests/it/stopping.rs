//! The published stopping rules inside the driver: a stopped agent keeps playing but no longer
//! learns, a rate cut reaches the optimizers (and survives a checkpoint), and agents without a
//! rule are untouched.

use burn::backend::{Autodiff, NdArray};
use rs_agent::runner::stopping::AuthorsStopping;
use rs_agent::{
    ActorCritic, ActorCriticConfig, AgentSpec, EnvSpec, MlpConfig, PopulationBackend,
    PopulationDriver,
};
use rs_envs::{Env, EnvError, Observation, Step};

type B = Autodiff<NdArray<f32>>;

/// One-step episodes with a fixed reward: every ten-episode mean is that reward.
struct OneStep {
    reward: f64,
    obs: [f32; 4],
}

impl Env for OneStep {
    fn observation_size(&self) -> usize {
        4
    }
    fn num_actions(&self) -> usize {
        2
    }
    fn reset(&mut self, _seed: Option<u64>) -> Observation {
        Observation::from_slice(&self.obs)
    }
    fn step(&mut self, _action: usize) -> Result<Step, EnvError> {
        Ok(Step {
            observation: Observation::from_slice(&self.obs),
            reward: self.reward,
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
        Observation::from_slice(&self.obs)
    }
}

fn learner(agents: &[AgentSpec]) -> ActorCritic<B> {
    learner_on::<B>(agents)
}

fn learner_on<AB: PopulationBackend>(agents: &[AgentSpec]) -> ActorCritic<AB> {
    ActorCriticConfig::new()
        .with_actor(MlpConfig::new().with_hidden(vec![8]))
        .with_critic(MlpConfig::new().with_hidden(vec![8]))
        .init::<AB>(agents, 4, 2, false, &Default::default())
}

/// Agent k's actor and critic parameters, flattened.
fn params<AB: PopulationBackend>(l: &ActorCritic<AB>, k: usize) -> Vec<f32> {
    let mut out = Vec::new();
    for p in l
        .actor
        .net
        .params()
        .into_iter()
        .chain(l.critic.net.params())
    {
        let [_, a, b] = p.dims();
        let v: Vec<f32> = p.val().into_data().iter::<f32>().collect();
        out.extend_from_slice(&v[k * a * b..(k + 1) * a * b]);
    }
    out
}

#[test]
fn flat_rule_stops_learning_after_episode_610_and_the_agent_keeps_playing() {
    let agents: Vec<AgentSpec> = (0..2).map(|s| AgentSpec::new(s, 0.0, 1e-3)).collect();
    let envs: Vec<Box<dyn Env + Send>> = (0..2)
        .map(|_| {
            Box::new(OneStep {
                reward: 200.0,
                obs: [0.1, -0.2, 0.3, 0.0],
            }) as Box<dyn Env + Send>
        })
        .collect();
    let mut driver = PopulationDriver::new(learner(&agents), envs, 700).unwrap();
    driver.set_stop_rules(vec![Some(AuthorsStopping::flat()), None]);
    let mut snapshots = Vec::new();
    for step in 0..700 {
        let (finished, actions) = driver.step().unwrap();
        assert!(
            actions.iter().all(Option::is_some),
            "both agents play every step"
        );
        for e in &finished {
            // Agent 0's episodes after the one where the rule fired (0-based 609) have no
            // updates, so their mean losses are zero.
            let no_update = e.mean_critic_loss == 0.0 && e.mean_actor_loss == 0.0;
            assert_eq!(no_update, e.agent == 0 && e.episode >= 610, "{e:?}");
        }
        if [600, 610, 699].contains(&step) {
            let l = driver.learner();
            snapshots.push((params(l, 0), params(l, 1)));
        }
    }
    assert_ne!(
        snapshots[0].0, snapshots[1].0,
        "agent 0 learned until episode 610"
    );
    assert_eq!(snapshots[1].0, snapshots[2].0, "agent 0 froze after it");
    assert_ne!(
        snapshots[1].1, snapshots[2].1,
        "agent 1 (no rule) kept learning"
    );
    assert!(driver.progress()[0].stop.stopped && !driver.progress()[1].stop.stopped);
    assert_eq!(driver.progress()[0].episodes_done, 700);
}

#[test]
fn goal_rule_stops_learning_once_ten_loops_past_the_twentieth_are_at_the_goal() {
    let agents = vec![AgentSpec::new(0, 0.0, 1e-3), AgentSpec::new(1, 0.0, 5e-4)];
    let goal = AuthorsStopping::flat_or_goal(-100.0);
    let envs: Vec<Box<dyn Env + Send>> = (0..2)
        .map(|_| {
            Box::new(OneStep {
                reward: -50.0,
                obs: [0.0; 4],
            }) as Box<dyn Env + Send>
        })
        .collect();
    let mut driver = PopulationDriver::new(learner(&agents), envs, 300).unwrap();
    driver.set_stop_rules(vec![Some(goal), None]);
    let mut snapshots = Vec::new();
    for step in 0..300 {
        let (finished, _) = driver.step().unwrap();
        for e in &finished {
            // every loop at −50 ≥ −100: the rule fires after loop 21 (0-based episode 209)
            let no_update = e.mean_critic_loss == 0.0 && e.mean_actor_loss == 0.0;
            assert_eq!(no_update, e.agent == 0 && e.episode >= 210, "{e:?}");
        }
        if [200, 210, 299].contains(&step) {
            let l = driver.learner();
            snapshots.push((params(l, 0), params(l, 1)));
        }
    }
    assert_ne!(
        snapshots[0].0, snapshots[1].0,
        "agent 0 learned until episode 210"
    );
    assert_eq!(snapshots[1].0, snapshots[2].0, "agent 0 froze after it");
    assert_ne!(
        snapshots[1].1, snapshots[2].1,
        "agent 1 (no rule) kept learning"
    );
    // no rate cut: the rates are the agents' own
    let l = driver.learner();
    assert_eq!(l.actor_opt.learning_rates(), &[1e-3, 5e-4]);
    assert!(driver.progress()[0].stop.stopped && !driver.progress()[1].stop.stopped);

    // A checkpoint of the earlier reading of rule 2 (a rate cut) resumes with its cut rates.
    let env = EnvSpec::paper_cartpole();
    let envs = agents.iter().map(|_| env.make()).collect();
    let mut cp = PopulationDriver::new(learner(&agents), envs, 5).unwrap();
    let mut state = cp.snapshot().unwrap();
    state.progress[0].stop.rate_factor = 0.01;
    let mut restored: Vec<_> = agents.iter().map(|_| env.make()).collect();
    for (e, saved) in restored.iter_mut().zip(&state.envs) {
        e.restore(saved.clone()).unwrap();
    }
    let mut resumed = PopulationDriver::from_state(learner(&agents), state, restored);
    resumed.set_stop_rules(vec![Some(goal), None]);
    let rates = resumed.learner().actor_opt.learning_rates().to_vec();
    assert_eq!(rates, vec![(1e-3 * 0.01) as f32, 5e-4]);
    cp.step().unwrap();
}

#[test]
fn without_rules_nothing_changes() {
    let agents = vec![AgentSpec::new(3, 0.001, 7e-4)];
    let env = EnvSpec::paper_cartpole();
    let run = |rules: Option<Vec<Option<AuthorsStopping>>>| {
        let envs = agents.iter().map(|_| env.make()).collect();
        let mut d = PopulationDriver::new(learner(&agents), envs, 3).unwrap();
        if let Some(r) = rules {
            d.set_stop_rules(r);
        }
        while !d.is_done() {
            d.step().unwrap();
        }
        params(d.learner(), 0)
    };
    assert_eq!(run(None), run(Some(vec![None])));
}

/// What one run of [`stopped_agents_act_apart`] gives, per
/// agent: its actions, its episodes (index and the bits of return and mean losses) and its
/// final parameters; and after each step how many agents learned and how many acted apart.
type Played = (
    Vec<Vec<usize>>,
    Vec<Vec<[u64; 4]>>,
    Vec<Vec<f32>>,
    Vec<(usize, usize)>,
);

#[test]
fn stopped_agents_act_from_a_part_of_their_own_bit_for_bit() {
    stopped_agents_act_apart::<B>();
    stopped_agents_act_apart::<Autodiff<burn::backend::Flex>>();
}

fn stopped_agents_act_apart<AB: PopulationBackend>() {
    // Ten agents; the even ones have the goal rule. Agents 0, 2, 6 and 8 reach the goal
    // (reward −50) and stop after episode 209; agent 4 never does (−150). Agent 6 spends its
    // budget at 250 episodes, the others at 400. Stepped together, the driver splits them
    // into a learning part and a part that only acts, and splits again once agent 6 is done.
    // Each agent's actions, episodes and parameters must be those it has when trained alone
    // (a driver of one agent never splits).
    let goal = AuthorsStopping::flat_or_goal(-100.0);
    let n = 10;
    let agents: Vec<AgentSpec> = (0..n)
        .map(|k| AgentSpec::new(40 + k as u64, [0.0, 0.01, -0.01][k % 3], 1e-3))
        .collect();
    let run = |ks: &[usize]| -> Played {
        let envs = ks
            .iter()
            .map(|&k| {
                Box::new(OneStep {
                    reward: if k == 4 { -150.0 } else { -50.0 },
                    obs: [0.1 * k as f32, -0.2, 0.3, 0.05],
                }) as Box<dyn Env + Send>
            })
            .collect();
        let own: Vec<AgentSpec> = ks.iter().map(|&k| agents[k]).collect();
        let mut driver = PopulationDriver::new(learner_on::<AB>(&own), envs, 0).unwrap();
        let budgets: Vec<u64> = ks.iter().map(|&k| if k == 6 { 250 } else { 400 }).collect();
        driver.set_episode_budgets(&budgets);
        driver.set_stop_rules(ks.iter().map(|&k| (k % 2 == 0).then_some(goal)).collect());
        let mut actions = vec![Vec::new(); ks.len()];
        let mut episodes = vec![Vec::new(); ks.len()];
        let mut parts = Vec::new();
        while !driver.is_done() {
            let (finished, acts) = driver.step().unwrap();
            let order: Vec<usize> = finished.iter().map(|e| e.agent).collect();
            assert!(order.is_sorted(), "episodes in agent order: {order:?}");
            for e in finished {
                episodes[e.agent].push([
                    e.episode,
                    e.episode_return.to_bits(),
                    e.mean_critic_loss.to_bits(),
                    e.mean_actor_loss.to_bits(),
                ]);
            }
            for (i, a) in acts.into_iter().enumerate() {
                actions[i].extend(a);
            }
            parts.push((driver.agents_in_training(), driver.agents_playing_apart()));
        }
        let l = driver.learner();
        let params = (0..ks.len()).map(|i| params(l, i)).collect();
        (actions, episodes, params, parts)
    };
    let all: Vec<usize> = (0..n).collect();
    let (actions, episodes, params, parts) = run(&all);
    // whole for 210 steps (the stops take effect from the 211th), then 6 learning and 4
    // acting apart, then 3 once agent 6 is done
    assert_eq!(parts[209], (10, 0));
    assert_eq!(parts[210], (6, 4));
    assert_eq!(parts[260], (6, 3));
    assert_eq!(parts.len(), 400);
    for k in 0..n {
        let (a, e, p, _) = run(&[k]);
        assert_eq!(actions[k], a[0], "agent {k}: actions");
        assert_eq!(episodes[k], e[0], "agent {k}: episodes");
        assert!(
            params[k]
                .iter()
                .zip(&p[0])
                .all(|(x, y)| x.to_bits() == y.to_bits()),
            "agent {k}: parameters"
        );
    }
    assert_eq!(actions[6].len(), 250);
    assert_eq!(actions[4].len(), 400);
}
