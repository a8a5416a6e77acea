//! Judging the registered claims ([`super::claims::claim_table`]): each paired comparison once,
//! its sign-flip test resampled until no verdict, raw or Holm-adjusted, sits within Monte Carlo
//! error of the level, the interval that inverts the same test, and what a reader needs to weigh
//! the verdict (the verdict without the most extreme seeds, the power of an equivalence test,
//! whether an effect of the declared size is ruled out).
//!
//! Holm runs over each family's claims *and* their contraries together (2m hypotheses). A p-value
//! is resampled further ([`super::resampling::LEVELS`]) while it, or its Holm multiple k·p, lies
//! within three Monte Carlo standard errors of [`ALPHA`]; a verdict still within them at the last
//! level is [`UNDECIDED`].

use super::analysis::{AcrossSeeds, ConfigResult};
use super::claims::{ALPHA, Claim, ClaimSpec, Kind, Metric, claim_table, sesoi};
use super::resampling::{Pse, SignFlips};
use crate::experiment::Preset;
use crate::stats;
use rs_envs::EnvKind;

/// The verdict of a claim whose p-value stays within three Monte Carlo standard errors of the
/// level after the most resamples.
pub const UNDECIDED: &str = "undecided at the Monte Carlo resolution";

/// Bootstrap resample counts of the pooled-CVaR10 claims, stepped through like
/// [`super::resampling::LEVELS`].
pub const POOLED_LEVELS: [usize; 3] = [1_000, 10_000, 100_000];

/// A test that gives a claim's and its contrary's p-value and can draw more resamples.
pub(crate) trait Resampled {
    /// (p of the claim, p of its contrary), each with its Monte Carlo standard error.
    fn pair(&self) -> (Pse, Pse);
    /// The next resample count, if it can go on.
    fn next_level(&self) -> Option<usize>;
    /// Draws resamples until there are `b`.
    fn extend_to(&mut self, b: usize);
    /// Resamples behind the p-values.
    fn resamples(&self) -> usize;
}

/// A claim's and its contrary's p-values of `kind` from `tails(shift)`, the one-sided p-values
/// (above, below) against `shift`. "Equivalent": inside ±M needs both one-sided tests (the
/// larger p); beyond it is either of two (Bonferroni: twice the smaller).
pub(crate) fn kind_tails(kind: Kind, tails: impl Fn(f64) -> (Pse, Pse)) -> (Pse, Pse) {
    match kind {
        Kind::Better => tails(0.0),
        Kind::Equivalent(m) => {
            let ((above_lo, below_lo), (above_hi, below_hi)) = (tails(-m), tails(m));
            let inside = if above_lo.p >= below_hi.p {
                above_lo
            } else {
                below_hi
            };
            let beyond = if above_hi.p <= below_lo.p {
                above_hi
            } else {
                below_lo
            };
            (inside, beyond.times(2.0))
        }
        Kind::NotAbove(m) => {
            let (above, below) = tails(m);
            (below, above)
        }
    }
}

/// A paired claim's sign-flip test.
pub(crate) struct PairedTest {
    pub(crate) flips: SignFlips,
    pub(crate) kind: Kind,
}

impl Resampled for PairedTest {
    fn pair(&self) -> (Pse, Pse) {
        kind_tails(self.kind, |shift| self.flips.tails(shift))
    }
    fn next_level(&self) -> Option<usize> {
        self.flips.next_level()
    }
    fn extend_to(&mut self, b: usize) {
        self.flips.extend_to(b);
    }
    fn resamples(&self) -> usize {
        self.flips.resamples()
    }
}

/// The verdict of a claim from its p-value and its contrary's, "undecided" where the one that
/// decides it is within Monte Carlo error of the level.
pub(crate) fn decided_verdict(claim: Pse, contrary: Pse) -> &'static str {
    if claim.near(ALPHA) {
        UNDECIDED
    } else if claim.p < ALPHA {
        "supported"
    } else if contrary.near(ALPHA) {
        UNDECIDED
    } else if contrary.p < ALPHA {
        "contradicted"
    } else {
        "not shown"
    }
}

/// Holm's step-down adjustment with Monte Carlo errors: each hypothesis's adjusted value is the
/// running maximum of (m − rank)·p over the sorted p-values, uncapped (so that "near the level"
/// reads the multiple, not the cap), with the standard error of the term that sets it.
pub(crate) fn holm_with_se(p: &[Pse]) -> Vec<Pse> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| p[a].p.total_cmp(&p[b].p));
    let mut adjusted = vec![Pse { p: 0.0, se: 0.0 }; m];
    let mut running = Pse { p: 0.0, se: 0.0 };
    for (rank, &i) in order.iter().enumerate() {
        let term = p[i].times((m - rank) as f64);
        if term.p > running.p {
            running = term;
        }
        adjusted[i] = running;
    }
    adjusted
}

/// What one family's adjustment decided for one claim.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Decision {
    pub(crate) claim: Pse,
    pub(crate) contrary: Pse,
    pub(crate) holm: Pse,
    pub(crate) holm_contrary: Pse,
    pub(crate) resamples: usize,
}

impl Decision {
    pub(crate) fn verdict(&self) -> &'static str {
        decided_verdict(self.claim, self.contrary)
    }
    pub(crate) fn holm_verdict(&self) -> &'static str {
        decided_verdict(self.holm, self.holm_contrary)
    }

    /// Its p-values (capped at 1), Monte Carlo error, resamples and both verdicts, into
    /// `claim`.
    pub(crate) fn record(&self, claim: &mut Claim) {
        claim.p = Some(self.claim.p.min(1.0));
        claim.p_contrary = Some(self.contrary.p.min(1.0));
        claim.mc_se = Some(self.claim.se);
        claim.resamples = Some(self.resamples as u64);
        claim.p_holm = Some(self.holm.p.min(1.0));
        claim.verdict = self.verdict().to_string();
        claim.holm_verdict = self.holm_verdict().to_string();
    }
}

/// Holm over a family's claims and contraries together, drawing more resamples for every test
/// with a p-value, raw or as its Holm multiple, within three standard errors of [`ALPHA`],
/// until none is or none can go on.
pub(crate) fn decide(tests: &mut [&mut dyn Resampled]) -> Vec<Decision> {
    let m = tests.len();
    loop {
        let pairs: Vec<(Pse, Pse)> = tests.iter().map(|t| t.pair()).collect();
        let all: Vec<Pse> = pairs
            .iter()
            .map(|p| p.0)
            .chain(pairs.iter().map(|p| p.1))
            .collect();
        let adjusted = holm_with_se(&all);
        let mut order: Vec<usize> = (0..2 * m).collect();
        order.sort_by(|&a, &b| all[a].p.total_cmp(&all[b].p));
        let mut near = vec![false; m];
        for (rank, &h) in order.iter().enumerate() {
            let multiple = all[h].times((2 * m - rank) as f64);
            if all[h].near(ALPHA) || multiple.near(ALPHA) || adjusted[h].near(ALPHA) {
                near[h % m] = true;
            }
        }
        let mut grew = false;
        for (j, t) in tests.iter_mut().enumerate() {
            if near[j]
                && let Some(b) = t.next_level()
            {
                t.extend_to(b);
                grew = true;
            }
        }
        if !grew {
            return (0..m)
                .map(|j| Decision {
                    claim: pairs[j].0,
                    contrary: pairs[j].1,
                    holm: adjusted[j],
                    holm_contrary: adjusted[m + j],
                    resamples: tests[j].resamples(),
                })
                .collect();
        }
    }
}

/// The paired differences a − b on `metric`, seed by seed (both on the evaluation seeds).
pub(crate) fn paired(a: &ConfigResult, b: &ConfigResult, metric: Metric) -> Vec<f64> {
    a.per_seed
        .iter()
        .zip(&b.per_seed)
        .map(|(x, y)| {
            assert_eq!(x.0, y.0, "paired by seed");
            metric.of(x) - metric.of(y)
        })
        .collect()
}

/// The minimum detectable effect of a paired sample `d` (80% power, one-sided level
/// [`ALPHA`]): (t(1 − α, n − 1) + t(0.80, n − 1))·s/√n; `None` below two seeds.
pub(crate) fn mde(d: &[f64]) -> Option<f64> {
    let s = stats::summarize(d);
    if s.n < 2 {
        return None;
    }
    let df = (s.n - 1) as f64;
    Some(
        (stats::t_quantile(1.0 - ALPHA, df) + stats::t_quantile(0.80, df)) * s.std
            / (s.n as f64).sqrt(),
    )
}

/// The power of a claim of no difference at a true difference of 0, with the sample's standard
/// deviation (Student-t approximation), and the seeds that 80% power would need (normal
/// approximation): for "learns like" (±M, two one-sided tests) 2·T(M/se − t₀.₉₅) − 1 and
/// ((z₀.₉₅ + z₀.₉₀)·s/M)²; for "does not improve" (below +M) T(M/se − t₀.₉₅) and
/// ((z₀.₉₅ + z₀.₈₀)·s/M)². `None` below two seeds or for a claim of a difference.
pub(crate) fn equivalence_power(d: &[f64], kind: Kind) -> Option<(f64, u64)> {
    let s = stats::summarize(d);
    if s.n < 2 {
        return None;
    }
    let df = (s.n - 1) as f64;
    let se = s.std / (s.n as f64).sqrt();
    let t95 = stats::t_quantile(1.0 - ALPHA, df);
    let z = |q: f64| stats::t_quantile(q, 1e6);
    let (power, z_power, m) = match kind {
        Kind::Better => return None,
        Kind::Equivalent(m) => (
            (2.0 * stats::t_cdf(m / se - t95, df) - 1.0).max(0.0),
            z(0.90),
            m,
        ),
        Kind::NotAbove(m) => (stats::t_cdf(m / se - t95, df), z(0.80), m),
    };
    let needed = ((z(1.0 - ALPHA) + z_power) * s.std / m)
        .powi(2)
        .ceil()
        .max(2.0);
    Some((power, needed as u64))
}

/// The unadjusted verdict of `d` without its `k` differences of largest magnitude (the seeds a
/// collapse drives), from the first resampling level (a sensitivity check, not resampled
/// further): `None` where fewer than three seeds would remain.
fn without_extremes(d: &[f64], kind: Kind, k: usize, seed: u64) -> Option<String> {
    if d.len() < k + 3 {
        return None;
    }
    let mut order: Vec<usize> = (0..d.len()).collect();
    order.sort_by(|&a, &b| d[b].abs().total_cmp(&d[a].abs()).then(a.cmp(&b)));
    let mut kept: Vec<usize> = order[k..].to_vec();
    kept.sort_unstable();
    let rest: Vec<f64> = kept.iter().map(|&i| d[i]).collect();
    let test = PairedTest {
        flips: SignFlips::new(&rest, seed),
        kind,
    };
    let (p, c) = test.pair();
    Some(super::claims::verdict(p.p, c.p).to_string())
}

/// Whether a directional verdict and the test's interval disagree (they are one method, so only
/// a tie at a flipped sum of exactly zero can make them).
pub(crate) fn disagrees(verdict: &str, kind: Kind, (lo, hi): (f64, f64)) -> bool {
    let inside = |m: f64| lo > -m && hi < m;
    match (kind, verdict) {
        (Kind::Better, "supported") => lo <= 0.0,
        (Kind::Better, "contradicted") => hi >= 0.0,
        (Kind::Better, "not shown") => lo > 0.0 || hi < 0.0,
        (Kind::Equivalent(m), "supported") => !inside(m),
        (Kind::Equivalent(m), "not shown") => inside(m) || lo > m || hi < -m,
        (Kind::NotAbove(m), "supported") => hi >= m,
        (Kind::NotAbove(m), "contradicted") => lo <= m,
        (Kind::NotAbove(m), "not shown") => hi < m || lo > m,
        _ => false,
    }
}

/// What a resampler seed mixes into a claim's own seed (0 for the report's own, 0).
pub(crate) fn resampler_mix(resampler_seed: u64) -> u64 {
    resampler_seed.wrapping_mul(0x9e37_79b9_7f4a_7c15)
}

/// A lowercase slug of `s`: letters and digits kept, every other run one `-`.
pub(crate) fn slug(s: &str) -> String {
    let mut out = String::new();
    for c in s.chars() {
        if c.is_ascii_alphanumeric() || c == '.' || c == '+' {
            out.push(c.to_ascii_lowercase());
        } else if !out.ends_with('-') && !out.is_empty() {
            out.push('-');
        }
    }
    out.trim_end_matches('-').to_string()
}

/// A claim's id: its family, its two sides, its metric and its form, as slugs.
pub(crate) fn claim_id(spec: &ClaimSpec) -> String {
    let side = |(p, l): &(Preset, String)| format!("{}.{}", p.name(), l);
    let kind = match spec.kind() {
        Kind::Better => "better".to_string(),
        Kind::Equivalent(m) => format!("within{m}"),
        Kind::NotAbove(m) => format!("notabove{m}"),
    };
    format!(
        "{}/{}-vs-{}/{}/{kind}",
        slug(spec.family()),
        side(spec.a()),
        side(spec.b()),
        slug(&format!("{:?}", spec.metric())),
    )
}

/// A claim as registered, before its data are read.
pub(crate) fn registered(spec: &ClaimSpec) -> Claim {
    let what = spec.metric().what();
    Claim {
        id: claim_id(spec),
        family: spec.family().to_string(),
        claim: spec.claim().to_string(),
        learner: spec.learner().to_string(),
        beta: spec.beta(),
        metric: what.to_string(),
        baseline: spec.baseline().to_string(),
        comparison: what.to_string(),
        margin: match spec.kind() {
            Kind::Equivalent(m) | Kind::NotAbove(m) => Some(m),
            Kind::Better => None,
        },
        verdict: "not run".into(),
        holm_verdict: "not run".into(),
        ..Claim::default()
    }
}

/// Judge every row of [`claim_table`] on `configs` with sign-flip seeds mixed with
/// `resampler_seed` (0: the report's own): the paired (same evaluation seed) difference, its
/// p-values and verdicts, Holm within each family over each distinct comparison once (a claim on
/// the same data as an earlier one of its family is `duplicate_of` it and takes its numbers);
/// "not run" when a configuration is missing.
pub(crate) fn claims(configs: &[ConfigResult], resampler_seed: u64) -> Vec<Claim> {
    let find = |(preset, label): &(Preset, String)| {
        configs
            .iter()
            .find(|c| c.preset == *preset && c.label == *label)
    };
    let specs = claim_table();
    let mut out: Vec<Claim> = specs.iter().map(registered).collect();
    let mut tests: Vec<Option<(PairedTest, Vec<f64>, EnvKind)>> = Vec::with_capacity(specs.len());
    let mut seen: Vec<(String, usize)> = Vec::new();
    for (i, spec) in specs.iter().enumerate() {
        let (Some(a), Some(b)) = (find(spec.a()), find(spec.b())) else {
            tests.push(None);
            continue;
        };
        let d = paired(a, b, spec.metric());
        out[i].comparison = format!("{}: {}", spec.metric().what(), compared(a, b));
        // the same data: same family, same form, same per-seed values on both sides
        let values = |c: &ConfigResult| -> Vec<u64> {
            c.per_seed
                .iter()
                .flat_map(|s| [s.0, spec.metric().of(s).to_bits()])
                .collect()
        };
        let key = format!(
            "{}|{:?}|{:?}|{:?}|{:?}",
            spec.family(),
            spec.kind(),
            spec.metric(),
            values(a),
            values(b)
        );
        if let Some((_, first)) = seen.iter().find(|(k, _)| *k == key) {
            out[i].duplicate_of = Some(out[*first].id.clone());
            tests.push(None);
            continue;
        }
        seen.push((key, i));
        // Seeded by what is compared, so one comparison in two families has one p-value.
        let seed = spec.comparison_seed() ^ resampler_mix(resampler_seed);
        let test = PairedTest {
            flips: SignFlips::new(&d, seed),
            kind: spec.kind(),
        };
        tests.push(Some((test, d, a.env)));
    }
    let mut families: Vec<String> = specs.iter().map(|s| s.family().to_string()).collect();
    families.dedup();
    for family in families {
        let members: Vec<usize> = (0..specs.len())
            .filter(|&i| specs[i].family() == family && tests[i].is_some())
            .collect();
        let mut family_tests: Vec<&mut dyn Resampled> = Vec::new();
        for (i, t) in tests.iter_mut().enumerate() {
            if let Some((t, _, _)) = t.as_mut().filter(|_| members.contains(&i)) {
                family_tests.push(t);
            }
        }
        let decisions = decide(&mut family_tests);
        for (&i, decision) in members.iter().zip(decisions) {
            let (test, d, env) = tests[i].take().expect("a member has a test");
            fill(&mut out[i], &specs[i], env, &test, &d, &decision);
        }
    }
    // a duplicate takes the numbers of the claim it repeats (same family, earlier)
    for i in 0..out.len() {
        if let Some(first) = out[i].duplicate_of.clone() {
            let j = out
                .iter()
                .position(|c| c.id == first)
                .expect("an earlier claim");
            let (id, claim, baseline) = (
                out[i].id.clone(),
                out[i].claim.clone(),
                out[i].baseline.clone(),
            );
            out[i] = Claim {
                id,
                claim,
                baseline,
                duplicate_of: Some(first),
                ..out[j].clone()
            };
        }
    }
    out
}

/// Everything a judged paired claim records.
fn fill(
    claim: &mut Claim,
    spec: &ClaimSpec,
    env: EnvKind,
    test: &PairedTest,
    d: &[f64],
    decision: &Decision,
) {
    let (mean, lo, hi) = stats::t_interval90(d);
    claim.difference = Some(AcrossSeeds {
        mean,
        iqm: stats::iqm(d),
        ci90: (lo, hi),
    });
    let interval = test.flips.interval(ALPHA);
    decision.record(claim);
    claim.exact = test.flips.exact();
    claim.interval = interval;
    claim.interval_disagrees =
        interval.is_some_and(|iv| disagrees(&claim.verdict, spec.kind(), iv));
    let seed = spec.comparison_seed();
    claim.without_extremes = (1..=2)
        .filter_map(|k| without_extremes(d, spec.kind(), k, seed))
        .collect();
    match spec.kind() {
        Kind::Better => {
            claim.mde = mde(d);
            claim.sesoi = Some(sesoi(env, spec.metric()));
            claim.sesoi_ruled_out = claim.sesoi.map(|s| interval.is_some_and(|(_, hi)| hi < s));
        }
        kind => {
            if let Some((power, seeds)) = equivalence_power(d, kind) {
                claim.power = Some(power);
                claim.seeds_for_power = Some(seeds);
            }
        }
    }
}

/// "preset label − preset label", the comparison a claim makes.
pub(crate) fn compared(a: &ConfigResult, b: &ConfigResult) -> String {
    format!(
        "{} {} − {} {}",
        a.preset.name(),
        a.label,
        b.preset.name(),
        b.label
    )
}

#[cfg(test)]
mod tests;
