//! Single-precision sine and cosine, with no double-precision arithmetic.
//!
//! `libm::sincosf` is a port of musl's and evaluates in `f64`; on a Cortex-M4F (FPU for
//! `f32` only) that links ≈2.7 KiB of soft-double routines and costs ≈2 200 instructions a
//! call. This is Cody–Waite argument reduction by π/2 split into three `f32` parts, then
//! Cephes' `f32` minimax polynomials on [−π/4, π/4]: a few dozen FPU instructions.
//!
//! Accuracy: within 2·10⁻⁷ absolute of the exact value for |x| ≤ 8192 rad (tested against
//! `f64` in `tests/properties.rs`); the first part of π/2 has 8 significant bits, so
//! `k·PIO2_1` is exact while `k < 2¹⁶`. Beyond 8192 rad (1300 turns of a brake shaft — not
//! a configuration of any device) the reduction loses accuracy gradually but stays finite
//! and within [−1, 1]. Non-finite input gives NaN.
//!
//! Panic contract: total.

use crate::Real;

const FRAC_2_PI: Real = core::f32::consts::FRAC_2_PI;
const PIO2_1: Real = 1.570_312_5; // 8 significant bits
const PIO2_2: Real = 4.837_513e-4;
const PIO2_3: Real = 7.549_79e-8;

#[inline]
fn sin_poly(r: Real) -> Real {
    let z = r * r;
    ((-1.951_529_6e-4 * z + 8.332_161e-3) * z - 1.666_665_5e-1) * z * r + r
}

#[inline]
fn cos_poly(r: Real) -> Real {
    let z = r * r;
    ((2.443_315_7e-5 * z - 1.388_731_6e-3) * z + 4.166_664_6e-2) * z * z - 0.5 * z + 1.0
}

/// `libm::rintf` (nearest integer, ties to even) without the call, which a build without
/// LTO cannot inline: the same steps as libm's generic `rint` (musl's), so the same bits on
/// every target (tested against `libm::rintf`).
#[inline(always)]
fn rint(x: Real) -> Real {
    // 2²³ = 1/ε: adding it rounds away every fractional bit
    const TOINT: Real = 8_388_608.0;
    let biased_exponent = (x.to_bits() >> 23) & 0xff;
    if biased_exponent >= 127 + 23 {
        // no fractional part (or not finite)
        return x;
    }
    let positive = x.is_sign_positive();
    let y = if positive {
        (x + TOINT) - TOINT
    } else {
        (x - TOINT) + TOINT
    };
    if y == 0.0 {
        // a zero takes the sign of the input
        if positive {
            0.0
        } else {
            -0.0
        }
    } else {
        y
    }
}

/// `k mod 4` (0–3) of a whole number `k` (an `f32` with no fractional part): the
/// quadrant. Equal to `k − 4 ⌊k/4⌋` for every such `k` (tested): below 2³¹ in magnitude
/// by the integer conversion (two's complement `& 3` is the floored remainder), above it
/// `k` is a multiple of 4.
#[inline(always)]
fn quadrant(k: Real) -> u32 {
    if k.abs() < 2_147_483_648.0 {
        // `as` saturates and cannot fail; in range it is exact for a whole number
        ((k as i32) & 3).unsigned_abs()
    } else {
        0
    }
}

/// `(sin x, cos x)` for `x` in rad, in single precision only.
#[inline]
pub fn sincos(x: Real) -> (Real, Real) {
    if !x.is_finite() {
        return (Real::NAN, Real::NAN);
    }
    // k = nearest integer to x·2/π; beyond ±2²³ every f32 is an integer already
    let kf = rint(x * FRAC_2_PI);
    let r = ((x - kf * PIO2_1) - kf * PIO2_2) - kf * PIO2_3;
    let (s, c) = (sin_poly(r), cos_poly(r));
    let (s, c) = match quadrant(kf) {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    };
    (s.clamp(-1.0, 1.0), c.clamp(-1.0, 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The inlined `rint` and `quadrant` against libm's `rintf` and the floored remainder
    /// they replace, on every 251st bit pattern (all signs, exponents, specials) and on
    /// every whole number and half-way value near the limits.
    #[test]
    fn rint_and_quadrant_are_libms() {
        let check = |x: Real| {
            let (ours, libms) = (rint(x), libm::rintf(x));
            assert!(
                ours.to_bits() == libms.to_bits() || (ours.is_nan() && libms.is_nan()),
                "{x:e}: {ours:e} vs {libms:e}"
            );
            if ours.is_finite() {
                let q = ours - 4.0 * libm::floorf(ours * 0.25);
                assert_eq!(quadrant(ours) as Real, q, "{ours:e}");
            }
        };
        let mut bits: u32 = 0;
        while let Some(next) = bits.checked_add(251) {
            check(Real::from_bits(bits));
            bits = next;
        }
        for base in [
            0.0,
            8_388_608.0,
            16_777_216.0,
            33_554_432.0,
            2_147_483_648.0,
        ] {
            for i in -64..=64 {
                for x in [base + i as Real * 0.5, -base + i as Real * 0.5] {
                    check(x);
                    check(Real::from_bits(x.to_bits().wrapping_add(1)));
                    check(Real::from_bits(x.to_bits().wrapping_sub(1)));
                }
            }
        }
    }

    #[test]
    fn quadrants() {
        for (x, s, c) in [
            (0.0f32, 0.0f32, 1.0f32),
            (core::f32::consts::FRAC_PI_2, 1.0, 0.0),
            (core::f32::consts::PI, 0.0, -1.0),
            (-core::f32::consts::FRAC_PI_2, -1.0, 0.0),
            (10.4, -0.827_826_8, -0.560_984_2),
        ] {
            let (a, b) = sincos(x);
            assert!((a - s).abs() < 1e-6 && (b - c).abs() < 1e-6, "{x}: {a} {b}");
        }
        assert!(sincos(Real::NAN).0.is_nan());
        assert!(sincos(Real::INFINITY).1.is_nan());
    }
}
