use super::*;

fn test_of(d: &[f64], kind: Kind, seed: u64) -> PairedTest {
    PairedTest {
        flips: SignFlips::new(d, seed),
        kind,
    }
}

#[test]
fn the_equivalence_contrary_takes_the_factor_two() {
    // Beyond +M is shown strongly (p_above(M) tiny) while below −M is not: the contrary
    // is 2·min, the claim max.
    let big: Vec<f64> = (0..30).map(|i| 40.0 + f64::from(i % 3)).collect();
    let t = test_of(&big, Kind::Equivalent(10.0), 1);
    let (inside, beyond) = t.pair();
    let (above_hi, _) = t.flips.tails(10.0);
    assert_eq!(beyond.p, 2.0 * above_hi.p);
    assert!(inside.p > 0.9, "{inside:?}");
}

#[test]
fn holm_with_errors_by_hand() {
    // p = 0.01, 0.02, 0.5 (m = 3): 0.03, max(0.03, 0.04) = 0.04, 0.5; the 0.02's error
    // doubles with it and the 0.01's carries to no other.
    let p = [
        Pse { p: 0.02, se: 0.001 },
        Pse { p: 0.01, se: 0.002 },
        Pse { p: 0.5, se: 0.0 },
    ];
    let adj = holm_with_se(&p);
    assert!((adj[1].p - 0.03).abs() < 1e-15 && (adj[1].se - 0.006).abs() < 1e-15);
    assert!((adj[0].p - 0.04).abs() < 1e-15 && (adj[0].se - 0.002).abs() < 1e-15);
    assert_eq!(adj[2].p, 0.5);
    // uncapped for the nearness check: 2·0.7 = 1.4, and the running maximum keeps it
    let adj = holm_with_se(&[Pse { p: 0.7, se: 0.0 }, Pse { p: 0.8, se: 0.0 }]);
    assert!((adj[0].p - 1.4).abs() < 1e-12 && (adj[1].p - 1.4).abs() < 1e-12);
}

/// A p-value near 0.05 is resampled until it is decided or the levels run out; one far
/// from it is not.
#[test]
fn a_near_verdict_is_resampled_and_a_clear_one_is_not() {
    // n = 40 differences tuned so that p_above(0) is about 0.05; and a clear one.
    let near: Vec<f64> = (0..40)
        .map(|i| if i % 2 == 0 { 10.0 } else { -10.0 } + 2.69)
        .collect();
    let clear: Vec<f64> = (0..40).map(|i| 5.0 + f64::from(i % 3)).collect();
    let mut a = test_of(&near, Kind::Better, 11);
    let p0 = a.pair().0;
    assert!(p0.near(ALPHA) || (p0.p - ALPHA).abs() < 0.02, "{p0:?}");
    let mut b = test_of(&clear, Kind::Better, 12);
    let decisions = decide(&mut [&mut a, &mut b]);
    assert_eq!(decisions[1].resamples, 9_999);
    let d = decisions[0];
    assert!(d.resamples > 9_999, "{d:?}");
    // decided, or undecided only at the last level
    if d.verdict() == UNDECIDED || d.holm_verdict() == UNDECIDED {
        assert_eq!(d.resamples, 999_999);
    }
}

/// The claims' verdicts do not depend on the resampler's seed: fifty synthetic paired
/// samples spread over effects from none to clear, judged with two resampler seeds.
#[test]
fn verdicts_do_not_depend_on_the_resampler_seed() {
    let verdicts = |resampler: u64| -> Vec<(String, String)> {
        let mut tests: Vec<PairedTest> = (0..50)
            .map(|k| {
                let shift = f64::from(k) * 0.12;
                let d: Vec<f64> = (0..60)
                    .map(|i| shift + if i % 3 == 0 { 9.0 } else { -4.5 } + f64::from(i % 7) - 3.0)
                    .collect();
                test_of(&d, Kind::Better, (1000 + u64::from(k as u32)) ^ resampler)
            })
            .collect();
        let mut refs: Vec<&mut dyn Resampled> =
            tests.iter_mut().map(|t| t as &mut dyn Resampled).collect();
        decide(&mut refs)
            .iter()
            .map(|d| (d.verdict().to_string(), d.holm_verdict().to_string()))
            .collect()
    };
    let (one, two) = (verdicts(1), verdicts(2));
    let decided = |v: &[(String, String)]| v.iter().filter(|(a, _)| a != UNDECIDED).count();
    assert!(decided(&one) >= 45, "{one:?}");
    for (x, y) in one.iter().zip(&two) {
        // equal, or one of them undecided at the resolution
        assert!(
            x == y || [&x.0, &x.1, &y.0, &y.1].contains(&&UNDECIDED.to_string()),
            "{x:?} {y:?}"
        );
    }
    assert!(one.iter().any(|v| v.0 == "supported") && one.iter().any(|v| v.0 == "not shown"));
}

#[test]
fn without_the_extreme_seed_a_collapse_driven_verdict_goes() {
    // 29 differences whose own sign-flip p is about 0.077 and one collapse of
    // −150, which halves it (its sign dominates every flipped sum): contradicted with the
    // collapse, not shown without it.
    let mut d: Vec<f64> = (0..29)
        .map(|i| if i % 2 == 0 { 3.0 } else { -3.0 } - 0.95)
        .collect();
    d.push(-150.0);
    let t = test_of(&d, Kind::Better, 5);
    let (p, c) = t.pair();
    assert_eq!(decided_verdict(p, c), "contradicted");
    assert_eq!(
        without_extremes(&d, Kind::Better, 1, 5).as_deref(),
        Some("not shown")
    );
    assert_eq!(without_extremes(&[1.0, 2.0, 3.0], Kind::Better, 1, 5), None);
}

#[test]
fn equivalence_power_by_hand() {
    // n = 30, s = 40.68 (±40 alternating), M = 10: se = 7.43, M/se = 1.346,
    // t(0.95, 29) = 1.699: T(−0.353, 29) ≈ 0.363 → 2·0.363 − 1 < 0 → 0; seeds for 80%:
    // ((1.6449 + 1.2816)·40.68/10)² = 141.7 → 142.
    let d: Vec<f64> = (0..30)
        .map(|i| if i % 2 == 0 { 40.0 } else { -40.0 })
        .collect();
    let (power, seeds) = equivalence_power(&d, Kind::Equivalent(10.0)).unwrap();
    assert_eq!(power, 0.0);
    assert_eq!(seeds, 142);
    // one-sided: T(−0.353, 29) ≈ 0.363; ((1.6449 + 0.8416)·40.68/10)² = 102.3 → 103
    let (power, seeds) = equivalence_power(&d, Kind::NotAbove(10.0)).unwrap();
    assert!((power - 0.363).abs() < 0.005, "{power}");
    assert_eq!(seeds, 103);
    assert_eq!(equivalence_power(&d, Kind::Better), None);
}

#[test]
fn interval_and_verdict_agreement() {
    assert!(!disagrees("supported", Kind::Better, (0.5, 3.0)));
    assert!(disagrees("supported", Kind::Better, (-0.5, 3.0)));
    assert!(!disagrees(
        "not shown",
        Kind::Equivalent(10.0),
        (-12.0, 3.0)
    ));
    assert!(disagrees("not shown", Kind::Equivalent(10.0), (-2.0, 3.0)));
    assert!(!disagrees("supported", Kind::NotAbove(10.0), (-40.0, 3.0)));
    assert_eq!(
        slug("Cart-Pole · default · every β"),
        "cart-pole-default-every"
    );
}
