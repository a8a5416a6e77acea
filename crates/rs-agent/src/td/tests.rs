use super::loss_weights;
use crate::variant::SignRule;

#[test]
fn discount_weights_by_hand() {
    // γ = 0.99: t = 0 → 1, t = 3 → 0.99³ = 0.970299, t = 199 → 0.99^199 = 0.135333…;
    // agents without the weighting always 1.
    let w = loss_weights(&[0, 3, 199, 50], &[true, true, true, false], 0.99);
    assert_eq!(w, vec![1.0, 0.970_299, 0.99f64.powi(199) as f32, 1.0]);
    assert!((f64::from(w[2]) - 0.135_333).abs() < 1e-6);
}

#[test]
fn authors_sign_rule_by_hand() {
    // The mathematics: β itself.
    assert_eq!(SignRule::Beta.actor_scale(-0.01, true), -0.01);
    assert_eq!(SignRule::Beta.actor_scale(-0.001, false), -0.001);
    // The published code: |β|, negated for β < 0 only when rewards are negative
    // (Acrobot), so on Acrobot it agrees with β and on Cart-Pole it flips β < 0.
    assert_eq!(SignRule::AbsBeta.actor_scale(-0.01, true), -0.01);
    assert_eq!(SignRule::AbsBeta.actor_scale(-0.001, false), 0.001);
    assert_eq!(SignRule::AbsBeta.actor_scale(0.1, true), 0.1);
    assert_eq!(SignRule::AbsBeta.actor_scale(0.001, false), 0.001);
}
