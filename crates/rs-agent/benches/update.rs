//! One population update — act, environment step, learn — of the exponential TD actor-critic
//! on Cart-Pole, for P agents with h hidden units, and of the experiment's mixed Acrobot
//! population, on the ndarray and flex backends.
//! Throughput is in agent-updates per second (elements = P).
//!
//! `cargo bench -p rs-agent --bench update`
#![allow(missing_docs)] // criterion_group! generates undocumented items

use burn::backend::{Autodiff, Flex, NdArray};
use burn::tensor::backend::AutodiffBackend;
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rs_agent::{ActorCriticConfig, AgentSpec, EnvSpec, MlpConfig, PopulationDriver, Variant};
use std::time::Duration;

// As in the `rs-train` binary.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn bench_backend<B: AutodiffBackend>(c: &mut Criterion, name: &str) {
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
            let mut driver = PopulationDriver::new(learner, envs, u64::MAX);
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
    let mut driver = PopulationDriver::new(learner, envs, u64::MAX);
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
    let mut driver = PopulationDriver::new(learner, envs, u64::MAX);
    g.throughput(Throughput::Elements(350));
    g.bench_function("acrobot-h64-mixed/350", |b| {
        b.iter(|| driver.step().unwrap())
    });
    g.finish();
}

fn benches(c: &mut Criterion) {
    bench_backend::<Autodiff<NdArray<f32>>>(c, "ndarray");
    bench_backend::<Autodiff<Flex>>(c, "flex");
}

criterion_group!(update, benches);
criterion_main!(update);
