//! Steps per second of each environment with uniformly random actions, resetting whenever an
//! episode ends (the reset is inside the timed loop), as Gymnasium's own figure was measured.
//! `cargo bench -p rs-envs`; throughput is reported in elements (= environment steps) per second.

#![allow(missing_docs)] // criterion_group! generates undocumented items

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rs_envs::{Acrobot, AcrobotConfig, CartPole, CartPoleConfig, Env};
use std::hint::black_box;

const STEPS: u64 = 10_000;

/// A tiny xorshift for the actions, so the benchmark measures the environment.
fn actions(n: usize, num_actions: u64) -> Vec<usize> {
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x % num_actions) as usize
        })
        .collect()
}

fn run(env: &mut dyn Env, acts: &[usize]) -> f64 {
    let mut total = 0.0;
    env.reset(Some(0));
    for &a in acts {
        let s = env.step(a).unwrap();
        total += s.reward;
        if s.terminated || s.truncated {
            env.reset(None);
        }
    }
    total
}

fn bench_envs(c: &mut Criterion) {
    let mut g = c.benchmark_group("env_step");
    g.throughput(Throughput::Elements(STEPS));
    let cp_actions = actions(STEPS as usize, 2);
    let ac_actions = actions(STEPS as usize, 3);
    g.bench_function("cartpole_v1", |b| {
        let mut env = CartPole::new(CartPoleConfig::v1());
        b.iter(|| black_box(run(&mut env, black_box(&cp_actions))))
    });
    g.bench_function("acrobot_v1", |b| {
        let mut env = Acrobot::new(AcrobotConfig::default());
        b.iter(|| black_box(run(&mut env, black_box(&ac_actions))))
    });
    g.finish();
}

criterion_group!(benches, bench_envs);
criterion_main!(benches);
