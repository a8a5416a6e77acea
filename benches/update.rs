//! One population update — act, environment step, learn — of the exponential TD actor-critic
//! on Cart-Pole, for P agents with h hidden units, and of the experiment's mixed Acrobot
//! population, on the ndarray and flex backends.
//! Throughput is in agent-updates per second (elements = P).
//!
//! Group `limit`: the learning update alone (act's forward pass and learn: forward, TD terms,
//! backward, Adam; no environment) on fixed transitions, by Burn on flex and ndarray and by
//! the hand-written reference (`rs_agent::reference`: plain Rust, f32, one thread, agents
//! innermost) — how close Burn gets to what the machine can do.
//!
//! Group `psweep`: one population step on flex at several P, Cart-Pole h = 16 and the mixed
//! Acrobot h = 64 population, in time per agent-update: the population size that suits the
//! cache (the experiment planner splits populations at it).
//!
//! Group `roofline`: this machine's memory bandwidth from a STREAM-like triad
//! (a[i] = b[i] + s·c[i], f32, one thread) on arrays that fit L2, that fit L3 and that do
//! not; `scripts/roofline.py` turns those and the cases' times into the roofline table.
//!
//! Group `kernel`: the fused linear layer's kernels alone (forward, ∂W, ∂x) at the paper's
//! layer shapes, with flex's and ndarray's arithmetic.
//!
//! `cargo bench -p exptd --bench update` (`-- limit`, `-- psweep`, `-- roofline`, `-- kernel/`
//! for one group alone)
#![allow(missing_docs)] // criterion_group! generates undocumented items

use burn::backend::{Autodiff, Flex, NdArray};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rs_agent::PopulationBackend;
use rs_agent::fused::Arithmetic;
use rs_agent::fused::linear::{self, Dims};
use rs_agent::reference::{ReferenceBatch, ReferencePopulation};
use rs_agent::{
    ActorCriticConfig, AgentSpec, EnvSpec, LossPath, MlpConfig, PopulationDriver,
    PopulationLearner, Transitions, Variant, float_tensor,
};
use std::time::Duration;

// As in the `rs-train` binary.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn bench_backend<B: PopulationBackend>(c: &mut Criterion, name: &str) {
    let mut g = c.benchmark_group(format!("update_{name}"));
    g.sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    for h in [16usize, 64] {
        for p in [1usize, 10, 30, 100] {
            let env = EnvSpec::paper_cartpole();
            let agents: Vec<AgentSpec> = (0..p as u64)
                .map(|s| AgentSpec::new(s, 0.001, 7e-4))
                .collect();
            let learner = ActorCriticConfig::new()
                .with_actor(MlpConfig::new().with_hidden(vec![h]))
                .with_critic(MlpConfig::new().with_hidden(vec![h]))
                .init::<B>(&agents, 4, 2, false, &Default::default());
            let envs = agents.iter().map(|_| env.make()).collect();
            let mut driver = PopulationDriver::new(learner, envs, u64::MAX).unwrap();
            g.throughput(Throughput::Elements(p as u64));
            g.bench_with_input(BenchmarkId::new(format!("h{h}"), p), &p, |b, _| {
                b.iter(|| driver.step().unwrap())
            });
        }
    }
    // Late in a run most agents have spent their budgets: P = 100 with half of them frozen
    // (throughput counts the 50 active agents).
    let agents: Vec<AgentSpec> = (0..100).map(|s| AgentSpec::new(s, 0.001, 7e-4)).collect();
    let learner = ActorCriticConfig::new()
        .with_actor(MlpConfig::new().with_hidden(vec![16]))
        .with_critic(MlpConfig::new().with_hidden(vec![16]))
        .init::<B>(&agents, 4, 2, false, &Default::default());
    let env = EnvSpec::paper_cartpole();
    let envs = agents.iter().map(|_| env.make()).collect();
    let mut driver = PopulationDriver::new(learner, envs, u64::MAX).unwrap();
    let budgets: Vec<u64> = (0..100)
        .map(|k| if k % 2 == 0 { u64::MAX } else { 0 })
        .collect();
    driver.set_episode_budgets(&budgets);
    g.throughput(Throughput::Elements(50));
    g.bench_function("h16-half-frozen/100", |b| b.iter(|| driver.step().unwrap()));
    // The experiment's Acrobot population: h = 64, β ∈ {0, ±0.01} mixed (all three branches of
    // the critic terms' merge: neutral, log space, and the `authors` linear space).
    let env = EnvSpec::paper_acrobot();
    let variants = [None, None, Some(Variant::authors())];
    let agents: Vec<AgentSpec> = (0..350u64)
        .map(|s| AgentSpec {
            variant: variants[s as usize % 3],
            ..AgentSpec::new(s, [0.0, 0.01, -0.01][s as usize % 3], 7e-4)
        })
        .collect();
    let learner = ActorCriticConfig::new()
        .with_actor(MlpConfig::new().with_hidden(vec![64]))
        .with_critic(MlpConfig::new().with_hidden(vec![64]))
        .init::<B>(&agents, 6, 3, true, &Default::default());
    let envs = agents.iter().map(|_| env.make()).collect();
    let mut driver = PopulationDriver::new(learner, envs, u64::MAX).unwrap();
    g.throughput(Throughput::Elements(350));
    g.bench_function("acrobot-h64-mixed/350", |b| {
        b.iter(|| driver.step().unwrap())
    });
    g.finish();
}

/// Fixed transitions for P agents: states, next states, actions, rewards, terminations.
struct Fixed {
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    actions: Vec<usize>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    steps: Vec<u64>,
    active: Vec<bool>,
}

fn fixed(p: usize, d: usize, n_act: usize) -> Fixed {
    let mut rng = rs_agent::seeding::stream(3, rs_agent::seeding::Stream::Evaluation);
    let mut draw =
        |n: usize| -> Vec<f32> { (0..n).map(|_| rng.uniform(-1.0, 1.0) as f32).collect() };
    Fixed {
        obs: draw(p * d),
        next_obs: draw(p * d),
        actions: (0..p).map(|k| k % n_act).collect(),
        rewards: vec![-1.0; p],
        terminated: (0..p).map(|k| k % 50 == 0).collect(),
        steps: vec![0; p],
        active: vec![true; p],
    }
}

/// The default-mathematics population of a case: β cycling through `betas`.
fn agents_of(p: usize, betas: &[f64]) -> Vec<AgentSpec> {
    (0..p as u64)
        .map(|s| AgentSpec::new(s, betas[s as usize % betas.len()], 7e-4))
        .collect()
}

/// (name, P, observation size, actions, hidden units, β cycled over the agents)
type LimitCase = (&'static str, usize, usize, usize, usize, &'static [f64]);

const LIMIT_CASES: [LimitCase; 2] = [
    ("cartpole-h16", 100, 4, 2, 16, &[0.001]),
    ("acrobot-h64", 350, 6, 3, 64, &[0.0, 0.01, -0.01]),
];

/// `path`: the summed loss as one fused node (the default) or as Burn's composed operations
/// (`-composed` in the case's name): the same bits.
fn bench_limit_burn<B: PopulationBackend>(c: &mut Criterion, name: &str, path: LossPath) {
    let mut g = c.benchmark_group("limit");
    g.sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    let name = match path {
        LossPath::Fused => name.to_string(),
        LossPath::Composed => format!("{name}-composed"),
    };
    for (case, p, d, n_act, h, betas) in LIMIT_CASES {
        let device = Default::default();
        let agents = agents_of(p, betas);
        let mut learner = ActorCriticConfig::new()
            .with_actor(MlpConfig::new().with_hidden(vec![h]))
            .with_critic(MlpConfig::new().with_hidden(vec![h]))
            .init::<B>(&agents, d, n_act, true, &device);
        learner.set_loss_path(path);
        let f = fixed(p, d, n_act);
        let t = Transitions {
            obs: &f.obs,
            next_obs: &f.next_obs,
            actions: &f.actions,
            rewards: &f.rewards,
            terminated: &f.terminated,
            done: &f.terminated,
            step_in_episode: &f.steps,
            active: &f.active,
            obs_size: d,
        };
        g.throughput(Throughput::Elements(p as u64));
        g.bench_function(format!("{case}/{p}/burn-{name}"), |b| {
            b.iter(|| {
                let x = float_tensor::<B, 3>(f.obs.clone(), [p, 1, d], &device);
                let (_, pending) = learner.act(x.clone());
                learner.learn(pending, x, &t).unwrap()
            })
        });
    }
    g.finish();
}

fn bench_limit_reference(c: &mut Criterion) {
    let mut g = c.benchmark_group("limit");
    g.sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    for (case, p, d, n_act, h, betas) in LIMIT_CASES {
        let agents = agents_of(p, betas);
        let burn = ActorCriticConfig::new()
            .with_actor(MlpConfig::new().with_hidden(vec![h]))
            .with_critic(MlpConfig::new().with_hidden(vec![h]))
            .init::<Autodiff<NdArray<f32>>>(&agents, d, n_act, true, &Default::default());
        let mut reference =
            ReferencePopulation::from_burn(&burn.actor.net, &burn.critic.net, &agents, 0.99);
        let f = fixed(p, d, n_act);
        let batch = ReferenceBatch {
            obs: &f.obs,
            next_obs: &f.next_obs,
            actions: &f.actions,
            rewards: &f.rewards,
            terminated: &f.terminated,
        };
        g.throughput(Throughput::Elements(p as u64));
        g.bench_function(format!("{case}/{p}/reference"), |b| {
            b.iter(|| reference.update(&batch))
        });
    }
    g.finish();
}

/// The Cart-Pole (h = 16, β = 0.001) or mixed Acrobot (h = 64, β ∈ {0, ±0.01}, a third
/// `authors`) population of `p` agents, as a driver.
fn case_driver<B: PopulationBackend>(
    acrobot: bool,
    p: usize,
) -> PopulationDriver<B, rs_agent::ActorCritic<B>> {
    let (env, h, d, n_act) = if acrobot {
        (EnvSpec::paper_acrobot(), 64, 6, 3)
    } else {
        (EnvSpec::paper_cartpole(), 16, 4, 2)
    };
    let variants = [None, None, Some(Variant::authors())];
    let agents: Vec<AgentSpec> = (0..p as u64)
        .map(|s| {
            if acrobot {
                AgentSpec {
                    variant: variants[s as usize % 3],
                    ..AgentSpec::new(s, [0.0, 0.01, -0.01][s as usize % 3], 7e-4)
                }
            } else {
                AgentSpec::new(s, 0.001, 7e-4)
            }
        })
        .collect();
    let learner = ActorCriticConfig::new()
        .with_actor(MlpConfig::new().with_hidden(vec![h]))
        .with_critic(MlpConfig::new().with_hidden(vec![h]))
        .init::<B>(&agents, d, n_act, acrobot, &Default::default());
    let envs = agents.iter().map(|_| env.make()).collect();
    PopulationDriver::new(learner, envs, u64::MAX).unwrap()
}

fn bench_psweep(c: &mut Criterion) {
    let mut g = c.benchmark_group("psweep");
    g.sample_size(15)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    for (name, acrobot, sizes) in [
        (
            "cartpole-h16",
            false,
            &[25usize, 50, 100, 200, 350, 850][..],
        ),
        ("acrobot-h64-mixed", true, &[25, 50, 100, 200, 350, 850][..]),
    ] {
        for &p in sizes {
            let mut driver = case_driver::<Autodiff<Flex>>(acrobot, p);
            g.throughput(Throughput::Elements(p as u64));
            g.bench_with_input(BenchmarkId::new(format!("{name}/flex"), p), &p, |b, _| {
                b.iter(|| driver.step().unwrap())
            });
        }
    }
    g.finish();
}

/// The size in bytes of cpu0's cache `index` (2: L2, 3: L3), from sysfs ("512K", "8M").
fn cache_bytes(index: u32) -> Option<usize> {
    let path = format!("/sys/devices/system/cpu/cpu0/cache/index{index}/size");
    let text = std::fs::read_to_string(path).ok()?;
    let text = text.trim();
    let (digits, unit) = match text.char_indices().last()? {
        (i, 'K') => (&text[..i], 1 << 10),
        (i, 'M') => (&text[..i], 1 << 20),
        (i, 'G') => (&text[..i], 1 << 30),
        _ => (text, 1),
    };
    digits.parse::<usize>().ok().map(|d| d * unit)
}

/// Elements per array of the triad at each level, from this machine's L2 and L3 sizes (2 MiB
/// and 32 MiB where sysfs has none): the three arrays fill half of L2; half of L3, at most
/// 8 × L2 (so a large shared L3 is not mistaken for this core's share of it), and always more
/// than L2; and 1.5 GiB, beyond any L3. A fixed 12 MiB "L3" case measured DRAM on a machine
/// with an 8 MiB L3.
fn triad_sizes(l2: Option<usize>, l3: Option<usize>) -> [(&'static str, usize); 3] {
    let l2 = l2.unwrap_or(2 << 20);
    let l3 = l3.unwrap_or(32 << 20);
    let in_l3 = (l3 / 2).min(8 * l2).max(2 * l2);
    [("l2", l2 / 2 / 12), ("l3", in_l3 / 12), ("dram", 128 << 20)]
}

/// STREAM's triad on f32 arrays of `n` elements each (3 arrays; 12·n bytes moved a pass: two
/// read, one written), `n` from [`triad_sizes`]; the bytes are the case's throughput, which
/// `scripts/roofline.py` reads back.
fn bench_roofline(c: &mut Criterion) {
    let mut g = c.benchmark_group("roofline");
    g.sample_size(15)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    for (level, n) in triad_sizes(cache_bytes(2), cache_bytes(3)) {
        // made on the case's first run only: a filter that leaves the group out (or a
        // profile of another case) does not pay for 1.5 GiB of zeroed pages
        let mut arrays: Option<[Vec<f32>; 3]> = None;
        g.throughput(Throughput::Bytes(12 * n as u64));
        g.bench_function(format!("triad-{level}"), |bench| {
            let [a, b, cc] = arrays.get_or_insert_with(|| {
                [
                    vec![0f32; n],
                    (0..n).map(|i| i as f32).collect(),
                    (0..n).map(|i| (n - i) as f32).collect(),
                ]
            });
            bench.iter(|| {
                for ((x, y), z) in a.iter_mut().zip(&*b).zip(&*cc) {
                    *x = y + 3.0 * z;
                }
                std::hint::black_box(&mut *a);
            })
        });
    }
    g.finish();
}

/// The fused linear layer's three kernels alone (`rs_agent::fused::linear`), at the paper's
/// layer shapes: Cart-Pole h = 16 at P = 100 and Acrobot h = 64 at P = 350, each with the
/// arithmetic of flex and of ndarray.
fn bench_kernels(c: &mut Criterion) {
    let mut g = c.benchmark_group("kernel");
    g.sample_size(15)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    let shapes = [
        (100, 4, 16),
        (100, 16, 2),
        (100, 16, 1),
        (350, 6, 64),
        (350, 64, 3),
        (350, 64, 1),
    ];
    // values in ±0.5, none zero by construction of the pattern
    let values = |n: usize, k: usize| -> Vec<f32> {
        (0..n)
            .map(|i| ((i * k) % 1000) as f32 / 1000.0 - 0.4995)
            .collect()
    };
    for (p, input, output) in shapes {
        let d = Dims { p, input, output };
        let x = values(p * input, 7919);
        let w = values(p * input * output, 104_729);
        let b = values(p * output, 31);
        let dy = values(p * output, 61);
        for (name, a) in [("flex", Arithmetic::Flex), ("ndarray", Arithmetic::NdArray)] {
            let case = format!("{name}/{p}x{input}-{output}");
            g.bench_function(format!("{case}/forward"), |bench| {
                bench.iter(|| linear::forward(a, &x, &w, &b, d))
            });
            g.bench_function(format!("{case}/grad_weight"), |bench| {
                bench.iter(|| linear::grad_weight(a, &x, &dy, d))
            });
            g.bench_function(format!("{case}/grad_input"), |bench| {
                bench.iter(|| linear::grad_input(a, &dy, &w, d))
            });
        }
    }
    g.finish();
}

fn benches(c: &mut Criterion) {
    bench_roofline(c);
    bench_kernels(c);
    bench_psweep(c);
    bench_backend::<Autodiff<NdArray<f32>>>(c, "ndarray");
    bench_backend::<Autodiff<Flex>>(c, "flex");
    bench_limit_burn::<Autodiff<Flex>>(c, "flex", LossPath::Fused);
    bench_limit_burn::<Autodiff<Flex>>(c, "flex", LossPath::Composed);
    bench_limit_burn::<Autodiff<NdArray<f32>>>(c, "ndarray", LossPath::Fused);
    bench_limit_reference(c);
}

criterion_group!(update, benches);
criterion_main!(update);
