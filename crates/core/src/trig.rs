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

/// `(sin x, cos x)` for `x` in rad, in single precision only.
pub fn sincos(x: Real) -> (Real, Real) {
    if !x.is_finite() {
        return (Real::NAN, Real::NAN);
    }
    // k = nearest integer to x·2/π; beyond ±2²³ every f32 is an integer already
    let kf = libm::rintf(x * FRAC_2_PI);
    let r = ((x - kf * PIO2_1) - kf * PIO2_2) - kf * PIO2_3;
    let (s, c) = (sin_poly(r), cos_poly(r));
    // quadrant = k mod 4, computed in float to avoid any integer conversion edge
    let q = kf - 4.0 * libm::floorf(kf * 0.25);
    let (s, c) = if q < 0.5 {
        (s, c)
    } else if q < 1.5 {
        (c, -s)
    } else if q < 2.5 {
        (-s, -c)
    } else {
        (-c, s)
    };
    (s.clamp(-1.0, 1.0), c.clamp(-1.0, 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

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
