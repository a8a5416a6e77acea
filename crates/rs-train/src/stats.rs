//! Summary statistics of a sample of test returns.
//!
//! Conventions (`../shared/spec/algorithm.md` §6), for returns x_1..x_n sorted ascending as
//! x_(1) ≤ … ≤ x_(n) and level p (0.1):
//!
//! - VaR_p = x_(⌈p·n⌉), the lower p-quantile (the smallest return when p·n ≤ 1);
//! - CVaR_p = (x_(1) + … + x_(k) + (p·n − k)·x_(k+1)) / (p·n) with k = ⌊p·n⌋: the mean of the
//!   worst p·n returns with a fractional weight on the boundary sample (the exact
//!   Rockafellar–Uryasev estimator); p·n < 1 gives the minimum;
//! - the 90% confidence interval of the mean uses the normal approximation,
//!   mean ± 1.6449·s/√n with the sample standard deviation s (n − 1 in the denominator);
//! - across seeds (few values), [`bootstrap_ci`] gives the percentile bootstrap interval and
//!   [`iqm`] the interquartile mean (the mean of the middle 50%, fractional weights at the
//!   cuts).

use serde::{Deserialize, Serialize};

/// z for a two-sided 90% interval.
const Z90: f64 = 1.644_853_626_951_472_2;

/// The summary of one sample of returns.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Sample size.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation.
    pub std: f64,
    /// Lower end of the 90% confidence interval of the mean (normal approximation).
    pub ci90_low: f64,
    /// Upper end of the 90% confidence interval of the mean.
    pub ci90_high: f64,
    /// CVaR at 10%.
    pub cvar10: f64,
    /// VaR at 10%.
    pub var10: f64,
    /// Minimum.
    pub min: f64,
    /// Maximum.
    pub max: f64,
}

/// CVaR_p of `x` (see the module documentation). `x` must not be empty.
pub fn cvar(x: &[f64], p: f64) -> f64 {
    let s = sorted(x);
    let m = p * s.len() as f64;
    if m <= 1.0 {
        return s[0];
    }
    let k = m.floor() as usize;
    let head: f64 = s[..k].iter().sum();
    let frac = m - k as f64;
    let boundary = if frac > 0.0 { frac * s[k] } else { 0.0 };
    (head + boundary) / m
}

/// VaR_p of `x`: the ⌈p·n⌉-th smallest value. `x` must not be empty.
pub fn var(x: &[f64], p: f64) -> f64 {
    let s = sorted(x);
    let idx = ((p * s.len() as f64).ceil() as usize).clamp(1, s.len());
    s[idx - 1]
}

fn sorted(x: &[f64]) -> Vec<f64> {
    assert!(!x.is_empty(), "statistics of an empty sample");
    let mut s = x.to_vec();
    s.sort_by(f64::total_cmp);
    s
}

/// Every statistic of `x`. `x` must not be empty.
pub fn summarize(x: &[f64]) -> Summary {
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n as f64;
    let std = if n > 1 {
        (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    } else {
        0.0
    };
    let half = Z90 * std / (n as f64).sqrt();
    Summary {
        n,
        mean,
        std,
        ci90_low: mean - half,
        ci90_high: mean + half,
        cvar10: cvar(x, 0.1),
        var10: var(x, 0.1),
        min: x.iter().copied().fold(f64::INFINITY, f64::min),
        max: x.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    }
}

/// The interquartile mean: the mean of the sorted values between the 25% and 75% quantile
/// positions, value i (0-based) weighted by the overlap of [i, i+1) with [n/4, 3n/4].
/// `x` must not be empty.
pub fn iqm(x: &[f64]) -> f64 {
    let s = sorted(x);
    let n = s.len() as f64;
    let (lo, hi) = (0.25 * n, 0.75 * n);
    let total: f64 = s
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let w = (hi.min(i as f64 + 1.0) - lo.max(i as f64)).max(0.0);
            w * v
        })
        .sum();
    total / (hi - lo)
}

/// Resamples of the bootstrap intervals.
pub const BOOTSTRAP_RESAMPLES: usize = 10_000;

/// The 90% percentile-bootstrap interval of `stat` over `x` ([`BOOTSTRAP_RESAMPLES`]
/// resamples with replacement, SplitMix64 from `seed`; the 5% and 95% quantiles of the
/// resampled statistics, linearly interpolated). One value gives a zero-width interval.
/// `x` must not be empty.
pub fn bootstrap_ci(x: &[f64], stat: impl Fn(&[f64]) -> f64, seed: u64) -> (f64, f64) {
    assert!(!x.is_empty(), "statistics of an empty sample");
    let n = x.len();
    let mut rng = rs_agent::seeding::SplitMix64::new(seed);
    let mut resample = vec![0.0; n];
    let mut stats: Vec<f64> = (0..BOOTSTRAP_RESAMPLES)
        .map(|_| {
            for r in resample.iter_mut() {
                *r = x[(rng.next_u64() % n as u64) as usize];
            }
            stat(&resample)
        })
        .collect();
    stats.sort_by(f64::total_cmp);
    let q = |p: f64| {
        let pos = p * (stats.len() - 1) as f64;
        let (i, f) = (pos.floor() as usize, pos - pos.floor());
        let next = stats[(i + 1).min(stats.len() - 1)];
        stats[i] + f * (next - stats[i])
    };
    (q(0.05), q(0.95))
}

/// The mean of `x`. `x` must not be empty.
pub fn mean(x: &[f64]) -> f64 {
    assert!(!x.is_empty(), "statistics of an empty sample");
    x.iter().sum::<f64>() / x.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cvar_and_var_by_hand() {
        let ten: Vec<f64> = (1..=10).map(f64::from).collect();
        // p·n = 1: the single worst return.
        assert_eq!(cvar(&ten, 0.1), 1.0);
        assert_eq!(var(&ten, 0.1), 1.0);
        // p·n = 2: mean of the two worst.
        assert_eq!(cvar(&ten, 0.2), 1.5);
        // p·n = 0.5 < 1: the minimum.
        assert_eq!(cvar(&[5.0, 3.0, 9.0, 4.0, 7.0], 0.1), 3.0);
        // n = 15, p·n = 1.5: (x1 + 0.5·x2) / 1.5, unsorted input.
        let mut fifteen: Vec<f64> = (1..=15).map(|i| f64::from(i * 2)).collect();
        fifteen.reverse();
        assert_eq!(cvar(&fifteen, 0.1), (2.0 + 0.5 * 4.0) / 1.5);
        assert_eq!(var(&fifteen, 0.1), 4.0);
    }

    #[test]
    fn summary_by_hand() {
        let s = summarize(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(s.mean, 2.5);
        let sd = (5.0f64 / 3.0).sqrt();
        assert!((s.std - sd).abs() < 1e-15);
        assert!((s.ci90_high - (2.5 + Z90 * sd / 2.0)).abs() < 1e-12);
        assert_eq!((s.min, s.max), (1.0, 4.0));
        assert_eq!(s.cvar10, 1.0);
    }

    #[test]
    fn iqm_by_hand() {
        // n = 4: the middle two.
        assert_eq!(iqm(&[10.0, 1.0, 3.0, 2.0]), 2.5);
        // n = 10: cuts at 2.5 and 7.5, so x3 and x8 get weight 1/2.
        let ten: Vec<f64> = (1..=10).map(f64::from).collect();
        assert_eq!(
            iqm(&ten),
            (0.5 * 3.0 + 4.0 + 5.0 + 6.0 + 7.0 + 0.5 * 8.0) / 5.0
        );
        // an outlier does not move it
        assert_eq!(iqm(&[1.0, 2.0, 3.0, 1000.0]), 2.5);
        assert_eq!(iqm(&[7.0]), 7.0);
    }

    #[test]
    fn bootstrap_interval_properties() {
        let x: Vec<f64> = (0..10).map(f64::from).collect();
        let (lo, hi) = bootstrap_ci(&x, mean, 1);
        // contains the mean, lies inside the range, reproducible, narrower than the range
        assert!(lo < 4.5 && 4.5 < hi && lo > 0.0 && hi < 9.0);
        assert_eq!((lo, hi), bootstrap_ci(&x, mean, 1));
        // close to the normal interval for this sample: 4.5 ± 1.645·3.03/√10 ≈ [2.92, 6.08]
        assert!(
            (lo - 2.92).abs() < 0.3 && (hi - 6.08).abs() < 0.3,
            "{lo} {hi}"
        );
        assert_eq!(bootstrap_ci(&[3.0], mean, 1), (3.0, 3.0));
        assert_eq!(bootstrap_ci(&[2.0, 2.0, 2.0], mean, 9), (2.0, 2.0));
    }
}
