//! numpy's default random generator, reproduced bit for bit.
//!
//! Gymnasium seeds an environment with
//! `np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))`. This module ports the
//! three pieces that matter for the classic-control resets:
//!
//! - [`seed_sequence_state`]: `SeedSequence(seed).generate_state(4, uint64)`;
//! - [`NumpyRng`]: PCG64 (the XSL-RR 128/64 variant numpy uses by default);
//! - [`NumpyRng::next_double`] and [`NumpyRng::uniform`]: numpy's `random()` and
//!   `uniform(low, high)`.
//!
//! Check values (from numpy 2.4): `SeedSequence(0)` gives
//! `0xdb2cd7e7b0f478be, 0xabf4641a2c71ba49, 0x20c6ed6d9d7b8d41, 0x2c4099de223c39d4`, and
//! `PCG64(SeedSequence(0))` outputs `0xa30febcfd9c2825f, 0x4510bdf882d9d721, …`.

use serde::{Deserialize, Serialize};

const INIT_A: u32 = 0x43b0_d7e5;
const MULT_A: u32 = 0x931e_8875;
const INIT_B: u32 = 0x8b51_f9dd;
const MULT_B: u32 = 0x58f3_8ded;
const MIX_MULT_L: u32 = 0xca01_f9dd;
const MIX_MULT_R: u32 = 0x4973_f715;
const XSHIFT: u32 = 16;
const POOL_SIZE: usize = 4;

/// `hashmix` of numpy's `SeedSequence`; `hash_const` is carried from call to call.
fn hashmix(value: u32, hash_const: &mut u32) -> u32 {
    let mut value = value ^ *hash_const;
    *hash_const = hash_const.wrapping_mul(MULT_A);
    value = value.wrapping_mul(*hash_const);
    value ^ (value >> XSHIFT)
}

/// `mix` of numpy's `SeedSequence`.
fn mix(x: u32, y: u32) -> u32 {
    let r = MIX_MULT_L
        .wrapping_mul(x)
        .wrapping_sub(MIX_MULT_R.wrapping_mul(y));
    r ^ (r >> XSHIFT)
}

/// `np.random.SeedSequence(seed).generate_state(4, np.uint64)`.
pub fn seed_sequence_state(seed: u64) -> [u64; 4] {
    // The entropy is the integer split into little-endian 32-bit words; 0 is the single word [0].
    let entropy: Vec<u32> = if seed >> 32 == 0 {
        vec![seed as u32]
    } else {
        vec![seed as u32, (seed >> 32) as u32]
    };

    let mut pool = [0u32; POOL_SIZE];
    let mut hash_const = INIT_A;
    for (i, slot) in pool.iter_mut().enumerate() {
        *slot = hashmix(entropy.get(i).copied().unwrap_or(0), &mut hash_const);
    }
    for src in 0..POOL_SIZE {
        for dst in 0..POOL_SIZE {
            if src != dst {
                let hashed = hashmix(pool[src], &mut hash_const);
                pool[dst] = mix(pool[dst], hashed);
            }
        }
    }
    for &word in entropy.iter().skip(POOL_SIZE) {
        for slot in pool.iter_mut() {
            *slot = mix(*slot, hashmix(word, &mut hash_const));
        }
    }

    let mut words = [0u32; 2 * 4];
    let mut hash_b = INIT_B;
    for (i, w) in words.iter_mut().enumerate() {
        let mut v = pool[i % POOL_SIZE] ^ hash_b;
        hash_b = hash_b.wrapping_mul(MULT_B);
        v = v.wrapping_mul(hash_b);
        *w = v ^ (v >> XSHIFT);
    }
    std::array::from_fn(|k| u64::from(words[2 * k]) | (u64::from(words[2 * k + 1]) << 32))
}

const PCG_MULT: u128 = 0x2360_ED05_1FC6_5DA4_4385_DF64_9FCC_F645;

/// numpy's `PCG64` bit generator (XSL-RR output), seeded through `SeedSequence`.
///
/// Serialisable (the 128-bit words as hex strings, which every JSON reader keeps exact), so a
/// checkpoint can carry an environment's generator and continue it exactly.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct NumpyRng {
    #[serde(with = "hex128")]
    state: u128,
    #[serde(with = "hex128")]
    inc: u128,
}

/// u128 as a `0x…` hex string.
mod hex128 {
    use serde::{Deserialize, Deserializer, Serializer, de::Error};

    pub fn serialize<S: Serializer>(v: &u128, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&format!("{v:#034x}"))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<u128, D::Error> {
        let text = String::deserialize(d)?;
        let digits = text
            .strip_prefix("0x")
            .ok_or_else(|| D::Error::custom("expected a 0x-prefixed hex string"))?;
        u128::from_str_radix(digits, 16).map_err(D::Error::custom)
    }
}

impl NumpyRng {
    /// `PCG64(SeedSequence(seed))`, as `env.reset(seed=seed)` builds it.
    pub fn from_seed(seed: u64) -> Self {
        let s = seed_sequence_state(seed);
        let initstate = (u128::from(s[0]) << 64) | u128::from(s[1]);
        let initseq = (u128::from(s[2]) << 64) | u128::from(s[3]);
        let mut rng = NumpyRng {
            state: 0,
            inc: (initseq << 1) | 1,
        };
        rng.step();
        rng.state = rng.state.wrapping_add(initstate);
        rng.step();
        rng
    }

    fn step(&mut self) {
        self.state = self.state.wrapping_mul(PCG_MULT).wrapping_add(self.inc);
    }

    /// Next 64-bit output: advance, then XSL-RR of the new state.
    pub fn next_u64(&mut self) -> u64 {
        self.step();
        let rot = (self.state >> 122) as u32;
        let xored = ((self.state >> 64) as u64) ^ (self.state as u64);
        xored.rotate_right(rot)
    }

    /// numpy's `random()`: 53 random bits scaled into [0, 1).
    pub fn next_double(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// numpy's `uniform(low, high)`: `low + (high - low) * random()`.
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        let width = high - low;
        low + width * self.next_double()
    }

    /// numpy's `uniform(low, high, size=N)`: N sequential draws, `high - low` formed once.
    pub fn uniform_array<const N: usize>(&mut self, low: f64, high: f64) -> [f64; N] {
        let width = high - low;
        std::array::from_fn(|_| low + width * self.next_double())
    }
}

/// `rand`'s interface, so that `rand`'s distributions can draw from the numpy-compatible
/// stream: `next_u64` is exactly [`NumpyRng::next_u64`] (the same state, the same bits);
/// `next_u32` is the high half of the next 64-bit output (numpy's own 32-bit draws buffer the
/// other half, which this generator does not keep); `fill_bytes` is rand's, from those two.
impl rand::RngCore for NumpyRng {
    fn next_u32(&mut self) -> u32 {
        (NumpyRng::next_u64(self) >> 32) as u32
    }

    fn next_u64(&mut self) -> u64 {
        NumpyRng::next_u64(self)
    }

    fn fill_bytes(&mut self, dst: &mut [u8]) {
        rand::rand_core::impls::fill_bytes_via_next(self, dst);
    }
}

/// Seeded as numpy seeds it: the seed is a 64-bit integer (little-endian bytes), and
/// `seed_from_u64(s)` is `NumpyRng::from_seed(s)`, `PCG64(SeedSequence(s))`.
impl rand::SeedableRng for NumpyRng {
    type Seed = [u8; 8];

    fn from_seed(seed: [u8; 8]) -> Self {
        NumpyRng::from_seed(u64::from_le_bytes(seed))
    }

    fn seed_from_u64(state: u64) -> Self {
        NumpyRng::from_seed(state)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_sequence_zero_matches_numpy() {
        assert_eq!(
            seed_sequence_state(0),
            [
                0xdb2c_d7e7_b0f4_78be,
                0xabf4_641a_2c71_ba49,
                0x20c6_ed6d_9d7b_8d41,
                0x2c40_99de_223c_39d4
            ]
        );
    }

    #[test]
    fn rand_draws_from_the_same_stream() {
        use rand::{Rng, RngCore, SeedableRng};
        // RngCore's next_u64 is numpy's raw output (the golden values below)
        let mut r = <NumpyRng as SeedableRng>::seed_from_u64(0);
        assert_eq!(RngCore::next_u64(&mut r), 0xa30f_ebcf_d9c2_825f);
        assert_eq!(r, {
            let mut n = NumpyRng::from_seed(0);
            n.next_u64();
            n
        });
        assert_eq!(
            <NumpyRng as SeedableRng>::from_seed(7u64.to_le_bytes()),
            NumpyRng::from_seed(7)
        );
        // next_u32 is the high half; fill_bytes the little-endian outputs (rand's own filling:
        // whole 64-bit outputs, then a 32-bit one for the last four bytes)
        let mut a = NumpyRng::from_seed(3);
        let mut b = NumpyRng::from_seed(3);
        assert_eq!(a.next_u32(), (b.next_u64() >> 32) as u32);
        let mut bytes = [0u8; 12];
        a.fill_bytes(&mut bytes);
        let x = b.next_u64().to_le_bytes();
        let y = ((b.next_u64() >> 32) as u32).to_le_bytes();
        assert_eq!(bytes[..8], x);
        assert_eq!(bytes[8..], y);
        // rand's distributions work on it, reproducibly
        let draws = |seed| {
            let mut r = NumpyRng::from_seed(seed);
            (0..5)
                .map(|_| r.random_range(0..100u32))
                .collect::<Vec<_>>()
        };
        assert_eq!(draws(11), draws(11));
        assert_ne!(draws(11), draws(12));
        assert!(draws(11).iter().all(|&d| d < 100));
    }

    #[test]
    fn pcg64_seed_zero_matches_numpy() {
        let mut rng = NumpyRng::from_seed(0);
        assert_eq!(rng.next_u64(), 0xa30f_ebcf_d9c2_825f);
        assert_eq!(rng.next_u64(), 0x4510_bdf8_82d9_d721);
        assert_eq!(rng.next_u64(), 0x0a7d_3da9_4ecd_e8b8);
    }

    #[test]
    fn cartpole_reset_draws_for_seed_zero() {
        let mut rng = NumpyRng::from_seed(0);
        let s: [f64; 4] = rng.uniform_array(-0.05, 0.05);
        assert_eq!(
            s,
            [
                0.013696168732145436,
                -0.02302132862361297,
                -0.045902647606380534,
                -0.04834723644714709
            ]
        );
    }
}
