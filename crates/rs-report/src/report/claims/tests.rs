use super::super::judge::mde;
use super::*;

#[test]
fn better_claims() {
    let up: Vec<f64> = (0..30).map(|i| 5.0 + f64::from(i % 3)).collect();
    let (p, c) = p_values(&up, Kind::Better, 1);
    assert_eq!(verdict(p, c), "supported");
    let down: Vec<f64> = up.iter().map(|x| -x).collect();
    let (p, c) = p_values(&down, Kind::Better, 1);
    assert_eq!(verdict(p, c), "contradicted");
    let noise: Vec<f64> = (0..30)
        .map(|i| if i % 2 == 0 { 3.0 } else { -3.0 })
        .collect();
    let (p, c) = p_values(&noise, Kind::Better, 1);
    assert_eq!(verdict(p, c), "not shown");
    assert!(p > 0.2 && c > 0.2);
}

#[test]
fn equivalence_needs_the_interval_inside_the_margin() {
    // Small differences around 0: shown inside ±10.
    let small: Vec<f64> = (0..30).map(|i| f64::from(i % 5) - 2.0).collect();
    let (p, c) = p_values(&small, Kind::Equivalent(10.0), 1);
    assert_eq!(verdict(p, c), "supported");
    // The report's old case: a wide interval around 0 (≈ [−50, 45]) is not evidence of
    // no difference.
    let wide: Vec<f64> = (0..10)
        .map(|i| if i % 2 == 0 { 120.0 } else { -125.0 })
        .collect();
    let (p, c) = p_values(&wide, Kind::Equivalent(10.0), 1);
    assert_eq!(verdict(p, c), "not shown");
    // A difference well beyond the margin contradicts it.
    let big: Vec<f64> = (0..30).map(|i| 40.0 + f64::from(i % 3)).collect();
    let (p, c) = p_values(&big, Kind::Equivalent(10.0), 1);
    assert_eq!(verdict(p, c), "contradicted");
}

#[test]
fn minimum_detectable_effect_by_hand() {
    // n = 30, s = 40 (Cart-Pole's paired sd of the training mean): t(0.95, 29) = 1.6991,
    // t(0.80, 29) = 0.8542, so (1.6991 + 0.8542)·40/√30 = 18.65.
    let d: Vec<f64> = (0..30)
        .map(|i| if i % 2 == 0 { 40.0 } else { -40.0 })
        .collect();
    let s = stats::summarize(&d).std;
    let want = (1.699_127 + 0.854_192) * s / 30f64.sqrt();
    assert!(
        (mde(&d).unwrap() - want).abs() < 1e-3,
        "{:?} {want}",
        mde(&d)
    );
    assert!((s - 40.68).abs() < 0.01, "{s}");
    assert_eq!(mde(&[1.0]), None);
}

#[test]
fn does_not_improve_is_one_sided() {
    // A large decrease is no improvement: supported, not contradicted.
    let down: Vec<f64> = (0..30).map(|i| -40.0 - f64::from(i % 3)).collect();
    let (p, c) = p_values(&down, Kind::NotAbove(10.0), 1);
    assert_eq!(verdict(p, c), "supported");
    // An increase well beyond the margin contradicts it.
    let up: Vec<f64> = (0..30).map(|i| 40.0 + f64::from(i % 3)).collect();
    let (p, c) = p_values(&up, Kind::NotAbove(10.0), 1);
    assert_eq!(verdict(p, c), "contradicted");
}

/// The level and power of a "better" verdict, by simulation: 2,000 paired samples of
/// n = 30 with zero mean difference, normal and bimodal like Cart-Pole's "200 or
/// collapse" (the difference of two independent such returns); "supported" at α = 0.05
/// must be declared at a rate in [0.035, 0.065]. Under a shift of half a standard
/// deviation the power must be within 4 points of the one-sided t-test's, 0.85 (the
/// normal approximation Φ(0.5·√30 − 1.645) gives 0.863).
#[test]
fn the_level_holds_and_the_power_is_the_tests() {
    let mut rng = rs_settings::seeding::SplitMix64::new(2024);
    let mut uniform = move || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
    let normal = |u: &mut dyn FnMut() -> f64| {
        // Box–Muller
        let (a, b) = (u().max(1e-300), u());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    };
    let rate = |make: &mut dyn FnMut() -> f64| -> f64 {
        let sims = 2000;
        let mut supported = 0;
        for k in 0..sims {
            let d: Vec<f64> = (0..30).map(|_| make()).collect();
            let (p, c) = p_values(&d, Kind::Better, 100 + k);
            supported += usize::from(verdict(p, c) == "supported");
        }
        supported as f64 / sims as f64
    };
    let cartpole = |u: &mut dyn FnMut() -> f64| {
        if u() < 0.7 { 200.0 } else { 10.0 + 20.0 * u() }
    };
    let level_normal = rate(&mut || normal(&mut uniform));
    let level_bimodal = rate(&mut || cartpole(&mut uniform) - cartpole(&mut uniform));
    let power = rate(&mut || 0.5 + normal(&mut uniform));
    println!("level: normal {level_normal}, bimodal {level_bimodal}; power {power}");
    assert!((0.035..=0.065).contains(&level_normal), "{level_normal}");
    assert!((0.035..=0.065).contains(&level_bimodal), "{level_bimodal}");
    assert!((power - 0.85).abs() <= 0.04, "{power}");
}

#[test]
fn holm_runs_over_both_directions() {
    // Two claims, p 0.02 and contrary 0.98; 0.03 and 0.97. Separately each direction's
    // family of two gives 0.04 and 0.04; in one family of four the smallest becomes
    // 4·0.02 = 0.08: not shown.
    let out = holm_both_ways(&[(0.02, 0.98), (0.03, 0.97)]);
    assert!((out[0].0 - 0.08).abs() < 1e-12, "{out:?}");
    assert_eq!(out[0].1, "not shown");
    // A very small p survives 2m = 4 (4·0.001 < 0.05).
    let out = holm_both_ways(&[(0.001, 0.999), (0.5, 0.5)]);
    assert_eq!(out[0].1, "supported");
}

#[test]
fn holm_can_withdraw_a_supported_verdict() {
    // p = 0.03 alone is supported; in a family of three with 0.03, 0.04, 0.2 its Holm
    // value is 3·0.03 = 0.09: not shown.
    assert_eq!(verdict(0.03, 0.97), "supported");
    let adj = stats::holm(&[0.03, 0.04, 0.2]);
    assert_eq!(verdict(adj[0], 1.0), "not shown");
    // while 0.001 in the same family survives (3·0.001 < 0.05)
    let adj = stats::holm(&[0.001, 0.04, 0.2]);
    assert_eq!(verdict(adj[0], 1.0), "supported");
}

#[test]
fn every_claim_names_configurations_of_the_presets() {
    let setups: Vec<_> = Preset::ALL
        .iter()
        .flat_map(|&p| crate::experiment::setups(p))
        .map(|s| (s.preset, s.label))
        .collect();
    let table = claim_table();
    for c in &table {
        assert!(setups.contains(&c.a), "{:?}", c.a);
        assert!(setups.contains(&c.b), "{:?}", c.b);
    }
    // 3 learners × 6 headline rows + 4 Fig. 2 rows (the same agents, and the tuned
    // 2,000-episode learner); 2 envs × 3 metrics of equivalence; 2 envs × 3 learners × 6 β
    // × 3 metrics × 2 baselines; 4 + 2 + 2 controls.
    assert_eq!(table.len(), 18 + 4 + 6 + 216 + 8);
}
