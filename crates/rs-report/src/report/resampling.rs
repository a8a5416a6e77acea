//! The paired sign-flip test behind every claim, resampled until its verdict is decided, and the
//! interval it inverts to.
//!
//! For paired differences d_1..d_n a sign vector flips the set F of seeds (s_i = −1). Against a
//! shift δ the flipped sum Σ s_i(d_i − δ) is at least the observed Σ(d_i − δ) exactly when
//! Σ_{i∈F}(d_i − δ) ≤ 0, so with the flipped set's mean δ_F:
//!
//! - p_above(δ) ("the mean is above δ") = (1 + #{F : δ_F ≤ δ}) / (B + 1) over B random sign
//!   vectors, or #{F : δ_F ≤ δ} / 2ⁿ over all of them (the empty F always counts);
//! - p_below(δ) likewise with δ_F ≥ δ;
//! - the 90% interval [L, U] is the set of δ that neither one-sided test rejects at 0.05: L is
//!   an order statistic of the δ_F from below, U from above. The interval and the test are one
//!   method, so "supported" (p_above(0) < 0.05) is "L > 0" up to ties at a flipped sum of exactly
//!   zero.
//!
//! The Monte Carlo standard error of a p-value from B resamples is √(p(1 − p)/B). A p-value
//! within three of them of a threshold that decides a verdict is resampled further, the stream
//! continued, through [`LEVELS`]; where 2ⁿ ≤ [`EXACT_MAX`] every sign vector is enumerated
//! instead (no Monte Carlo error).

use rs_settings::seeding::SplitMix64;

/// The resample counts a test steps through: 9,999 first (the report's resolution before a
/// verdict is near), then ten and a hundred times more.
pub const LEVELS: [usize; 3] = [9_999, 99_999, 999_999];

/// The most sign vectors enumerated exactly (2ⁿ ≤ this: n ≤ 19).
pub const EXACT_MAX: usize = 1 << 19;

/// A p-value and its Monte Carlo standard error (0 for an exact one).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Pse {
    pub(crate) p: f64,
    pub(crate) se: f64,
}

impl Pse {
    /// Whether `threshold` lies within three standard errors of the p-value.
    pub(crate) fn near(self, threshold: f64) -> bool {
        self.se > 0.0 && (self.p - threshold).abs() < 3.0 * self.se
    }

    /// Times `k` (a Bonferroni factor or a Holm multiplier), not capped at 1 (so that "near
    /// the level" reads the multiple; a reported p is capped).
    pub(crate) fn times(self, k: f64) -> Pse {
        Pse {
            p: k * self.p,
            se: k * self.se,
        }
    }
}

/// The sign-flip test of one sample of paired differences, with every resample it has drawn.
#[derive(Debug, Clone)]
pub(crate) struct SignFlips {
    d: Vec<f64>,
    rng: SplitMix64,
    /// Per sign vector drawn: (Σ_{i∈F} d_i, |F|).
    flips: Vec<(f64, u32)>,
    exact: bool,
}

impl SignFlips {
    /// The test of `d` with its first [`LEVELS`] resamples (SplitMix64 from `seed`: the same
    /// sign vectors as [`crate::stats::sign_flip_p`]), or every sign vector where 2ⁿ is small.
    pub(crate) fn new(d: &[f64], seed: u64) -> Self {
        assert!(!d.is_empty(), "statistics of an empty sample");
        let mut t = SignFlips {
            d: d.to_vec(),
            rng: SplitMix64::new(seed),
            flips: Vec::new(),
            exact: d.len() < 63 && (1usize << d.len()) <= EXACT_MAX,
        };
        if t.exact {
            t.flips = (0..1u64 << d.len())
                .map(|mask| {
                    let flipped = (0..d.len()).filter(|i| mask >> i & 1 == 1);
                    let sum = flipped.clone().map(|i| d[i]).sum();
                    (sum, flipped.count() as u32)
                })
                .collect();
        } else {
            t.extend_to(LEVELS[0]);
        }
        t
    }

    /// Whether every sign vector was enumerated.
    pub(crate) fn exact(&self) -> bool {
        self.exact
    }

    /// The number of sign vectors behind the p-values (2ⁿ where exact).
    pub(crate) fn resamples(&self) -> usize {
        self.flips.len()
    }

    /// Draws sign vectors until there are `b` (a no-op where exact or already there).
    pub(crate) fn extend_to(&mut self, b: usize) {
        if self.exact {
            return;
        }
        let n = self.d.len();
        while self.flips.len() < b {
            let (mut sum, mut count, mut bits) = (0.0, 0u32, 0u64);
            for (i, v) in self.d.iter().enumerate() {
                if i % 64 == 0 {
                    bits = self.rng.next_u64();
                }
                // bit 0: the sign −1 (as `sign_flip_p` reads its bits)
                if bits & 1 == 0 {
                    sum += v;
                    count += 1;
                }
                bits >>= 1;
            }
            debug_assert!(count as usize <= n);
            self.flips.push((sum, count));
        }
    }

    /// The next level of [`LEVELS`] above the resamples drawn, if any (none where exact).
    pub(crate) fn next_level(&self) -> Option<usize> {
        if self.exact {
            return None;
        }
        LEVELS.iter().copied().find(|&b| b > self.flips.len())
    }

    fn p(&self, hits: usize) -> Pse {
        if self.exact {
            return Pse {
                p: hits as f64 / self.flips.len() as f64,
                se: 0.0,
            };
        }
        let b = self.flips.len() as f64;
        let p = (1 + hits) as f64 / (b + 1.0);
        Pse {
            p,
            se: (p * (1.0 - p) / b).sqrt(),
        }
    }

    /// The one-sided p-values (mean above `shift`, mean below `shift`), each with its Monte
    /// Carlo standard error. A flipped sum within 1e-9·Σ|d_i − shift| of zero is a tie and
    /// counts on both sides (the tolerance of [`crate::stats::sign_flip_p`]).
    pub(crate) fn tails(&self, shift: f64) -> (Pse, Pse) {
        let eps = 1e-9
            * self
                .d
                .iter()
                .map(|v| (v - shift).abs())
                .sum::<f64>()
                .max(1e-300);
        let (mut above, mut below) = (0usize, 0usize);
        for &(sum, count) in &self.flips {
            let x = sum - f64::from(count) * shift;
            above += usize::from(x <= eps / 2.0);
            below += usize::from(x >= -eps / 2.0);
        }
        (self.p(above), self.p(below))
    }

    /// The 90% interval of the mean difference that inverts the two one-sided tests at level
    /// `alpha` each: [L, U] with p_above(δ) < alpha exactly for δ < L and p_below(δ) < alpha
    /// exactly for δ > U; `None` where too few seeds let the test reject any shift.
    pub(crate) fn interval(&self, alpha: f64) -> Option<(f64, f64)> {
        let (offset, denominator) = if self.exact {
            (0.0, self.flips.len() as f64)
        } else {
            (1.0, self.flips.len() as f64 + 1.0)
        };
        // the largest count c with (offset + c)/denominator < alpha
        let limit = (alpha * denominator - offset).ceil() - 1.0;
        let empty = self.flips.iter().filter(|f| f.1 == 0).count() as f64;
        let mut means: Vec<f64> = self
            .flips
            .iter()
            .filter(|f| f.1 > 0)
            .map(|&(sum, count)| sum / f64::from(count))
            .collect();
        means.sort_by(f64::total_cmp);
        let k = limit - empty;
        if k < 0.0 || k as usize >= means.len() {
            return None;
        }
        let k = k as usize;
        Some((means[k], means[means.len() - 1 - k]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_level_is_the_reports_old_test() {
        // The same sign vectors and counts as `stats::sign_flip_p`, at every shift.
        let d: Vec<f64> = (0..40).map(|i| f64::from(i % 7) - 2.5).collect();
        let t = SignFlips::new(&d, 42);
        assert_eq!(t.resamples(), LEVELS[0]);
        for shift in [-1.0, 0.0, 0.5, 3.0] {
            let (a, b) = t.tails(shift);
            assert_eq!(
                (a.p, b.p),
                crate::stats::sign_flip_p(&d, shift, 42),
                "{shift}"
            );
        }
    }

    #[test]
    fn exact_enumeration_by_hand() {
        // d = (1, 2, 3): the 8 flipped sets' sums 0,1,2,3,3,4,5,6; p_above(0) counts the
        // flipped sums Σ_F d ≤ 0: only the empty set, 1/8. p_below(0) = 8/8.
        let t = SignFlips::new(&[1.0, 2.0, 3.0], 1);
        assert!(t.exact());
        assert_eq!(t.resamples(), 8);
        let (a, b) = t.tails(0.0);
        assert_eq!((a.p, a.se, b.p), (0.125, 0.0, 1.0));
        // At δ = 2 (the mean) d − 2 = (−1, 0, 1): Σ_F ≤ 0 for ∅, {1}, {2}, {1,2}, {1,3},
        // {1,2,3} → 6/8; Σ_F ≥ 0 for ∅, {2}, {3}, {2,3}, {1,3}, {1,2,3} → 6/8.
        let (a, b) = t.tails(2.0);
        assert_eq!((a.p, b.p), (0.75, 0.75));
        assert_eq!(t.next_level(), None);
    }

    #[test]
    fn the_interval_inverts_the_test() {
        let d: Vec<f64> = (0..30).map(|i| f64::from(i % 9) * 1.5 - 2.0).collect();
        let t = SignFlips::new(&d, 7);
        let (lo, hi) = t.interval(0.05).unwrap();
        assert!(lo < crate::stats::mean(&d) && crate::stats::mean(&d) < hi);
        // just inside the interval neither test rejects; just outside one does
        let step = 1e-6;
        assert!(t.tails(lo + step).0.p >= 0.05, "{lo}");
        assert!(t.tails(lo - step).0.p < 0.05, "{lo}");
        assert!(t.tails(hi - step).1.p >= 0.05, "{hi}");
        assert!(t.tails(hi + step).1.p < 0.05, "{hi}");
        // close to the Student-t interval for a sample this regular
        let (_, tlo, thi) = crate::stats::t_interval90(&d);
        assert!(
            (lo - tlo).abs() < 0.3 && (hi - thi).abs() < 0.3,
            "{lo} {hi} {tlo} {thi}"
        );
        // the same for an exact test
        let small = [3.0, -1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0];
        let e = SignFlips::new(&small, 1);
        let (lo, hi) = e.interval(0.05).unwrap();
        // two seeds: 4 sign vectors, no shift is ever rejected at 5%
        assert_eq!(SignFlips::new(&[1.0, 2.0], 1).interval(0.05), None);
        assert!(e.tails(lo + step).0.p >= 0.05 && e.tails(lo - step).0.p < 0.05);
        assert!(e.tails(hi - step).1.p >= 0.05 && e.tails(hi + step).1.p < 0.05);
    }

    #[test]
    fn resampling_continues_the_stream_and_shrinks_the_error() {
        let d: Vec<f64> = (0..40).map(|i| f64::from(i % 5) - 1.7).collect();
        let mut t = SignFlips::new(&d, 3);
        let first = t.flips.clone();
        let se = t.tails(0.0).0.se;
        assert_eq!(t.next_level(), Some(LEVELS[1]));
        t.extend_to(LEVELS[1]);
        assert_eq!(&t.flips[..first.len()], &first[..]);
        assert!(t.tails(0.0).0.se < se / 3.0);
        // near: within three standard errors of the threshold
        let p = Pse {
            p: 0.051,
            se: 0.001,
        };
        assert!(p.near(0.05) && !p.near(0.06) && !Pse { p: 0.05, se: 0.0 }.near(0.05));
        assert_eq!(
            p.times(2.0),
            Pse {
                p: 0.102,
                se: 0.002
            }
        );
    }
}
