//! The learners in training (f32): risk attitude, critic fixed points, truncation, numerics.

use crate::common::{Bandit, Chain};
use burn::backend::{Autodiff, NdArray};
use burn::tensor::Tensor;
use rs_agent::{
    ActorCriticConfig, AgentError, AgentSpec, CriticLoss, EnvSpec, MlpConfig, PopulationDriver,
    PopulationLearner, ReinforceConfig, SignRule, Variant, float_options, float_tensor,
};
use rs_envs::Env;

type B = Autodiff<NdArray<f32>>;

fn small(h: usize) -> ActorCriticConfig {
    ActorCriticConfig::new()
        .with_actor(MlpConfig::new().with_hidden(vec![h]))
        .with_critic(MlpConfig::new().with_hidden(vec![h]))
}

// ---------------------------------------------------------------- risk attitude (bandit)

/// Train `learner`'s population on the bandit (rewards shifted by `shift`); return P(safe
/// arm) per agent.
fn train_on_bandit<L: PopulationLearner<B>>(learner: L, shift: f64, episodes: u64) -> Vec<f64> {
    let p = learner.agents().len();
    let envs = (0..p)
        .map(|_| Box::new(Bandit::new(shift)) as Box<dyn Env + Send>)
        .collect();
    let mut driver = PopulationDriver::new(learner, envs, episodes).unwrap();
    driver.run(|_| {}).unwrap();
    let device = Default::default();
    let x = Tensor::<B, 3>::ones([p, 1, 1], float_options::<B>(&device));
    driver
        .learner()
        .actor()
        .log_probs(x)
        .exp()
        .narrow(2, 0, 1)
        .into_data()
        .iter::<f64>()
        .collect()
}

/// Train the TD actor-critic on the bandit; return P(safe arm) per agent.
fn bandit_preferences(
    agents: &[AgentSpec],
    variant: Variant,
    shift: f64,
    episodes: u64,
) -> Vec<f64> {
    let learner =
        small(8)
            .with_variant(variant)
            .init::<B>(agents, 1, 2, shift < -2.0, &Default::default());
    train_on_bandit(learner, shift, episodes)
}

#[test]
fn exponential_actor_critic_has_the_risk_attitude_of_its_beta() {
    let mut agents: Vec<AgentSpec> = (0..10).map(|s| AgentSpec::new(s, -0.5, 1e-2)).collect();
    agents.extend((0..10).map(|s| AgentSpec::new(s, 0.5, 1e-2)));
    let p_safe = bandit_preferences(&agents, Variant::default(), 0.0, 3000);
    for (k, p) in p_safe.iter().enumerate() {
        if k < 10 {
            assert!(*p > 0.9, "beta -0.5, seed {k}: P(safe) = {p}");
        } else {
            assert!(
                *p < 0.1,
                "beta +0.5, seed {}: P(risky) = {}",
                k - 10,
                1.0 - p
            );
        }
    }
}

/// Train REINFORCE on the bandit; return P(safe arm) per agent.
fn reinforce_preferences(agents: &[AgentSpec], baseline: bool, episodes: u64) -> Vec<f64> {
    let learner = ReinforceConfig::new()
        .with_actor(MlpConfig::new().with_hidden(vec![8]))
        .with_critic(MlpConfig::new().with_hidden(vec![8]))
        .with_baseline(baseline)
        .init::<B>(agents, 1, 2, &Default::default());
    train_on_bandit(learner, 0.0, episodes)
}

#[test]
fn risk_sensitive_reinforce_has_the_risk_attitude_of_its_beta() {
    // Without a baseline every weight has the sign of β, so the signal is a small difference
    // of same-signed noisy weights: a small step and many episodes (a large step lets a
    // risk-seeking agent lock onto whichever arm it happened to sample most).
    for (baseline, lr, episodes) in [(false, 1e-2, 60_000), (true, 1e-2, 20_000)] {
        let mut agents: Vec<AgentSpec> = (0..10).map(|s| AgentSpec::new(s, -0.5, lr)).collect();
        agents.extend((0..10).map(|s| AgentSpec::new(s, 0.5, lr)));
        let p_safe = reinforce_preferences(&agents, baseline, episodes);
        println!("baseline {baseline}: P(safe) {p_safe:.3?}");
        for (k, p) in p_safe.iter().enumerate() {
            if k < 10 {
                assert!(
                    *p > 0.9,
                    "baseline {baseline}, beta -0.5, seed {k}: P(safe) = {p}"
                );
            } else {
                let seed = k - 10;
                assert!(
                    *p < 0.1,
                    "baseline {baseline}, beta +0.5, seed {seed}: P(safe) = {p}"
                );
            }
        }
    }
}

/// The published code's |β| sign rule makes a risk-averse agent (β < 0) on positive rewards
/// (Cart-Pole's +1 per step) prefer the *risky* arm: the paper's eq. 19 error, documented.
#[test]
fn authors_sign_rule_fails_risk_aversion_on_positive_rewards() {
    let agents: Vec<AgentSpec> = (0..10).map(|s| AgentSpec::new(s, -0.5, 1e-2)).collect();
    let variant = Variant {
        sign: SignRule::AbsBeta,
        ..Variant::default()
    };
    let p_safe = bandit_preferences(&agents, variant, 0.0, 3000);
    for (k, p) in p_safe.iter().enumerate() {
        assert!(
            *p < 0.1,
            "seed {k}: P(safe) = {p}: expected the wrong (risk-seeking) choice"
        );
    }
}

// ---------------------------------------------------------------- critic values

/// Train the critics of `betas` × 3 seeds on the 3-state coin-flip chain (rewards 0 or 2) with
/// discount `gamma`; the average of each agent's estimates u(s) (or V(s)) over the second half
/// of training (every 30 steps): a constant-step learner on noisy targets jitters around its
/// fixed point, and the fixed point is what the tests are about.
fn chain_values(betas: &[f64], gamma: f64) -> (Vec<AgentSpec>, Vec<f64>) {
    let device = Default::default();
    let agents: Vec<AgentSpec> = betas
        .iter()
        .flat_map(|&b| (0..3).map(move |s| AgentSpec::new(s, b, 3e-4)))
        .collect();
    let learner = small(16)
        .with_gamma(gamma)
        .init::<B>(&agents, 3, 1, false, &device);
    let envs = agents
        .iter()
        .map(|_| Box::new(Chain::new(3, false, false)) as Box<dyn Env + Send>)
        .collect();
    let mut driver = PopulationDriver::new(learner, envs, u64::MAX).unwrap();
    let eye: Vec<f32> = (0..agents.len() * 9)
        .map(|i| f32::from(i % 9 % 4 == 0))
        .collect();
    let eye: Tensor<B, 3> = float_tensor(eye, [agents.len(), 3, 3], &device);
    let steps = 60_000;
    let mut values = vec![0.0f64; agents.len() * 3];
    let mut samples = 0.0;
    for t in 0..steps {
        driver.step().unwrap();
        if t >= steps / 2 && t % 30 == 0 {
            let v = driver.learner().critic.forward(eye.clone()).into_data();
            values
                .iter_mut()
                .zip(v.iter::<f64>())
                .for_each(|(a, b)| *a += b);
            samples += 1.0;
        }
    }
    values.iter_mut().for_each(|v| *v /= samples);
    (agents, values)
}

/// Learned certainty equivalents on the 3-state chain with coin-flip rewards (0 or 2), γ = 1,
/// against the analytic (1/β) ln E[e^{βR}] = (3 − s)·(1/β) ln((1 + e^{2β})/2), and V(s) = E[R].
#[test]
fn critic_learns_the_certainty_equivalent() {
    let (agents, values) = chain_values(&[-0.5, 0.5, 0.0], 1.0);
    let mut worst: f64 = 0.0;
    for (k, a) in agents.iter().enumerate() {
        for s in 0..3 {
            let steps = (3 - s) as f64;
            let (learned, analytic) = if a.beta == 0.0 {
                (values[k * 3 + s], steps)
            } else {
                let per_step = ((1.0 + (2.0 * a.beta).exp()) / 2.0).ln() / a.beta;
                (values[k * 3 + s] / a.beta, steps * per_step)
            };
            let err = (learned - analytic).abs() / analytic;
            println!(
                "beta {} seed {} state {s}: {learned:.4} vs {analytic:.4}",
                a.beta, a.seed
            );
            worst = worst.max(err);
        }
    }
    assert!(worst < 0.02, "worst relative error {worst}");
}

/// With γ < 1 and random rewards the critic converges to the recursion's fixed point
/// u(s) = ln E[e^{βr + γ u(s')}] = c·(1 + γ + … + γ^{2−s}), c = ln((1 + e^{2β})/2) — not to the
/// static ln E[exp(β Σ_i γ^i r_i)] = Σ_i ln((1 + e^{2βγ^i})/2), which differs from it by 7%
/// (β = 1) and 14% (β = −1) at the first state, far more than the tolerance.
#[test]
fn critic_learns_the_recursive_value_for_gamma_below_one() {
    let gamma: f64 = 0.5;
    let (agents, values) = chain_values(&[-1.0, 1.0], gamma);
    let mut worst: f64 = 0.0;
    for (k, a) in agents.iter().enumerate() {
        let c = ((1.0 + (2.0 * a.beta).exp()) / 2.0).ln();
        for s in 0..3 {
            let n = 3 - s;
            let recursive: f64 = (0..n).map(|i| c * gamma.powi(i as i32)).sum();
            let fixed: f64 = (0..n)
                .map(|i| ((1.0 + (2.0 * a.beta * gamma.powi(i as i32)).exp()) / 2.0).ln())
                .sum();
            let learned = values[k * 3 + s];
            println!(
                "beta {} seed {} state {s}: u {learned:.4}, recursion {recursive:.4}, static {fixed:.4}",
                a.beta, a.seed
            );
            if s == 0 {
                assert!((recursive - fixed).abs() / recursive.abs() > 0.06);
            }
            worst = worst.max((learned - recursive).abs() / recursive.abs());
        }
    }
    assert!(
        worst < 0.02,
        "worst relative error {worst} from the recursion's fixed point"
    );
}

/// Truncation bootstraps: on a one-state chain cut by a time limit after every step (reward
/// 1, γ = 0.5), the neutral fixed point is V = 1 + 0.5·V = 2 (terminal would give 1), and the
/// exponential one u = β + 0.5·u, u/β = 2.
#[test]
fn truncation_is_bootstrapped_not_terminal() {
    let device = Default::default();
    let agents = [AgentSpec::new(0, 0.0, 3e-3), AgentSpec::new(0, 0.3, 3e-3)];
    let learner = small(8)
        .with_gamma(0.5)
        .init::<B>(&agents, 1, 1, false, &device);
    let envs = agents
        .iter()
        .map(|_| Box::new(Chain::new(1, true, true)) as Box<dyn Env + Send>)
        .collect();
    let mut driver = PopulationDriver::new(learner, envs, 4000).unwrap();
    driver.run(|_| {}).unwrap();
    let v: Vec<f64> = driver
        .learner()
        .critic
        .forward(Tensor::ones([2, 1, 1], float_options::<B>(&device)))
        .into_data()
        .iter::<f64>()
        .collect();
    assert!((v[0] - 2.0).abs() < 0.02, "neutral V = {}", v[0]);
    assert!(
        (v[1] / 0.3 - 2.0).abs() < 0.02,
        "exponential u/beta = {}",
        v[1] / 0.3
    );
}

// ---------------------------------------------------------------- numerics

fn acrobot_run(agents: &[AgentSpec], form: CriticLoss, steps: usize) {
    let device = Default::default();
    let env = EnvSpec::paper_acrobot();
    let learner = small(64)
        .with_critic_loss(form)
        .init::<B>(agents, 6, 3, true, &device);
    let envs = agents.iter().map(|_| env.make()).collect();
    let mut driver = PopulationDriver::new(learner, envs, u64::MAX).unwrap();
    for _ in 0..steps {
        driver.step().unwrap_or_else(|e| panic!("{form:?}: {e}"));
    }
    for k in 0..agents.len() {
        let mut all = driver.learner().actor.net.agent_parameters(k);
        all.extend(driver.learner().critic.net.agent_parameters(k));
        assert!(
            all.iter().all(|x| x.is_finite()),
            "{form:?} agent {k}: non-finite parameter"
        );
    }
}

/// β = −0.4 on Acrobot (|β|·|R| up to ~35 over 200-step episodes) with the paper form.
#[test]
fn paper_form_stays_finite_on_acrobot() {
    acrobot_run(&[AgentSpec::new(0, -0.4, 7e-4)], CriticLoss::Paper, 20_000);
}

/// β = ±2 on Acrobot (|β|·|R| up to ~170) with the relative form.
#[test]
fn relative_form_stays_finite_on_acrobot() {
    acrobot_run(
        &[AgentSpec::new(0, 2.0, 7e-4), AgentSpec::new(1, -2.0, 7e-4)],
        CriticLoss::Relative,
        20_000,
    );
}

/// A non-finite loss is an error naming the agent, episode and step.
#[test]
fn non_finite_loss_is_an_error_with_its_place() {
    let device = Default::default();
    let env = EnvSpec::paper_cartpole();
    let agents = [AgentSpec::new(0, 0.0, 7e-4), AgentSpec::new(1, 0.1, 7e-4)];
    // Rewards × 1e5: τ = β·r = 1e4 overflows e^τ for agent 1 on its first step, while the
    // neutral agent 0's δ² ≈ 1e10 stays finite.
    let learner = small(16)
        .with_reward_scale(1e5)
        .init::<B>(&agents, 4, 2, false, &device);
    let envs = agents.iter().map(|_| env.make()).collect();
    let mut driver = PopulationDriver::new(learner, envs, 10).unwrap();
    let err = driver.step().unwrap_err();
    assert!(
        matches!(
            err,
            AgentError::NonFinite {
                agent: 1,
                episode: 0,
                step: 0,
                ..
            }
        ),
        "{err:?}"
    );
    let msg = err.to_string();
    assert!(
        msg.contains("agent 1") && msg.contains("episode 0") && msg.contains("step 0"),
        "{msg}"
    );
}
