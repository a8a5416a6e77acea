//! The learners' mathematics on the f64 backend: gradients against finite differences, the
//! β → 0 limit, terminal values by hand. (Its own test binary: Burn 0.21 keeps default dtypes
//! per device, shared by NdArray<f32> and NdArray<f64>.)

use burn::backend::{Autodiff, NdArray};
use burn::module::Param;
use burn::tensor::{Bool, Int, Tensor, TensorData};
use rs_agent::td::authors::{linear_exponential_td, linear_target};
use rs_agent::td::exponential::{exponential_target, exponential_td};
use rs_agent::{
    ActorCritic, ActorCriticConfig, AgentSpec, CriticLoss, EnvSpec, MlpConfig, float_options,
    float_tensor,
};

type B64 = Autodiff<NdArray<f64>>;

fn small(h: usize) -> ActorCriticConfig {
    ActorCriticConfig::new()
        .with_actor(MlpConfig::new().with_hidden(vec![h]))
        .with_critic(MlpConfig::new().with_hidden(vec![h]))
}

fn col<BK: burn::tensor::backend::Backend>(v: Vec<f32>, n: usize) -> Tensor<BK, 3> {
    let p = v.len() / n;
    float_tensor(v, [p, n, 1], &Default::default())
}

fn f64_tensor(v: Vec<f64>, shape: [usize; 3]) -> Tensor<B64, 3> {
    Tensor::from_data(
        TensorData::new(v, shape),
        float_options::<B64>(&Default::default()),
    )
}

fn mask<BK: burn::tensor::backend::Backend>(v: Vec<bool>, n: usize) -> Tensor<BK, 3, Bool> {
    let p = v.len() / n;
    Tensor::from_data(TensorData::new(v, [p, n, 1]), &Default::default())
}

/// Every parameter's gradient, flattened in parameter order.
fn flat_grads(
    net: &rs_agent::PopulationMlp<B64>,
    grads: &<B64 as burn::tensor::backend::AutodiffBackend>::Gradients,
) -> Vec<f64> {
    net.params()
        .iter()
        .flat_map(|p| {
            p.val()
                .grad(grads)
                .unwrap()
                .into_data()
                .iter::<f64>()
                .collect::<Vec<_>>()
        })
        .collect()
}

fn scalars<BK: burn::tensor::backend::Backend>(t: Tensor<BK, 3>) -> Vec<f64> {
    t.into_data().iter::<f64>().collect()
}

// ---------------------------------------------------------------- gradient

/// J_r of one critic (P = 1) on a fixed batch, and its autodiff gradient w.r.t. every critic
/// parameter, on the f64 backend. The targets' u(s') come from `target_critic` (the
/// unperturbed one): the TD gradient holds them fixed (sg), and so must the finite differences.
fn critic_objective(
    learner: &ActorCritic<B64>,
    target_critic: &ActorCritic<B64>,
    obs: &[f64],
    next_obs: &[f64],
    rewards: &[f32],
    terminated: &[bool],
    form: CriticLoss,
) -> (f64, Vec<f64>) {
    let n = rewards.len();
    let d = 4;
    let o = f64_tensor(obs.to_vec(), [1, n, d]);
    let o2 = f64_tensor(next_obs.to_vec(), [1, n, d]);
    let u = learner.critic.forward(o);
    let u2 = target_critic.critic.forward(o2).detach();
    let beta = col::<B64>(vec![0.7], 1);
    let tau = exponential_target(
        u2,
        col(rewards.to_vec(), n),
        mask(terminated.to_vec(), n),
        beta.clone(),
        0.9,
        &0.0.into(),
    );
    let terms = exponential_td(u, tau, beta.clone(), beta, form);
    let loss = terms.critic_loss.sum();
    let value = loss.clone().into_scalar();
    let grads = loss.backward();
    (value, flat_grads(&learner.critic.net, &grads))
}

fn perturbed(learner: &mut ActorCritic<B64>, index: usize, delta: f64) {
    let mut offset = 0;
    for p in learner.critic.net.params_mut() {
        let t = p.val();
        let len = t.shape().num_elements();
        if index < offset + len {
            let mut v: Vec<f64> = t.clone().into_data().iter::<f64>().collect();
            v[index - offset] += delta;
            let nt = f64_tensor(v, t.dims());
            *p = Param::initialized(p.id, nt.require_grad());
            return;
        }
        offset += len;
    }
    panic!("index out of range");
}

#[test]
fn autodiff_gradient_of_j_r_matches_finite_differences() {
    let make = || {
        small(8).init::<B64>(
            &[AgentSpec::new(3, 0.7, 1e-3)],
            4,
            2,
            false,
            &Default::default(),
        )
    };
    let mut learner = make();
    let fixed = make();
    let obs: Vec<f64> = (0..12).map(|i| (i as f64 * 0.37).sin()).collect();
    let next: Vec<f64> = (0..12).map(|i| (i as f64 * 0.53).cos()).collect();
    let rewards = [1.0f32, -0.5, 2.0];
    let terminated = [false, true, false];
    let (_, g) = critic_objective(
        &learner,
        &fixed,
        &obs,
        &next,
        &rewards,
        &terminated,
        CriticLoss::Paper,
    );
    let n_params = g.len();
    let h = 1e-6;
    let mut checked = 0;
    for i in (0..n_params).step_by(3) {
        perturbed(&mut learner, i, h);
        let (up, _) = critic_objective(
            &learner,
            &fixed,
            &obs,
            &next,
            &rewards,
            &terminated,
            CriticLoss::Paper,
        );
        perturbed(&mut learner, i, -2.0 * h);
        let (down, _) = critic_objective(
            &learner,
            &fixed,
            &obs,
            &next,
            &rewards,
            &terminated,
            CriticLoss::Paper,
        );
        perturbed(&mut learner, i, h);
        let fd = (up - down) / (2.0 * h);
        assert!(
            (fd - g[i]).abs() <= 1e-7 + 1e-6 * fd.abs(),
            "param {i}: fd {fd} vs autodiff {}",
            g[i]
        );
        checked += 1;
    }
    assert!(checked > 10);
}

/// The relative form's gradient is, per transition, the paper form's divided by sg(e^{2u}):
/// with one transition in the batch, ∇J_rel = e^{−2u} ∇J_r exactly (up to rounding), and
/// the paper form's gradient matches finite differences (above).
#[test]
fn relative_form_gradient_is_the_scaled_paper_gradient() {
    let learner = small(8).init::<B64>(
        &[AgentSpec::new(5, 0.7, 1e-3)],
        4,
        2,
        false,
        &Default::default(),
    );
    let fixed = &learner;
    let obs = [0.1, -0.2, 0.3, 0.05];
    let next = [0.2, 0.1, -0.1, 0.0];
    let (_, g) = critic_objective(
        &learner,
        fixed,
        &obs,
        &next,
        &[1.5],
        &[false],
        CriticLoss::Paper,
    );
    let (_, g_rel) = critic_objective(
        &learner,
        fixed,
        &obs,
        &next,
        &[1.5],
        &[false],
        CriticLoss::Relative,
    );
    let o = f64_tensor(obs.to_vec(), [1, 1, 4]);
    let u = scalars(learner.critic.forward(o).inner())[0];
    let scale = (-2.0 * u).exp();
    for (a, b) in g.iter().zip(&g_rel) {
        assert!(
            (a * scale - b).abs() <= 1e-12 + 1e-9 * b.abs(),
            "{a} * {scale} vs {b}"
        );
    }
}

// ---------------------------------------------------------------- terminal values by hand

#[test]
fn targets_by_hand_terminal_and_bootstrap() {
    // u(s) = 0.3, u(s') = 0.5, r = 1, β = 0.1, γ = 0.9.
    let tau = exponential_target::<NdArray<f64>>(
        col(vec![0.5, 0.5], 1),
        col(vec![1.0, 1.0], 1),
        mask(vec![true, false], 1),
        col(vec![0.1, 0.1], 1),
        0.9,
        &0.0.into(),
    );
    let terms = exponential_td::<NdArray<f64>>(
        col(vec![0.3, 0.3], 1),
        tau,
        col(vec![0.1, 0.1], 1),
        col(vec![0.1, 0.1], 1),
        CriticLoss::Paper,
    );
    let loss = scalars(terms.critic_loss);
    let adv = scalars(terms.advantage);
    for (k, tau) in [0.1f64, 0.1 + 0.9 * 0.5].into_iter().enumerate() {
        let diff = tau.exp() - 0.3f64.exp();
        assert!(
            (loss[k] - diff * diff).abs() < 1e-6,
            "loss {k}: {} vs {}",
            loss[k],
            diff * diff
        );
        assert!((adv[k] - 0.1 * diff).abs() < 1e-7, "advantage {k}");
    }
}

/// The published code's terminal step: V̄(s) = 0.8, terminated, r = 1, β = 0.1, γ = 0.99:
/// target = exp(0.1 + 0.99·ln(1e-15)) ≈ 1.5e-15 ≈ 0, so the loss is ≈ 0.8² and the advantage
/// |β|·(0 − 0.8) = −0.08, where the mathematics' target would be e^{0.1} ≈ 1.105.
#[test]
fn authors_terminal_target_is_about_zero() {
    let authors = |terminal: f64| {
        let target = linear_target::<NdArray<f64>>(
            col(vec![5.0], 1),
            col(vec![1.0], 1),
            mask(vec![true], 1),
            col(vec![0.1], 1),
            0.99,
            &terminal.into(),
        );
        linear_exponential_td(
            col(vec![0.8], 1),
            target,
            col(vec![0.1], 1),
            col(vec![0.1], 1),
        )
    };
    let terms = authors(0.0);
    let target = (0.1 + 0.99 * 1e-15f64.ln()).exp();
    assert!(target < 1e-13);
    // (inputs are f32-rounded: 0.8f32 = 0.800000012)
    assert!((scalars(terms.critic_loss)[0] - 0.64).abs() < 1e-6);
    assert!((scalars(terms.advantage)[0] + 0.08).abs() < 1e-8);
    // With V̄(terminal) = 1 the same step targets e^{βr}.
    let math = authors(1.0);
    let diff = 0.1f64.exp() - 0.8;
    assert!((scalars(math.advantage)[0] - 0.1 * diff).abs() < 1e-7);
}

// ---------------------------------------------------------------- β → 0

/// With the exponential critic set to β × a neutral critic, the exponential actor's update
/// direction matches the neutral learner's (cosine > 0.999 at β = 1e-4).
#[test]
fn small_beta_actor_direction_matches_neutral() {
    let device = Default::default();
    let beta = 1e-4;
    let cfg = small(16);
    let neutral = cfg.init::<B64>(&[AgentSpec::new(9, 0.0, 1e-3)], 4, 2, false, &device);
    let mut exp = cfg.init::<B64>(&[AgentSpec::new(9, beta, 1e-3)], 4, 2, false, &device);
    // u = β·V: scale the critic's output layer.
    let last = exp.critic.net.layers.last_mut().unwrap();
    last.weight = Param::from_tensor(Tensor::from_inner(
        last.weight.val().inner().mul_scalar(beta),
    ));
    last.bias = Param::from_tensor(Tensor::from_inner(last.bias.val().inner().mul_scalar(beta)));

    let n = 32;
    let mut env = EnvSpec::paper_cartpole().make();
    let mut obs = Vec::new();
    let mut next = Vec::new();
    let mut rewards = Vec::new();
    let mut terminated = Vec::new();
    let mut actions = Vec::new();
    let mut o = env.reset(Some(4)).to_vec();
    for t in 0..n {
        let a = (t * 7 % 3 == 0) as usize;
        let s = env.step(a).unwrap();
        obs.extend_from_slice(&o);
        next.extend_from_slice(&s.observation);
        rewards.push(s.reward as f32);
        terminated.push(s.terminated);
        actions.push(a as i64);
        o = if s.terminated {
            env.reset(None).to_vec()
        } else {
            s.observation.to_vec()
        };
    }
    let direction = |l: &ActorCritic<B64>| -> Vec<f64> {
        let x: Tensor<B64, 3> = float_tensor(obs.clone(), [1, n, 4], &device);
        let x2: Tensor<B64, 3> = float_tensor(next.clone(), [1, n, 4], &device);
        let (_, actor_loss, _) = l.losses(
            l.actor.log_probs(x.clone()),
            Tensor::<B64, 3, Int>::from_data(TensorData::new(actions.clone(), [1, n, 1]), &device),
            l.critic.forward(x),
            l.critic.forward(x2).inner(),
            col(rewards.clone(), n),
            mask(terminated.clone(), n),
        );
        let grads = actor_loss.sum().backward();
        flat_grads(&l.actor.net, &grads)
    };
    let g0 = direction(&neutral);
    let g1 = direction(&exp);
    let dot: f64 = g0.iter().zip(&g1).map(|(a, b)| a * b).sum();
    let norm = |g: &[f64]| g.iter().map(|x| x * x).sum::<f64>().sqrt();
    let cosine = dot / (norm(&g0) * norm(&g1));
    assert!(cosine > 0.999, "cosine {cosine}");
    // and the exponential advantage is ≈ β²·δ in size
    let ratio = norm(&g1) / norm(&g0);
    assert!((ratio / (beta * beta) - 1.0).abs() < 0.01, "ratio {ratio}");
}
