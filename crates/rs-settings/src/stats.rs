//! Statistics of a sample of test returns, as the command line prints them.
//!
//! For returns x_1..x_n sorted ascending as x_(1) ≤ … ≤ x_(n) and level p (0.1):
//!
//! - VaR_p = inf{r : F(r) > p} with F the empirical distribution function (the paper's
//!   definition) = x_(⌊p·n⌋+1) (for n = 1,000 and p = 0.1 the 101st smallest return);
//! - CVaR_p = (x_(1) + … + x_(k) + (p·n − k)·x_(k+1)) / (p·n) with k = ⌊p·n⌋: the mean of the
//!   worst p·n returns with a fractional weight on the boundary sample (the exact
//!   Rockafellar–Uryasev estimator); p·n < 1 gives the minimum;
//! - the 90% confidence interval of the mean uses the normal approximation,
//!   mean ± 1.6449·s/√n with the sample standard deviation s (n − 1 in the denominator).

use serde::{Deserialize, Serialize};

/// z for a two-sided 90% interval.
pub const Z90: f64 = 1.644_853_626_951_472_2;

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

/// VaR_p of `x`: inf{r : F(r) > p}, the (⌊p·n⌋+1)-th smallest value. `x` must not be empty.
pub fn var(x: &[f64], p: f64) -> f64 {
    let s = sorted(x);
    let idx = ((p * s.len() as f64).floor() as usize).min(s.len() - 1);
    s[idx]
}

/// `x` sorted ascending (total order). `x` must not be empty.
pub fn sorted(x: &[f64]) -> Vec<f64> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_statistics_of_a_hand_computed_sample() {
        // sorted: 1 2 3 4 5 6 7 8 9 10 (n = 10; p·n = 1: CVaR and VaR are the minimum and
        // the 2nd smallest)
        let x = [7.0, 3.0, 10.0, 1.0, 5.0, 9.0, 2.0, 8.0, 4.0, 6.0];
        let s = summarize(&x);
        assert_eq!((s.n, s.mean, s.min, s.max), (10, 5.5, 1.0, 10.0));
        assert_eq!((s.cvar10, s.var10), (1.0, 2.0));
        let sd = (82.5f64 / 9.0).sqrt();
        assert!((s.std - sd).abs() < 1e-12);
        assert!((s.ci90_high - (5.5 + 1.644_853_626_951_472_2 * sd / 10f64.sqrt())).abs() < 1e-12);
        // p·n = 2.5 over 25 values 1..=25: (1 + 2 + 0.5·3) / 2.5
        let y: Vec<f64> = (1..=25).map(f64::from).collect();
        assert!((cvar(&y, 0.1) - 4.5 / 2.5).abs() < 1e-12);
        assert_eq!(var(&y, 0.1), 3.0);
    }
}
