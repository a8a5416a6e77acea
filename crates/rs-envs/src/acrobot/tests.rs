use super::{MANTISSA, POW2_SHORTCUT, pow2};

/// A xorshift64 stream of test inputs.
fn xorshift(mut state: u64) -> impl FnMut() -> u64 {
    move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    }
}

/// `pow2` against libm's `pow(x, 2.0)`, bit for bit, on a million inputs from 2^-40 to 2^40
/// (uniform in the exponent, so every binade and every position in it) and on the states'
/// own range, among them the ~0.08% where `x*x` rounds otherwise.
#[test]
fn pow2_is_libms_pow() {
    let mut next = xorshift(0x9E37_79B9_7F4A_7C15);
    let (mut differs_from_product, mut n) = (0, 0);
    for i in 0..1_000_000 {
        let u = (next() >> 11) as f64 / (1u64 << 53) as f64;
        let sign = if next() & 1 == 0 { 1.0 } else { -1.0 };
        let x = if i % 2 == 0 {
            sign * (u * 80.0 - 40.0).exp2()
        } else {
            sign * u * 30.0
        };
        let want = x.powf(std::hint::black_box(2.0));
        assert_eq!(pow2(x).to_bits(), want.to_bits(), "x = {x:e}");
        differs_from_product += usize::from((x * x).to_bits() != want.to_bits());
        n += 1;
    }
    // the inputs include those where the shortcut must not be taken
    assert!(differs_from_product > 100, "{differs_from_product} of {n}");
    for x in [
        0.0,
        -0.0,
        1.0,
        2.0,
        0.5,
        f64::MIN_POSITIVE,
        1e-200,
        1e160,
        1e300,
    ] {
        let want = x.powf(std::hint::black_box(2.0));
        assert_eq!(pow2(x).to_bits(), want.to_bits(), "x = {x:e}");
    }
    assert!(pow2(f64::NAN).is_nan());
    assert_eq!(pow2(f64::INFINITY), f64::INFINITY);
    assert_eq!(pow2(f64::NEG_INFINITY), f64::INFINITY);
}

/// The band beside the shortcut's threshold, bit for bit: four million inputs (the states'
/// range and 2^-40 to 2^40) of which the ~12% with x² from 0.44 to 0.5 ULP from `x*x` are
/// checked against libm's pow. pow does return the other neighbour there, but not within
/// 0.49 ULP (its error bound leaves 0.4805): the threshold has room on both sides.
#[test]
fn pow2_near_midpoints() {
    let mut next = xorshift(0x2545_F491_4F6C_DD1D);
    let (mut checked, mut differs, mut closest) = (0, 0, 1.0f64);
    for i in 0..4_000_000 {
        let u = (next() >> 11) as f64 / (1u64 << 53) as f64;
        let x = if i % 2 == 0 {
            (u * 80.0 - 40.0).exp2()
        } else {
            u * 30.0
        };
        let hi = x * x;
        let ulp = f64::from_bits(hi.to_bits() & !MANTISSA) * f64::EPSILON;
        let distance = x.mul_add(x, -hi).abs() / ulp;
        if !(0.44..0.5).contains(&distance) {
            continue;
        }
        let want = x.powf(std::hint::black_box(2.0));
        assert_eq!(pow2(x).to_bits(), want.to_bits(), "x = {x:e}");
        checked += 1;
        if want.to_bits() != hi.to_bits() {
            differs += 1;
            closest = closest.min(distance);
        }
    }
    assert!(checked > 400_000, "{checked} inputs in the band");
    assert!(differs > 500, "{differs} inputs where pow is not x*x");
    assert!(
        closest > POW2_SHORTCUT + 0.01,
        "pow differs at {closest} ULP"
    );
}
