//! numpy's float32 `sin` and `cos` on x86-64 with FMA, reimplemented from its description.
//!
//! numpy 2.x evaluates float32 sine and cosine with its own vector code, not the C library's:
//! Cody–Waite range reduction by three pieces of π/2, then minimax polynomials on
//! [-π/4, π/4], everything fused multiply-adds. Acrobot needs it for one thing only: the
//! observation right after a reset, when numpy holds the state as float32. Beyond
//! |x| = 71476.0625 (cosine) or 117435.992 (sine), numpy calls the C library's `cosf`/`sinf`,
//! and so does this module.
//!
//! The quadrant is `fma(x, 2/π, 1.5·2²³) − 1.5·2²³`: numpy's source writes a multiply and an
//! add, but its shipped binary contracts them into one FMA, and only the fused form matches it.

// Polynomial coefficients and reduction constants (hex-float literals written as bits).
const COS8: f32 = f32::from_bits(0x37cc_730b); // 0x1.98e616p-16
const COS6: f32 = f32::from_bits(0xbab6_036e); // -0x1.6c06dcp-10
const COS4: f32 = f32::from_bits(0x3d2a_aa9e); // 0x1.55553cp-05
const COS2: f32 = -0.5;
const SIN9: f32 = f32::from_bits(0x363e_9dde); // 0x1.7d3bbcp-19
const SIN7: f32 = f32::from_bits(0xb950_35dd); // -0x1.a06bbap-13
const SIN5: f32 = f32::from_bits(0x3c08_88cd); // 0x1.11119ap-07
const SIN3: f32 = f32::from_bits(0xbe2a_aaab); // -0x1.555556p-03
const TWO_OVER_PI: f32 = f32::from_bits(0x3f22_f983); // 0x1.45f306p-1
const PIO2_HIGH: f32 = f32::from_bits(0xbfc9_0fd8); // -0x1.921fb0p+00
const PIO2_MED: f32 = f32::from_bits(0xb4a8_885a); // -0x1.5110b4p-22
const PIO2_LOW: f32 = f32::from_bits(0xa7c2_34c4); // -0x1.846988p-48
const RINT_MAGIC: f32 = f32::from_bits(0x4b40_0000); // 0x1.8p23
const MAX_COS: f32 = f32::from_bits(0x478b_9a08); // 71476.0625
const MAX_SIN: f32 = f32::from_bits(0x47e5_5dff); // 117435.992f

#[derive(Clone, Copy)]
enum Op {
    Sin,
    Cos,
}

fn sincos(x: f32, op: Op) -> f32 {
    if x.is_nan() {
        return f32::NAN;
    }
    let limit = match op {
        Op::Sin => MAX_SIN,
        Op::Cos => MAX_COS,
    };
    if x.abs() > limit {
        return match op {
            Op::Sin => x.sin(),
            Op::Cos => x.cos(),
        };
    }
    let quadrant = x.mul_add(TWO_OVER_PI, RINT_MAGIC) - RINT_MAGIC;
    let r = quadrant.mul_add(PIO2_HIGH, x);
    let r = quadrant.mul_add(PIO2_MED, r);
    let r = quadrant.mul_add(PIO2_LOW, r);
    let r2 = r * r;

    let cos = COS8
        .mul_add(r2, COS6)
        .mul_add(r2, COS4)
        .mul_add(r2, COS2)
        .mul_add(r2, 1.0);
    let sin = SIN9
        .mul_add(r2, SIN7)
        .mul_add(r2, SIN5)
        .mul_add(r2, SIN3)
        .mul_add(r2, 0.0)
        .mul_add(r, r);

    // `quadrant` holds a whole number of magnitude below 2^17, so the cast is exact.
    let mut k = quadrant as i32;
    if let Op::Cos = op {
        k += 1;
    }
    let v = if k & 1 == 0 { sin } else { cos };
    if k & 2 == 2 { 0.0 - v } else { v }
}

/// `np.sin` of a float32 scalar or array element.
pub fn sin_f32(x: f32) -> f32 {
    sincos(x, Op::Sin)
}

/// `np.cos` of a float32 scalar or array element.
pub fn cos_f32(x: f32) -> f32 {
    sincos(x, Op::Cos)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_835_reset_cosine_matches_numpy() {
        // Acrobot seed 835: numpy's float32 cos(θ1) is 0x3f7f5a6a, one ulp below f64-then-cast.
        let theta1 = f64::from_bits(0x3fb2_33ac_c000_0000) as f32;
        assert_eq!(cos_f32(theta1).to_bits(), 0x3f7f_5a6a);
        assert_eq!((f64::from(theta1).cos() as f32).to_bits(), 0x3f7f_5a6b);
        assert_eq!(cos_f32(0.0), 1.0);
        assert_eq!(sin_f32(0.0), 0.0);
    }

    #[test]
    fn close_to_libm_everywhere_in_range() {
        let mut x = -10.0f32;
        while x < 10.0 {
            let c = f64::from(x).cos();
            let s = f64::from(x).sin();
            assert!((f64::from(cos_f32(x)) - c).abs() < 4e-7, "cos {x}");
            assert!((f64::from(sin_f32(x)) - s).abs() < 4e-7, "sin {x}");
            x += 0.001;
        }
    }
}
