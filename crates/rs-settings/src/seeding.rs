//! Per-agent random streams.
//!
//! Every random choice an agent makes flows from its own seed: its actor's and critic's initial
//! weights, its action sampling and its environment's resets each have a stream derived from
//! (agent seed, purpose). Nothing depends on the agent's position in a population or on the
//! population's size, which is what makes agent k of a population bit-identical to agent k
//! trained alone. The generator is numpy's PCG64 ([`rs_envs::NumpyRng`]): portable, fast and
//! serialisable into checkpoints.

use rs_envs::NumpyRng;

/// What a stream is used for; each purpose gets an unrelated stream from the same agent seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// Initial weights of the actor.
    ActorInit,
    /// Initial weights of the critic.
    CriticInit,
    /// Sampling actions from the policy during training.
    Actions,
    /// Sampling actions during evaluation rollouts.
    Evaluation,
}

impl Stream {
    fn tag(self) -> u64 {
        match self {
            Stream::ActorInit => 0x6163_746f_7269_6e69,
            Stream::CriticInit => 0x6372_6974_6963_696e,
            Stream::Actions => 0x6163_7469_6f6e_7321,
            Stream::Evaluation => 0x6576_616c_7561_7465,
        }
    }
}

/// SplitMix64's increment (the golden ratio in 64 bits).
const GOLDEN: u64 = 0x9e37_79b9_7f4a_7c15;

/// SplitMix64's output for state `z`: `z` advanced by one increment, then mixed (a bijection
/// of 64 bits).
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(GOLDEN);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The SplitMix64 generator: a small, fixed generator whose bits never change with a crate
/// version (the report's bootstrap resamples with it, so reports are reproducible).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator started at `seed`.
    pub fn new(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let out = splitmix64(self.state);
        self.state = self.state.wrapping_add(GOLDEN);
        out
    }
}

/// `rand`'s interface for [`SplitMix64`]: `next_u64` is [`SplitMix64::next_u64`], bit for bit.
impl rand::RngCore for SplitMix64 {
    fn next_u32(&mut self) -> u32 {
        (SplitMix64::next_u64(self) >> 32) as u32
    }

    fn next_u64(&mut self) -> u64 {
        SplitMix64::next_u64(self)
    }

    fn fill_bytes(&mut self, dst: &mut [u8]) {
        rand::rand_core::impls::fill_bytes_via_next(self, dst);
    }
}

/// Seeded by its 64-bit state (little-endian bytes); `seed_from_u64(s)` is `SplitMix64::new(s)`.
impl rand::SeedableRng for SplitMix64 {
    type Seed = [u8; 8];

    fn from_seed(seed: [u8; 8]) -> Self {
        SplitMix64::new(u64::from_le_bytes(seed))
    }

    fn seed_from_u64(state: u64) -> Self {
        SplitMix64::new(state)
    }
}

/// The seed of one of an agent's streams.
pub fn stream_seed(agent_seed: u64, stream: Stream) -> u64 {
    splitmix64(splitmix64(agent_seed) ^ stream.tag())
}

/// A fresh generator for one of an agent's streams.
pub fn stream(agent_seed: u64, stream: Stream) -> NumpyRng {
    NumpyRng::from_seed(stream_seed(agent_seed, stream))
}

/// Sample an index from a categorical distribution given by `probs` (need not sum to exactly
/// one): inverse CDF with one uniform draw, accumulated in f64.
pub fn sample_categorical(probs: &[f32], rng: &mut NumpyRng) -> usize {
    let total: f64 = probs.iter().map(|&p| f64::from(p)).sum();
    let u = rng.next_double() * total;
    let mut acc = 0.0;
    for (i, &p) in probs.iter().enumerate() {
        acc += f64::from(p);
        if u < acc {
            return i;
        }
    }
    // u landed on the rounding slack at the top: the last action with non-zero probability.
    probs
        .iter()
        .rposition(|&p| p > 0.0)
        .unwrap_or(probs.len() - 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_matches_its_reference_and_serves_rand() {
        use rand::{RngCore, SeedableRng};
        // The first outputs of SplitMix64 seeded with 0 (Vigna's splitmix64.c).
        let mut g = SplitMix64::new(0);
        assert_eq!(g.next_u64(), 0xe220_a839_7b1d_cdaf);
        assert_eq!(g.next_u64(), 0x6e78_9e6a_a1b9_65f4);
        let mut r = <SplitMix64 as SeedableRng>::seed_from_u64(0);
        assert_eq!(RngCore::next_u64(&mut r), 0xe220_a839_7b1d_cdaf);
        assert_eq!(r.next_u32(), 0x6e78_9e6a);
    }

    #[test]
    fn streams_differ_by_purpose_and_seed() {
        let a = stream_seed(0, Stream::Actions);
        assert_ne!(a, stream_seed(0, Stream::ActorInit));
        assert_ne!(a, stream_seed(1, Stream::Actions));
        assert_eq!(a, stream_seed(0, Stream::Actions));
    }

    #[test]
    fn categorical_frequencies() {
        let mut rng = stream(7, Stream::Actions);
        let probs = [0.2f32, 0.0, 0.8];
        let mut counts = [0usize; 3];
        for _ in 0..20_000 {
            counts[sample_categorical(&probs, &mut rng)] += 1;
        }
        assert_eq!(counts[1], 0);
        let f0 = counts[0] as f64 / 20_000.0;
        assert!((f0 - 0.2).abs() < 0.01, "{f0}");
    }
}
