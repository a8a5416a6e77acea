//! The paper's CVaR claims on the published code's estimand, the pooled CVaR10 (every seed's
//! test returns together, [`stats::pooled_cvar`]): the difference of the two sides' pooled
//! CVaR10, its 90% percentile interval and one-sided p-values from a paired bootstrap over
//! evaluation seeds that recomputes both pooled CVaRs on each resample, resampled further
//! ([`POOLED_LEVELS`]) while a p-value is within Monte Carlo error of the level, Holm over the
//! family's claims and contraries together.
//!
//! A resample's pooled CVaR10 is computed from per-seed histograms over the distinct returns
//! (episode returns are whole steps: at most a few hundred values), so a resample costs
//! seeds × values, not a sort of every test return.

use super::analysis::{AcrossSeeds, ConfigResult};
use super::claims::{Claim, ClaimSpec, Kind, Metric, claim_table};
use super::judge::{
    Decision, POOLED_LEVELS, Resampled, compared, decide, kind_tails, registered, resampler_mix,
};
use super::resampling::Pse;
use crate::experiment::Preset;
use crate::stats;
use rs_settings::seeding::SplitMix64;

/// The family of the paper's CVaR claims judged on its own estimand, the pooled CVaR10.
pub(crate) const POOLED_FAMILY: &str = "paper, pooled CVaR10 (the paper's estimand)";

/// Each seed's test returns as counts over the distinct values of both sides.
struct Histograms {
    /// The distinct returns, ascending.
    values: Vec<f64>,
    /// Per seed of side a, then of side b: the count of each value.
    a: Vec<Vec<u32>>,
    b: Vec<Vec<u32>>,
}

impl Histograms {
    fn new(ra: &[Vec<f64>], rb: &[Vec<f64>]) -> Self {
        let mut values: Vec<f64> = ra.iter().chain(rb).flatten().copied().collect();
        values.sort_by(f64::total_cmp);
        values.dedup();
        let counts = |r: &[Vec<f64>]| -> Vec<Vec<u32>> {
            r.iter()
                .map(|seed| {
                    let mut h = vec![0u32; values.len()];
                    for v in seed {
                        let i = values.partition_point(|x| x.total_cmp(v).is_lt());
                        h[i] += 1;
                    }
                    h
                })
                .collect()
        };
        let (a, b) = (counts(ra), counts(rb));
        Histograms { values, a, b }
    }

    /// The pooled CVaR10 of the seeds `idx` of one side: numpy's 10% quantile (linear
    /// interpolation at (N − 1)·0.1), then the mean of every return at or below it.
    fn pooled(&self, side: &[Vec<u32>], idx: &[usize], total: &mut [u64]) -> f64 {
        total.iter_mut().for_each(|t| *t = 0);
        for &i in idx {
            for (t, &c) in total.iter_mut().zip(&side[i]) {
                *t += u64::from(c);
            }
        }
        let n: u64 = total.iter().sum();
        let h = (n - 1) as f64 * 0.1;
        let lo = h.floor() as u64;
        let hi = (lo + 1).min(n - 1);
        // the values at order statistics lo and hi (0-based)
        let (mut seen, mut at_lo, mut at_hi) = (0u64, None, None);
        for (v, &c) in self.values.iter().zip(total.iter()) {
            seen += c;
            if at_lo.is_none() && seen > lo {
                at_lo = Some(*v);
            }
            if seen > hi {
                at_hi = Some(*v);
                break;
            }
        }
        let (s_lo, s_hi) = (at_lo.expect("n > lo"), at_hi.expect("n > hi"));
        let q = s_lo + (h - lo as f64) * (s_hi - s_lo);
        let (mut sum, mut count) = (0.0, 0u64);
        for (v, &c) in self.values.iter().zip(total.iter()) {
            if *v > q {
                break;
            }
            sum += v * c as f64;
            count += c;
        }
        sum / count as f64
    }
}

/// The paired bootstrap of one pooled claim.
struct PooledBootstrap {
    kind: Kind,
    hist: Histograms,
    rng: SplitMix64,
    /// The resamples' differences, in the order drawn.
    dist: Vec<f64>,
}

impl PooledBootstrap {
    fn seeds(&self) -> usize {
        self.hist.a.len()
    }

    fn difference(&self, idx: &[usize], total: &mut [u64]) -> f64 {
        self.hist.pooled(&self.hist.a, idx, total) - self.hist.pooled(&self.hist.b, idx, total)
    }

    fn p(&self, hits: usize) -> Pse {
        let b = self.dist.len() as f64;
        let p = (1 + hits) as f64 / (b + 1.0);
        Pse {
            p,
            se: (p * (1.0 - p) / b).sqrt(),
        }
    }
}

impl Resampled for PooledBootstrap {
    fn pair(&self) -> (Pse, Pse) {
        kind_tails(self.kind, |shift| {
            let below = self.dist.iter().filter(|&&s| s <= shift).count();
            let above = self.dist.iter().filter(|&&s| s >= shift).count();
            (self.p(below), self.p(above))
        })
    }

    fn next_level(&self) -> Option<usize> {
        POOLED_LEVELS.iter().copied().find(|&b| b > self.dist.len())
    }

    fn extend_to(&mut self, b: usize) {
        let n = self.seeds();
        let mut idx = vec![0usize; n];
        let mut total = vec![0u64; self.hist.values.len()];
        while self.dist.len() < b {
            for i in idx.iter_mut() {
                *i = (self.rng.next_u64() % n as u64) as usize;
            }
            let d = self.difference(&idx, &mut total);
            self.dist.push(d);
        }
    }

    fn resamples(&self) -> usize {
        self.dist.len()
    }
}

/// The pooled-CVaR10 twins of the paper family's CVaR claims, judged on every evaluation seed's
/// test returns (`returns(agent index)`).
pub(crate) fn pooled_claims(
    configs: &[ConfigResult],
    returns: &dyn Fn(usize) -> Vec<f64>,
    resampler_seed: u64,
) -> Vec<Claim> {
    let find = |(preset, label): &(Preset, String)| {
        configs
            .iter()
            .find(|c| c.preset == *preset && c.label == *label)
    };
    let table = claim_table();
    let paper = table
        .first()
        .map(|c| c.family().to_string())
        .unwrap_or_default();
    let specs: Vec<&ClaimSpec> = table
        .iter()
        .filter(|c| c.family() == paper && c.metric() == Metric::Cvar)
        .collect();
    let mut out: Vec<Claim> = Vec::new();
    let mut tests: Vec<(usize, PooledBootstrap, f64)> = Vec::new();
    for spec in specs {
        let registered = registered(spec);
        let mut claim = Claim {
            id: registered.id.replacen(
                &super::judge::slug(&paper),
                &super::judge::slug(POOLED_FAMILY),
                1,
            ),
            family: POOLED_FAMILY.into(),
            claim: format!("{} (pooled CVaR10)", spec.claim()),
            metric: "pooled test CVaR10".into(),
            comparison: "pooled test CVaR10".into(),
            ..registered
        };
        let sides = find(spec.a()).zip(find(spec.b()));
        let side =
            |c: &ConfigResult| -> Vec<Vec<f64>> { c.agents.iter().map(|&i| returns(i)).collect() };
        let Some((ra, rb, a, b)) = sides.map(|(a, b)| (side(a), side(b), a, b)) else {
            out.push(claim);
            continue;
        };
        let n = ra.len().min(rb.len());
        if n == 0 || ra.iter().chain(&rb).any(|r| r.is_empty()) {
            out.push(claim);
            continue;
        }
        claim.comparison = format!("pooled test CVaR10: {}", compared(a, b));
        let hist = Histograms::new(&ra[..n], &rb[..n]);
        let every: Vec<usize> = (0..n).collect();
        let mut total = vec![0u64; hist.values.len()];
        let mut test = PooledBootstrap {
            kind: spec.kind(),
            hist,
            rng: SplitMix64::new(spec.comparison_seed() ^ 0x9001 ^ resampler_mix(resampler_seed)),
            dist: Vec::new(),
        };
        let observed = test.difference(&every, &mut total);
        test.extend_to(POOLED_LEVELS[0]);
        tests.push((out.len(), test, observed));
        out.push(claim);
    }
    let mut refs: Vec<&mut dyn Resampled> = tests
        .iter_mut()
        .map(|(_, t, _)| t as &mut dyn Resampled)
        .collect();
    let decisions: Vec<Decision> = decide(&mut refs);
    for ((i, test, observed), decision) in tests.iter().zip(decisions) {
        let mut sorted = test.dist.clone();
        sorted.sort_by(f64::total_cmp);
        let interval = stats::interval90(&sorted);
        let c = &mut out[*i];
        c.difference = Some(AcrossSeeds {
            mean: *observed,
            iqm: *observed,
            ci90: interval,
        });
        c.interval = Some(interval);
        decision.record(c);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The histogram's pooled CVaR10 is `stats::pooled_cvar` of the seeds' returns together,
    /// resampled seeds repeated.
    #[test]
    fn the_histogram_gives_the_pooled_cvar() {
        let seeds: Vec<Vec<f64>> = (0..5)
            .map(|s| {
                (0..37)
                    .map(|i| f64::from((i * 7 + s * 13) % 23) - 5.0)
                    .collect()
            })
            .collect();
        let hist = Histograms::new(&seeds, &seeds);
        let mut total = vec![0u64; hist.values.len()];
        for idx in [
            vec![0, 1, 2, 3, 4],
            vec![4, 4, 0, 2, 2],
            vec![3, 3, 3, 3, 3],
        ] {
            let all: Vec<f64> = idx.iter().flat_map(|&i| seeds[i].clone()).collect();
            assert_eq!(
                hist.pooled(&hist.a, &idx, &mut total),
                stats::pooled_cvar(&all, 0.1),
                "{idx:?}"
            );
        }
    }
}
