//! Summary statistics of a sample of test returns.
//!
//! Conventions (`docs/algorithm.md` §5), for returns x_1..x_n sorted ascending as
//! x_(1) ≤ … ≤ x_(n) and level p (0.1):
//!
//! - VaR_p = inf{r : F(r) > p} with F the empirical distribution function (the paper's
//!   definition) = x_(⌊p·n⌋+1) (for n = 1,000 and p = 0.1 the 101st smallest return);
//! - CVaR_p = (x_(1) + … + x_(k) + (p·n − k)·x_(k+1)) / (p·n) with k = ⌊p·n⌋: the mean of the
//!   worst p·n returns with a fractional weight on the boundary sample (the exact
//!   Rockafellar–Uryasev estimator); p·n < 1 gives the minimum;
//! - the 90% confidence interval of the mean uses the normal approximation,
//!   mean ± 1.6449·s/√n with the sample standard deviation s (n − 1 in the denominator);
//! - across seeds (few values), [`bootstrap_ci`] gives the percentile bootstrap interval and
//!   [`iqm`] the interquartile mean (the mean of the middle 50%, fractional weights at the
//!   cuts).

pub use rs_settings::stats::{Summary, Z90, cvar, sorted, summarize, var};

/// The published code's pooled CVaR_p: the mean of every value at or below the p-quantile of
/// `x` (numpy's default, linear interpolation between order statistics at (n−1)·p), ties
/// included. `x` (all seeds' test returns together) must not be empty.
pub fn pooled_cvar(x: &[f64], p: f64) -> f64 {
    let s = sorted(x);
    let h = (s.len() - 1) as f64 * p;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(s.len() - 1);
    let q = s[lo] + (h - lo as f64) * (s[hi] - s[lo]);
    let tail: Vec<f64> = s.iter().copied().take_while(|&v| v <= q).collect();
    mean(&tail)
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

/// The bootstrap distribution of `stat` over `x`, sorted: [`BOOTSTRAP_RESAMPLES`] resamples
/// with replacement, SplitMix64 from `seed`. `x` must not be empty.
pub fn bootstrap_stats(x: &[f64], stat: impl Fn(&[f64]) -> f64, seed: u64) -> Vec<f64> {
    assert!(!x.is_empty(), "statistics of an empty sample");
    let n = x.len();
    let mut rng = rs_settings::seeding::SplitMix64::new(seed);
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
    stats
}

/// The 90% percentile-bootstrap interval of `stat` over `x` (the 5% and 95% quantiles of
/// [`bootstrap_stats`], linearly interpolated). One value gives a zero-width interval.
/// `x` must not be empty.
pub fn bootstrap_ci(x: &[f64], stat: impl Fn(&[f64]) -> f64, seed: u64) -> (f64, f64) {
    interval90(&bootstrap_stats(x, stat, seed))
}

/// The 5% and 95% quantiles of a sorted bootstrap distribution.
pub fn interval90(stats: &[f64]) -> (f64, f64) {
    let q = |p: f64| {
        let pos = p * (stats.len() - 1) as f64;
        let (i, f) = (pos.floor() as usize, pos - pos.floor());
        let next = stats[(i + 1).min(stats.len() - 1)];
        stats[i] + f * (next - stats[i])
    };
    (q(0.05), q(0.95))
}

/// The one-sided bootstrap p-value of "the statistic lies above `threshold`" from a bootstrap
/// distribution: (1 + #{resamples ≤ threshold}) / (B + 1), the percentile bootstrap's
/// counterpart of its interval (p < 0.05 where the 90% interval's lower end is above
/// `threshold`, up to the +1).
pub fn p_above(stats: &[f64], threshold: f64) -> f64 {
    let at_or_below = stats.iter().filter(|&&s| s <= threshold).count();
    (1 + at_or_below) as f64 / (1 + stats.len()) as f64
}

/// Like [`p_above`], for "the statistic lies below `threshold`".
pub fn p_below(stats: &[f64], threshold: f64) -> f64 {
    let at_or_above = stats.iter().filter(|&&s| s >= threshold).count();
    (1 + at_or_above) as f64 / (1 + stats.len()) as f64
}

/// Random sign flips of the paired sign-flip test.
pub const SIGN_FLIPS: usize = 9_999;

/// The paired sign-flip permutation test of H0: the differences `d` are symmetric about
/// `shift`. Returns the one-sided p-values (p of "the mean is above `shift`", p of "below"):
/// with x = d − shift and T = Σx, (1 + #{Σ sᵢxᵢ ≥ T}) / (B + 1) and (1 + #{Σ sᵢxᵢ ≤ T}) /
/// (B + 1) over B = [`SIGN_FLIPS`] random sign vectors s (SplitMix64 from `seed`). Its level
/// holds for any n under the null's symmetry, which a paired difference of exchangeable
/// seeds has. `d` must not be empty.
pub fn sign_flip_p(d: &[f64], shift: f64, seed: u64) -> (f64, f64) {
    assert!(!d.is_empty(), "statistics of an empty sample");
    let x: Vec<f64> = d.iter().map(|v| v - shift).collect();
    let t: f64 = x.iter().sum();
    // a tolerance for ties reached through another order of additions
    let eps = 1e-9 * x.iter().map(|v| v.abs()).sum::<f64>().max(1e-300);
    let mut rng = rs_settings::seeding::SplitMix64::new(seed);
    let (mut above, mut below) = (0usize, 0usize);
    for _ in 0..SIGN_FLIPS {
        let mut sum = 0.0;
        let mut bits = 0u64;
        for (i, v) in x.iter().enumerate() {
            if i % 64 == 0 {
                bits = rng.next_u64();
            }
            sum += if bits & 1 == 1 { *v } else { -*v };
            bits >>= 1;
        }
        above += usize::from(sum >= t - eps);
        below += usize::from(sum <= t + eps);
    }
    let b = (SIGN_FLIPS + 1) as f64;
    ((1 + above) as f64 / b, (1 + below) as f64 / b)
}

/// The 90% Wilson interval of a proportion k/n.
pub fn wilson90(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let z = 1.644_853_626_951_472_2f64;
    let (n, p) = (n as f64, k as f64 / n as f64);
    let centre = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
    let half = z / (1.0 + z * z / n) * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// P(X ≥ k) for X ~ Binomial(n, p), 0 < p < 1, summed term by term.
pub fn binomial_at_least(n: usize, k: usize, p: f64) -> f64 {
    (k..=n).map(|i| binomial_pmf(n, i, p)).sum::<f64>().min(1.0)
}

/// P(X ≤ k) for X ~ Binomial(n, p).
pub fn binomial_at_most(n: usize, k: usize, p: f64) -> f64 {
    (0..=k.min(n))
        .map(|i| binomial_pmf(n, i, p))
        .sum::<f64>()
        .min(1.0)
}

/// P(X = i) for X ~ Binomial(n, p), through ln Γ.
pub fn binomial_pmf(n: usize, i: usize, p: f64) -> f64 {
    let (n, i) = (n as f64, i as f64);
    let ln_choose = ln_gamma(n + 1.0) - ln_gamma(i + 1.0) - ln_gamma(n - i + 1.0);
    (ln_choose + i * p.ln() + (n - i) * (1.0 - p).ln()).exp()
}

/// Holm's step-down adjustment of a family of p-values (same order as given):
/// the i-th smallest becomes max over j ≤ i of min(1, (m − j + 1)·p_(j)).
pub fn holm(p: &[f64]) -> Vec<f64> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| p[a].total_cmp(&p[b]));
    let mut adjusted = vec![0.0; m];
    let mut running = 0.0f64;
    for (rank, &i) in order.iter().enumerate() {
        running = running.max(((m - rank) as f64 * p[i]).min(1.0));
        adjusted[i] = running;
    }
    adjusted
}

/// The mean of `x`. `x` must not be empty.
pub fn mean(x: &[f64]) -> f64 {
    assert!(!x.is_empty(), "statistics of an empty sample");
    x.iter().sum::<f64>() / x.len() as f64
}

/// ln Γ(x) for x > 0 (Lanczos, g = 7, 9 terms; relative error below 1e-13).
fn ln_gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + 7.5;
    let sum = C[1..]
        .iter()
        .enumerate()
        .fold(C[0], |acc, (i, c)| acc + c / (x + i as f64 + 1.0));
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

/// The regularized incomplete beta function I_x(a, b) (continued fraction, modified Lentz).
fn incomplete_beta(x: f64, a: f64, b: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    if x > (a + 1.0) / (a + b + 2.0) {
        return 1.0 - incomplete_beta(1.0 - x, b, a);
    }
    let front =
        (ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln()).exp() / a;
    let tiny = 1e-300;
    let (mut c, mut d) = (1.0, 1.0 - (a + b) * x / (a + 1.0));
    d = 1.0 / if d.abs() < tiny { tiny } else { d };
    let mut f = d;
    for m in 1..300 {
        let m = f64::from(m);
        for numerator in [
            m * (b - m) * x / ((a + 2.0 * m - 1.0) * (a + 2.0 * m)),
            -(a + m) * (a + b + m) * x / ((a + 2.0 * m) * (a + 2.0 * m + 1.0)),
        ] {
            d = 1.0 + numerator * d;
            d = 1.0 / if d.abs() < tiny { tiny } else { d };
            c = 1.0 + numerator / c;
            if c.abs() < tiny {
                c = tiny;
            }
            f *= c * d;
        }
        if (c * d - 1.0).abs() < 1e-15 {
            break;
        }
    }
    front * f
}

/// P(T ≤ t) for Student's t with `df` degrees of freedom.
pub fn t_cdf(t: f64, df: f64) -> f64 {
    let tail = 0.5 * incomplete_beta(df / (df + t * t), df / 2.0, 0.5);
    if t >= 0.0 { 1.0 - tail } else { tail }
}

/// The `q`-quantile of Student's t with `df` degrees of freedom (bisection on [`t_cdf`]).
pub fn t_quantile(q: f64, df: f64) -> f64 {
    let (mut lo, mut hi) = (-1e3, 1e3);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if t_cdf(mid, df) < q {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// (mean, low, high): the mean of `x` with its 90% Student-t interval,
/// mean ± t(0.95, n − 1)·s/√n (the mean alone for n = 1).
pub fn t_interval90(x: &[f64]) -> (f64, f64, f64) {
    let s = summarize(x);
    if s.n < 2 {
        return (s.mean, s.mean, s.mean);
    }
    let half = t_quantile(0.95, (s.n - 1) as f64) * s.std / (s.n as f64).sqrt();
    (s.mean, s.mean - half, s.mean + half)
}

/// Random relabellings of [`permutation_p`].
pub const RELABELLINGS: usize = 20_000;

/// The two-sided p-value of mean(a) − mean(b) under random relabelling of the pooled values
/// (two independent samples): (1 + #{|d*| ≥ |d|}) / (1 + [`RELABELLINGS`]), Fisher–Yates
/// shuffles from SplitMix64 `seed`. Both samples must be non-empty.
pub fn permutation_p(a: &[f64], b: &[f64], seed: u64) -> f64 {
    assert!(!a.is_empty() && !b.is_empty(), "two non-empty samples");
    let observed = (mean(a) - mean(b)).abs();
    let mut pooled: Vec<f64> = a.iter().chain(b).copied().collect();
    let n = a.len();
    let mut rng = rs_settings::seeding::SplitMix64::new(seed);
    let mut hits = 0usize;
    for _ in 0..RELABELLINGS {
        for i in (1..pooled.len()).rev() {
            let j = (rng.next_u64() % (i as u64 + 1)) as usize;
            pooled.swap(i, j);
        }
        let d = (mean(&pooled[..n]) - mean(&pooled[n..])).abs();
        if d >= observed - 1e-12 * observed.abs().max(1.0) {
            hits += 1;
        }
    }
    (hits + 1) as f64 / (RELABELLINGS + 1) as f64
}

#[cfg(test)]
mod tests {
    #[test]
    fn permutation_p_by_hand() {
        // Identical samples: every relabelling is at least as extreme, p = 1.
        assert_eq!(super::permutation_p(&[1.0, 1.0], &[1.0, 1.0], 3), 1.0);
        // 5 + 5 values fully separated: of the C(10, 5) = 252 labellings only 2 are as
        // extreme (the observed one and its mirror), so p ≈ 2/252 ≈ 0.0079.
        let p = super::permutation_p(
            &[10.0, 11.0, 12.0, 13.0, 14.0],
            &[0.0, 1.0, 2.0, 3.0, 4.0],
            3,
        );
        assert!((p - 2.0 / 252.0).abs() < 0.003, "{p}");
        // Overlapping samples of equal means: large p.
        let p = super::permutation_p(&[1.0, 3.0, 5.0], &[2.0, 3.0, 4.0], 3);
        assert!(p > 0.9, "{p}");
    }

    #[test]
    fn sign_flips_by_hand() {
        // All differences positive: only the identity (and nothing else) reaches T, so
        // p_above ≈ 1/(B + 1) + 2^-30·B and p_below = 1.
        let up = vec![1.0; 30];
        let (a, b) = super::sign_flip_p(&up, 0.0, 7);
        assert!(a < 2e-4 && b == 1.0, "{a} {b}");
        // Shifted by the mean they are all zero: every flip ties, both p-values are 1.
        let (a, b) = super::sign_flip_p(&up, 1.0, 7);
        assert_eq!((a, b), (1.0, 1.0));
        // n = 1: a sign vector flips it half the time, so p_above ≈ ½.
        let (a, _) = super::sign_flip_p(&[2.0], 0.0, 3);
        assert!((a - 0.5).abs() < 0.02, "{a}");
    }

    #[test]
    fn wilson_by_hand() {
        // k = 5, n = 10, z = 1.6449: centre 0.5, half z/(1 + z²/10)·sqrt(0.025 + z²/400)
        let (lo, hi) = wilson90(5, 10);
        assert!(
            (lo - 0.2693).abs() < 1e-3 && (hi - 0.7307).abs() < 1e-3,
            "{lo} {hi}"
        );
        assert_eq!(wilson90(0, 0), (0.0, 1.0));
        let (lo, hi) = wilson90(10, 10);
        assert!(hi == 1.0 && (lo - 0.7870).abs() < 1e-3, "{lo}");
    }

    #[test]
    fn binomial_tails_by_hand() {
        // P(X ≥ 9 | 10, ½) = (10 + 1)/1024; P(X ≤ 10 | 30, ½) = Σ_{i ≤ 10} C(30, i)/2^30
        assert!((super::binomial_at_least(10, 9, 0.5) - 11.0 / 1024.0).abs() < 1e-12);
        assert!((super::binomial_at_most(30, 10, 0.5) - 0.049_368_573_352_694_51).abs() < 1e-12);
        assert!((super::binomial_at_least(7, 0, 0.3) - 1.0).abs() < 1e-12);
        assert!((super::binomial_at_most(4, 4, 0.3) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn holm_by_hand() {
        // m = 4: sorted 0.01, 0.02, 0.03, 0.5 → 0.04, max(0.04, 0.06), max(0.06, 0.06), 0.5.
        let adj = holm(&[0.03, 0.5, 0.01, 0.02]);
        let want = [0.06, 0.5, 0.04, 0.06];
        for (a, w) in adj.iter().zip(want) {
            assert!((a - w).abs() < 1e-12, "{adj:?}");
        }
        // Capped at 1.
        assert_eq!(holm(&[0.6, 0.7]), vec![1.0, 1.0]);
    }

    #[test]
    fn bootstrap_p_values_count_the_resamples_beyond_the_threshold() {
        let dist: Vec<f64> = (0..99).map(f64::from).collect(); // B = 99
        // 5 of 99 are ≤ 4.0: p = 6/100.
        assert_eq!(p_above(&dist, 4.0), 0.06);
        assert_eq!(p_below(&dist, 94.0), 0.06);
        assert_eq!(p_above(&dist, -1.0), 0.01);
    }

    #[test]
    fn student_t_quantiles_match_tables() {
        // t(0.95, ν) from standard tables.
        for (df, t) in [
            (1.0, 6.313_751_5),
            (9.0, 1.833_113),
            (29.0, 1.699_127),
            (1e6, Z90),
        ] {
            assert!((t_quantile(0.95, df) - t).abs() < 1e-5, "df {df}");
        }
        assert!((t_cdf(0.0, 5.0) - 0.5).abs() < 1e-15);
        let (m, lo, hi) = t_interval90(&[1.0, 2.0, 3.0, 4.0]);
        let half = 2.353_363 * (5.0f64 / 3.0).sqrt() / 2.0;
        assert_eq!(m, 2.5);
        assert!((hi - m - half).abs() < 1e-5 && (m - lo - half).abs() < 1e-5);
    }

    use super::*;

    #[test]
    fn cvar_and_var_by_hand() {
        let ten: Vec<f64> = (1..=10).map(f64::from).collect();
        // p·n = 1: the single worst return.
        assert_eq!(cvar(&ten, 0.1), 1.0);
        // VaR = inf{r : F(r) > 0.1}: F(1) = 0.1 is not above 0.1, F(2) = 0.2 is.
        assert_eq!(var(&ten, 0.1), 2.0);
        // p·n = 2: mean of the two worst.
        assert_eq!(cvar(&ten, 0.2), 1.5);
        // p·n = 0.5 < 1: the minimum.
        assert_eq!(cvar(&[5.0, 3.0, 9.0, 4.0, 7.0], 0.1), 3.0);
        // n = 15, p·n = 1.5: (x1 + 0.5·x2) / 1.5, unsorted input.
        let mut fifteen: Vec<f64> = (1..=15).map(|i| f64::from(i * 2)).collect();
        fifteen.reverse();
        assert_eq!(cvar(&fifteen, 0.1), (2.0 + 0.5 * 4.0) / 1.5);
        assert_eq!(var(&fifteen, 0.1), 4.0);
        // n = 1,000 (the paper's test): the 101st smallest return.
        let thousand: Vec<f64> = (0..1000).rev().map(f64::from).collect();
        assert_eq!(var(&thousand, 0.1), 100.0);
    }

    #[test]
    fn pooled_cvar_by_hand() {
        // 1..=10: numpy's 10% quantile is 1 + 0.9·(2 − 1) = 1.9, so the tail is {1}.
        let ten: Vec<f64> = (1..=10).map(f64::from).collect();
        assert_eq!(pooled_cvar(&ten, 0.1), 1.0);
        // Ties at the quantile are all included: 0.1-quantile of [5, 5, 5, 5, 9] is 5, the
        // tail is the four 5s (the per-sample estimator would weigh half a 5).
        assert_eq!(pooled_cvar(&[9.0, 5.0, 5.0, 5.0, 5.0], 0.1), 5.0);
        // 1..=21: quantile at (21 − 1)·0.1 = 2 → 3; tail {1, 2, 3}, mean 2.
        let t: Vec<f64> = (1..=21).map(f64::from).collect();
        assert_eq!(pooled_cvar(&t, 0.1), 2.0);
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
